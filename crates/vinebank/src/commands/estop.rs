//! `vinebank estop`: engages (or releases) the emergency stop of a running
//! bank, and says which arms confirmed it.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport};
use crate::tuning::{ESTOP_REPEAT, TOOL_PATIENCE};
use anyhow::{Result, bail};
use clap::Args;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use vinebank_msg::{ArmId, EmergencyStop, Message, StopLatch, TopicFilter, TopicKind, encode};
use vinebank_pump::{Incoming, decode_received};
use vinebank_transport::Transport;

/// `vinebank estop ...`
#[derive(Debug, Args)]
pub struct EstopArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Release the stop instead of engaging it.
    #[arg(long)]
    pub release: bool,
    /// Why (logged by the arms).
    #[arg(long, default_value = "operator")]
    pub reason: String,
    /// Give up (and exit non-zero, naming the arms that did not confirm)
    /// after this long, s.
    #[arg(long, default_value_t = 10.0)]
    pub confirm_within_s: f64,
}

/// `vinebank estop`
pub fn run(ctx: &Context, args: &EstopArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let mut t = open_transport(&bank, "estop", Patience::Within(TOOL_PATIENCE))?;
    let issued_s = vinebank_node::wall_now_s();
    let m = Message::EmergencyStop(EmergencyStop { engaged: !args.release, reason: args.reason.clone(), issued_s });
    // A put before the arms' subscriptions are known here would be lost.
    let deadline = Instant::now() + Duration::from_secs(3);
    while !t.has_subscribers(&m.topic())? {
        if Instant::now() > deadline {
            bail!("no arm of bank {} listens for the emergency stop", bank.name);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let beats = t.subscribe(TopicFilter::all(TopicKind::ArmHeartbeat))?;
    let bytes = encode(&m);
    let want = !args.release;
    let what = if args.release { "released" } else { "engaged" };
    // Every arm heard within two heartbeats is waited for; each says its
    // latch in every heartbeat. The command goes out again and again until
    // each of them has taken it.
    let started = Instant::now();
    let heard_all_within = Duration::from_secs_f64(2.5 * bank.heartbeat_period_s);
    let give_up = started + Duration::from_secs_f64(args.confirm_within_s.max(0.0));
    let mut arms: BTreeMap<ArmId, Option<Duration>> = BTreeMap::new();
    let mut got = Vec::new();
    let mut sent = None::<Instant>;
    loop {
        if sent.is_none_or(|at| at.elapsed() >= ESTOP_REPEAT) {
            t.publish(&m.topic(), &bytes)?;
            sent = Some(Instant::now());
        }
        t.poll(beats, &mut got)?;
        for r in got.drain(..) {
            if let Ok(Incoming::Message(Message::Heartbeat(h))) = decode_received(&r)
                && let Some(arm) = h.arm
            {
                let confirmed = arms.entry(arm).or_default();
                if confirmed.is_none() && h.stop.is_some_and(|l| took(l, want, issued_s)) {
                    *confirmed = Some(started.elapsed());
                }
            }
        }
        let all_confirmed = !arms.is_empty() && arms.values().all(Option::is_some);
        let every_arm_heard = arms.len() >= bank.arms.len();
        if all_confirmed && (every_arm_heard || started.elapsed() >= heard_all_within) {
            break;
        }
        if Instant::now() >= give_up {
            let missing: Vec<String> = arms.iter().filter(|(_, c)| c.is_none()).map(|(a, _)| a.0.to_string()).collect();
            if arms.is_empty() {
                bail!("emergency stop sent ({what}), but no arm of bank {} was heard within {:.1} s", bank.name, args.confirm_within_s);
            }
            bail!("emergency stop not confirmed ({what}) by arm(s) {} within {:.1} s", missing.join(", "), args.confirm_within_s);
        }
        t.wait(Duration::from_millis(10))?;
    }
    let last = arms.values().filter_map(|c| *c).max().unwrap_or_default();
    let not_heard: Vec<String> = bank.arms.iter().map(|a| ArmId(a.id)).filter(|a| !arms.contains_key(a)).map(|a| a.0.to_string()).collect();
    say!("emergency stop {what}: {} arm(s) confirmed, the last {:.0} ms after the first send", arms.len(), last.as_secs_f64() * 1e3);
    if !not_heard.is_empty() {
        say!("not heard (no heartbeat): arm(s) {}", not_heard.join(", "));
    }
    Ok(())
}

/// Whether an arm's latch shows that it took the command sent at
/// `issued_s` (or a newer one to the same effect).
fn took(l: StopLatch, engaged: bool, issued_s: f64) -> bool {
    l.engaged == engaged && l.issued_s >= issued_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arm_confirms_with_the_command_or_a_newer_one_to_the_same_effect() {
        let at = |engaged, issued_s| StopLatch { engaged, issued_s };
        assert!(took(at(true, 10.0), true, 10.0));
        assert!(took(at(true, 11.0), true, 10.0));
        assert!(!took(at(true, 9.0), true, 10.0), "an older stop is not this one");
        assert!(!took(at(false, 10.0), true, 10.0));
        assert!(took(at(false, 10.0), false, 10.0) && !took(at(true, 12.0), false, 10.0));
    }
}
