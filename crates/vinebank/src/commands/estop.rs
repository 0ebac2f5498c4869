//! `vinebank estop`: presses (or, with an operator's key, releases) the
//! emergency stop of a running bank, repeats it until every arm heard
//! confirms, says which did and when, and writes it to the audit log.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport};
use crate::tuning::{ESTOP_REPEAT, TOOL_PATIENCE};
use anyhow::{Context as _, Result, bail};
use clap::Args;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vinebank_msg::{ArmId, EmergencyStop, Message, OperatorSecret, StopId, StopLatch, StopRelease, TopicFilter, TopicKind, encode};
use vinebank_pump::{Incoming, decode_received};
use vinebank_transport::Transport;

/// `vinebank estop ...`
#[derive(Debug, Args)]
pub struct EstopArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Release the stops in force instead of pressing one (needs `--key`).
    #[arg(long, requires = "key")]
    pub release: bool,
    /// The operator's signing key (a file `vinebank operator-key` wrote;
    /// its public half must be in the bank config's `[[operators]]`).
    #[arg(long)]
    pub key: Option<PathBuf>,
    /// Why (logged by the arms).
    #[arg(long, default_value = "operator")]
    pub reason: String,
    /// Give up (and exit non-zero, naming the arms that did not confirm)
    /// after this long, s.
    #[arg(long, default_value_t = 10.0)]
    pub confirm_within_s: f64,
    /// Append one JSON line per press or release here (who, what, when,
    /// which arms confirmed). Default: `$VINEBANK_STATE_DIR/estop-audit.jsonl`,
    /// else `~/.local/state/vinebank/estop-audit.jsonl`.
    #[arg(long)]
    pub audit_log: Option<PathBuf>,
}

