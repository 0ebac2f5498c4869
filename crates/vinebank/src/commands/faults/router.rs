//! The router scenarios.
//!
//! The frozen router: SIGSTOP of the bank's Zenoh router for [`STOP_FOR`],
//! then SIGCONT (a hung router, as in Zenoh's issue #1876, rather than a
//! dead one). With one arm on a host of its own, only the router joins it
//! to the coordinator; the arms on the coordinator's host meet on iceoryx2
//! and go on. The run's status client asks through the same router, so
//! the detection is read after the freeze from the coordinator's own
//! record of when it saw the arm gone.
//!
//! Router failover: every process a Zenoh client listing two routers, the
//! second linked to the first; the first SIGKILLed. The run's status
//! client lists both too, so it fails over as the bank's processes do.

use super::{Bank, Layout, ms};
use crate::tuning::STOP_FOR;
use anyhow::{Result, bail};
use nix::sys::signal::Signal;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use vinebank_msg::{AppleStateKind, ArmId};

/// Freezes the router; returns (ms from the freeze to the coordinator
/// seeing the arm apart gone, ms from the thaw to it heard alive again).
pub(super) fn freeze(b: &mut Bank) -> Result<(f64, f64)> {
    let Layout::ArmApart { arm } = b.layout else { bail!("a frozen router needs an arm apart") };
    let arm = ArmId(arm);
    let wall_s = || SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    b.signal("router", Signal::SIGSTOP)?;
    let frozen_at_s = wall_s();
    std::thread::sleep(STOP_FOR); // the fault's length (nothing to wait for: the router is stopped)
    b.signal("router", Signal::SIGCONT)?;
    let thawed = Instant::now();
    // Heard again: an event of it alive after one of it gone, both after the freeze.
    let gone_at = |s: &vinebank_msg::CoordinatorStatusReport| {
        s.arm_events.iter().filter(|e| e.arm == arm && !e.alive && e.time_s >= frozen_at_s).map(|e| e.time_s).reduce(f64::min)
    };
    let s = b.wait_for(Duration::from_secs(30), "the arm apart gone and heard again after the freeze", |b| {
        b.coordinator().filter(|s| {
            let back = |gone: f64| s.arm_events.iter().any(|e| e.arm == arm && e.alive && e.time_s > gone);
            gone_at(s).is_some_and(back) && s.arms.iter().any(|a| a.arm == arm && a.alive && a.excluded.is_none())
        })
    });
    let s = match s {
        Ok(s) => s,
        Err(e) => {
            // Never seen gone (or never back): say which, from what the coordinator recorded.
            if let Some(s) = b.coordinator() {
                say!(
                    "faults: arm {}: events since the freeze {:?}",
                    arm.0,
                    s.arm_events.iter().filter(|e| e.arm == arm && e.time_s >= frozen_at_s).collect::<Vec<_>>()
                );
            }
            return Err(e);
        }
    };
    let gone_s = gone_at(&s).unwrap_or(f64::NAN);
    Ok(((gone_s - frozen_at_s) * 1e3, ms(thawed.elapsed())))
}

/// Kills the first router; returns (ms from the kill until the
/// coordinator and every agent answer again, which they can only through
/// the second router; ms from the kill until the coordinator then hears
/// every arm alive and unexcluded).
pub(super) fn fail_over(b: &mut Bank) -> Result<(f64, f64)> {
    let Layout::TwoRouters = b.layout else { bail!("a router failover needs two routers") };
    let arms = b.arms.clone();
    let picked = b.coordinator().map_or(0, |s| s.count(AppleStateKind::Picked));
    let wall_s = || SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    b.signal("router", Signal::SIGKILL)?;
    let killed_at_s = wall_s();
    let at = Instant::now();
    b.wait_child("router"); // it stays down
    b.wait_for(Duration::from_secs(30), "the coordinator and every agent answering through router b", |b| {
        (b.coordinator().is_some() && arms.iter().all(|&a| b.arm(a).is_some())).then_some(())
    })?;
    let detect = at.elapsed();
    let s = b.wait_for(Duration::from_secs(30), "every arm alive and unexcluded after the failover", |b| {
        b.coordinator().filter(|s| s.arms.iter().all(|a| a.alive && a.excluded.is_none()))
    })?;
    let recover = at.elapsed();
    let gone = s.arm_events.iter().filter(|e| !e.alive && e.time_s >= killed_at_s).count();
    say!(
        "faults: router a killed with {picked} picked: every process back through router b in {:.0} ms, the bank whole in {:.0} ms; \
         arms seen gone meanwhile: {gone}",
        ms(detect),
        ms(recover)
    );
    Ok((ms(detect), ms(recover)))
}

/// The bank's TOML text with `[transport] local = "zenoh"`: every
/// process a Zenoh client, none on the iceoryx2 bus (an existing `local`
/// key in `[transport]` is replaced; a bank without the section gets one).
pub(super) fn zenoh_only(text: &str) -> String {
    let mut out = Vec::new();
    let (mut in_transport, mut done) = (false, false);
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            in_transport = t.split('#').next().map(str::trim) == Some("[transport]");
            out.push(line.to_owned());
            if in_transport {
                out.push("local = \"zenoh\"".to_owned());
                done = true;
            }
            continue;
        }
        if in_transport && t.strip_prefix("local").is_some_and(|r| r.trim_start().starts_with('=')) {
            continue;
        }
        out.push(line.to_owned());
    }
    if !done {
        out.extend(["".to_owned(), "[transport]".to_owned(), "local = \"zenoh\"".to_owned()]);
    }
    out.join("\n") + "\n"
}

#[cfg(test)]
mod tests {
    use super::zenoh_only;
    use std::path::Path;
    use vinebank_config::{BankConfig, LocalTransport};

    fn local(text: &str) -> LocalTransport {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/bank-3-small.toml");
        BankConfig::from_toml_str(text, &file).expect("a bank").transport.local
    }

    #[test]
    fn a_bank_is_made_zenoh_only_with_or_without_a_transport_section() {
        let small = include_str!("../../../../../config/bank-3-small.toml");
        assert_eq!(local(small), LocalTransport::Iceoryx2, "the premise: the small bank runs on iceoryx2");
        assert_eq!(local(&zenoh_only(small)), LocalTransport::Zenoh);
        let with_section = format!("{small}\n[transport]\nlocal = \"iceoryx2\" # here\n");
        let made = zenoh_only(&with_section);
        assert_eq!(local(&made), LocalTransport::Zenoh);
        assert_eq!(made.matches("[transport]").count(), 1, "{made}");
    }
}
