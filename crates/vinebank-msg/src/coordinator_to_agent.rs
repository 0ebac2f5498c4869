//! Coordinator -> agent.

use crate::ids::{AppleId, ArmId};
use serde::{Deserialize, Serialize};

/// Pick this apple. Its position is in the row (world) frame, which does not
/// move with the platform: the agent turns it into its arm frame with the
/// platform odometry and its own mount.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
    /// The apple in the row frame, m.
    pub apple_world_m: [f64; 3],
    /// The epoch of the coordinator that sent it (a new one per start): an
    /// agent that heard a newer coordinator never starts this assignment.
    pub epoch: u64,
    /// The emergency-stop latch the coordinator knows: an agent that knew no
    /// latch learns one with its work, and never starts it under a stop.
    pub stop: StopLatch,
}

/// Stop working on this apple (it went to another arm or out of reach).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cancel {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
}

/// Stop every arm (or release the stop).
///
/// The stop latches: every participant keeps the newest command it heard
/// (a [`StopLatch`]) and passes it on in its heartbeats, so an arm started
/// after the stop, or one that missed the message, learns it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmergencyStop {
    /// True to stop, false to release.
    pub engaged: bool,
    /// Why, for the logs.
    pub reason: String,
    /// When the operator issued it, s since the Unix epoch (the issuer's
    /// clock): of two commands the later one holds.
    pub issued_s: f64,
}

impl EmergencyStop {
    /// The latch this command sets.
    #[must_use]
    pub fn latch(&self) -> StopLatch {
        StopLatch { engaged: self.engaged, issued_s: self.issued_s }
    }
}

/// The bank's emergency-stop state as one participant knows it: the newest
/// stop command it has heard of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StopLatch {
    /// A stop is in force.
    pub engaged: bool,
    /// When the command that set it was issued, s since the Unix epoch (0:
    /// no command was ever issued).
    pub issued_s: f64,
}

impl StopLatch {
    /// No stop was ever issued: what a coordinator that heard of none announces.
    pub const NEVER: Self = Self { engaged: false, issued_s: 0.0 };

    /// The newer of two latches; at the same time, the engaged one (a stop
    /// and a release issued in the same instant leave the bank stopped). An
    /// engage without a valid time counts as issued now (it holds until a
    /// later release); a release without one is ignored.
    #[must_use]
    pub fn merge(self, heard: Self) -> Self {
        if !heard.issued_s.is_finite() {
            return if heard.engaged { Self { engaged: true, issued_s: self.issued_s } } else { self };
        }
        if heard.issued_s > self.issued_s || (heard.issued_s == self.issued_s && heard.engaged) { heard } else { self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn latch(engaged: bool, issued_s: f64) -> StopLatch {
        StopLatch { engaged, issued_s }
    }

    #[test]
    fn the_newer_command_holds_whichever_way_it_arrives() {
        let stop = latch(true, 10.0);
        let release = latch(false, 12.0);
        assert_eq!(stop.merge(release), release);
        assert_eq!(release.merge(stop), release, "an old stop heard late does not re-engage");
        assert_eq!(StopLatch::NEVER.merge(stop), stop);
        assert_eq!(stop.merge(StopLatch::NEVER), stop, "a participant that heard of no stop does not release one");
    }

    #[test]
    fn a_tie_stays_stopped_and_a_stop_without_a_time_still_stops() {
        assert!(latch(false, 5.0).merge(latch(true, 5.0)).engaged);
        assert!(latch(true, 5.0).merge(latch(false, 5.0)).engaged);
        let nan_stop = latch(false, 5.0).merge(latch(true, f64::NAN));
        assert!(nan_stop.engaged);
        assert!(!nan_stop.merge(latch(false, 6.0)).engaged, "a later release lifts it");
        assert!(latch(true, 5.0).merge(latch(false, f64::INFINITY)).engaged, "a release without a valid time is ignored");
    }
}