/// `vinebank estop`
pub fn run(ctx: &Context, args: &EstopArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let mut t = open_transport(&bank, "estop", Patience::Within(TOOL_PATIENCE))?;
    let beats = t.subscribe(TopicFilter::all(TopicKind::ArmHeartbeat))?;
    let heard_all_within = Duration::from_secs_f64(2.5 * bank.heartbeat_period_s);
    let mut got = Vec::new();
    let mut latches: BTreeMap<ArmId, StopLatch> = BTreeMap::new();
    let mut hear = |t: &mut dyn Transport, latches: &mut BTreeMap<ArmId, StopLatch>| -> Result<()> {
        t.poll(beats, &mut got)?;
        for r in got.drain(..) {
            if let Ok(Incoming::Message(Message::Heartbeat(h))) = decode_received(&r)
                && let (Some(arm), Some(l)) = (h.arm, h.stop)
            {
                latches.insert(arm, l);
            }
        }
        Ok(())
    };
    let issued_s = vinebank_node::wall_now_s();
    let (m, operator) = if args.release {
        let secret = read_key(args.key.as_ref().context("--release needs --key")?)?;
        let operator = bank.operators.name_of(&secret.public_hex()).map(str::to_owned).with_context(|| {
            format!(
                "the key's public half {} is not among the operators of bank {} ([[operators]] in its config)",
                secret.public_hex(),
                bank.name
            )
        })?;
        // The release names every stop in force: heard from the arms first.
        let started = Instant::now();
        while latches.len() < bank.arms.len() && started.elapsed() < heard_all_within {
            hear(&mut t, &mut latches)?;
            t.wait(Duration::from_millis(10))?;
        }
        let in_force: BTreeSet<StopId> = latches.values().flat_map(|l| l.in_force.iter().copied()).collect();
        if in_force.is_empty() {
            if latches.is_empty() {
                bail!("no arm of bank {} was heard within {:.1} s: nothing to release", bank.name, heard_all_within.as_secs_f64());
            }
            say!("no emergency stop in force on bank {} ({} arm(s) heard)", bank.name, latches.len());
            return Ok(());
        }
        let r = StopRelease::sign(&bank.name, in_force.into_iter().collect(), random_u64(), issued_s, &operator, &secret);
        (Message::StopRelease(r), Some(operator))
    } else {
        (Message::EmergencyStop(EmergencyStop { id: StopId(random_u64() & !(1 << 63)), reason: args.reason.clone(), issued_s }), None)
    };
    // A put before the arms' subscriptions are known here would be lost.
    let deadline = Instant::now() + Duration::from_secs(3);
    while !t.has_subscribers(&m.topic())? {
        if Instant::now() > deadline {
            bail!("no arm of bank {} listens for the emergency stop", bank.name);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let bytes = encode(&m);
    let (what, ids) = match &m {
        Message::StopRelease(r) => ("released", r.lifts.clone()),
        Message::EmergencyStop(e) => ("engaged", vec![e.id]),
        _ => unreachable!("built above"),
    };
    // Every arm heard within two heartbeats is waited for; each says its
    // latch in every heartbeat. The command goes out again and again until
    // each of them has taken it.
    let started = Instant::now();
    let give_up = started + Duration::from_secs_f64(args.confirm_within_s.max(0.0));
    let mut confirmed: BTreeMap<ArmId, Option<Duration>> = latches.keys().map(|&a| (a, None)).collect();
    let mut sent = None::<Instant>;
    let mut sends = 0u32;
    let sent_s = vinebank_node::wall_now_s();
    // Recorded before it goes out: a tool that dies mid-way leaves the record.
    let nonce = if let Message::StopRelease(r) = &m { Some(r.nonce) } else { None };
    let mut record = Sent { bank: &bank.name, ids: &ids, operator: operator.as_deref(), issued_s, sent_s, sends: 0, nonce };
    audit(args, &format!("sending: {what}"), &record, &BTreeMap::new(), None);
    let outcome = loop {
        if sent.is_none_or(|at| at.elapsed() >= ESTOP_REPEAT) {
            t.publish(&m.topic(), &bytes)?;
            sent = Some(Instant::now());
            sends += 1;
        }
        latches.clear();
        hear(&mut t, &mut latches)?;
        for (arm, l) in &latches {
            let c = confirmed.entry(*arm).or_default();
            if c.is_none() && took(l, args.release, &ids) {
                *c = Some(started.elapsed());
            }
        }
        let all_confirmed = !confirmed.is_empty() && confirmed.values().all(Option::is_some);
        let every_arm_heard = confirmed.len() >= bank.arms.len();
        if all_confirmed && (every_arm_heard || started.elapsed() >= heard_all_within) {
            break Ok(());
        }
        if Instant::now() >= give_up {
            let missing: Vec<String> = confirmed.iter().filter(|(_, c)| c.is_none()).map(|(a, _)| a.0.to_string()).collect();
            break Err(if confirmed.is_empty() {
                format!("emergency stop sent ({what}), but no arm of bank {} was heard within {:.1} s", bank.name, args.confirm_within_s)
            } else {
                format!("emergency stop not confirmed ({what}) by arm(s) {} within {:.1} s", missing.join(", "), args.confirm_within_s)
            });
        }
        t.wait(Duration::from_millis(10))?;
    };
    let last = confirmed.values().filter_map(|c| *c).max().unwrap_or_default();
    record.sends = sends;
    audit(args, what, &record, &confirmed, outcome.as_ref().err());
    if let Err(why) = outcome {
        bail!(why);
    }
    let not_heard: Vec<String> =
        bank.arms.iter().map(|a| ArmId(a.id)).filter(|a| !confirmed.contains_key(a)).map(|a| a.0.to_string()).collect();
    let named: Vec<String> = ids.iter().map(ToString::to_string).collect();
    say!(
        "emergency stop {what} ({}): {} arm(s) confirmed, the last {:.0} ms after the first send",
        named.join(", "),
        confirmed.len(),
        last.as_secs_f64() * 1e3
    );
    if !not_heard.is_empty() {
        say!("not heard (no heartbeat): arm(s) {}", not_heard.join(", "));
    }
    Ok(())
}

/// Whether an arm's latch shows that it took the command: a press, when
/// that stop is in force there; a release, when none of the stops it
/// lifts is (and no other: one pressed after the release was signed
/// keeps the arm stopped, and a new release must name it).
fn took(l: &StopLatch, release: bool, ids: &[StopId]) -> bool {
    // An arm past the cap names this press by its overflow id.
    let full = l.in_force.len() > vinebank_msg::MAX_STOPS_IN_FORCE;
    if release { !l.engaged() } else { ids.iter().all(|id| l.in_force.contains(id)) || full }
}

/// The operator's signing key from its file.
fn read_key(path: &PathBuf) -> Result<OperatorSecret> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading the operator key {}", path.display()))?;
    OperatorSecret::from_hex(&text).with_context(|| format!("the operator key {}", path.display()))
}

/// A random u64 from the operating system (stop ids and release nonces:
/// they must not repeat, they need not be secret).
fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    // The OS's generator does not fail on the platforms the bank runs on;
    // if it did, the clock's nanoseconds still differ per press.
    if getrandom::fill(&mut b).is_err() {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        return (nanos as u64) ^ (u64::from(std::process::id()) << 40);
    }
    u64::from_le_bytes(b)
}

