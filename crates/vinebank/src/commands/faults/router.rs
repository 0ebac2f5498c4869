//! The frozen router: SIGSTOP of the bank's Zenoh router for [`STOP_FOR`],
//! then SIGCONT (a hung router, as in Zenoh's issue #1876, rather than a
//! dead one). With one arm on a host of its own, only the router joins it
//! to the coordinator; the arms on the coordinator's host meet on iceoryx2
//! and go on. The run's status client asks through the same router, so
//! the detection is read after the freeze from the coordinator's own
//! record of when it saw the arm gone.

use super::{Bank, Layout, ms};
use crate::tuning::STOP_FOR;
use anyhow::{Result, bail};
use nix::sys::signal::Signal;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use vinebank_msg::ArmId;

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