/// Where the audit log goes by default.
fn default_audit_log() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("VINEBANK_STATE_DIR") {
        return Some(PathBuf::from(dir).join("estop-audit.jsonl"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state/vinebank/estop-audit.jsonl"))
}

/// What went out and when, for the audit log.
struct Sent<'a> {
    /// The bank.
    bank: &'a str,
    /// The stops pressed or released.
    ids: &'a [StopId],
    /// The operator who signed a release.
    operator: Option<&'a str>,
    /// Its date (the tool's clock, s since the Unix epoch).
    issued_s: f64,
    /// When it was first sent (the same clock): the confirmations count from here.
    sent_s: f64,
    /// How many times it was sent.
    sends: u32,
    /// A release's nonce.
    nonce: Option<u64>,
}

/// Appends this press or release to the audit log (a failure to write is
/// said, never fatal: the stop matters more than its record).
fn audit(args: &EstopArgs, what: &str, when: &Sent<'_>, confirmed: &BTreeMap<ArmId, Option<Duration>>, failed: Option<&String>) {
    let Some(path) = args.audit_log.clone().or_else(default_audit_log) else { return };
    let line = serde_json::json!({
        "bank": when.bank,
        "action": what,
        "stops": when.ids.iter().map(ToString::to_string).collect::<Vec<_>>(),
        "operator": when.operator,
        "reason": args.reason,
        "host": std::env::var("HOSTNAME").ok(),
        "user": std::env::var("USER").ok(),
        "issued_s": when.issued_s,
        "sent_s": when.sent_s,
        "sends": when.sends,
        "nonce": when.nonce,
        "confirmed_ms": confirmed.iter().filter_map(|(a, c)| c.map(|d| (a.0.to_string(), (d.as_secs_f64() * 1e3).round()))).collect::<BTreeMap<_, _>>(),
        "not_confirmed": confirmed.iter().filter(|(_, c)| c.is_none()).map(|(a, _)| a.0).collect::<Vec<_>>(),
        "failed": failed,
    });
    let write = || -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&path)?;
        writeln!(f, "{line}")
    };
    if let Err(e) = write() {
        say!("warning: the audit log {} was not written: {e}", path.display());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arm_confirms_a_press_when_it_holds_it_and_a_release_when_it_holds_none() {
        let l = |ids: &[u64]| StopLatch { in_force: ids.iter().map(|&i| StopId(i)).collect(), releases: vec![] };
        assert!(took(&l(&[1, 2]), false, &[StopId(1)]));
        assert!(!took(&l(&[2]), false, &[StopId(1)]), "another stop is not this one");
        assert!(took(&l(&[]), true, &[StopId(1)]));
        assert!(!took(&l(&[3]), true, &[StopId(1)]), "a stop pressed after the release keeps it stopped");
        let full: Vec<u64> = (1..=vinebank_msg::MAX_STOPS_IN_FORCE as u64 + 1).collect();
        assert!(took(&l(&full), false, &[StopId(999)]), "an arm past the cap holds the press by its overflow id");
    }

    #[test]
    fn presses_get_ids_that_do_not_repeat() {
        let ids: BTreeSet<u64> = (0..1000).map(|_| random_u64()).collect();
        assert_eq!(ids.len(), 1000);
    }
}
