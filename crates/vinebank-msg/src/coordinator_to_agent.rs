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

    /// Takes a command heard on the stop's own keys (the engage key or the
    /// release key, checked by the receiver), with the receiver's clock at
    /// `now_s` (the same epoch as `issued_s`). An engage is always taken;
    /// one dated more than [`MAX_RELEASE_AHEAD_S`] ahead counts as issued
    /// now, so a later release can still lift it. A release dated further
    /// ahead than that is refused: taken, it would outrank every stop
    /// pressed until its date.
    pub fn take_command(self, heard: Self, now_s: f64) -> Result<Self, StopIgnored> {
        let ahead_s = heard.issued_s - now_s;
        if heard.engaged {
            let issued_s = if ahead_s > MAX_RELEASE_AHEAD_S { now_s } else { heard.issued_s };
            return Ok(self.merge(Self { issued_s, ..heard }));
        }
        if ahead_s > MAX_RELEASE_AHEAD_S {
            return Err(StopIgnored::ReleaseFromTheFuture { ahead_s });
        }
        Ok(self.merge(heard))
    }

    /// Takes a latch another participant passes on (a coordinator's or an
    /// agent's heartbeat, an assignment): it may only engage. A relayed
    /// release never lifts a stop, whatever its time: only the operator's
    /// own release, heard on its key, does. It is the sender's state, not a
    /// command, so it is not refused either (every heartbeat after a
    /// release carries one). (A relayed "no stop" still tells a participant
    /// that knew nothing that none is in force: [`learn_stop`].)
    pub fn take_relayed(self, heard: Self, now_s: f64) -> Result<Self, StopIgnored> {
        if heard.engaged { self.take_command(heard, now_s) } else { Ok(self) }
    }
}

/// What a participant that knows `known` (`None`: nothing yet) learns
/// from `heard`: a command on the stop's own keys ([`StopLatch::take_command`])
/// or, `relayed`, a latch another participant passed on
/// ([`StopLatch::take_relayed`]; to one that knew nothing, a relayed "no
/// stop" is news). The one rule every participant applies.
pub fn learn_stop(known: Option<StopLatch>, heard: StopLatch, now_s: f64, relayed: bool) -> Result<StopLatch, StopIgnored> {
    // Knowing nothing is older than anything heard.
    let nothing = StopLatch { engaged: false, issued_s: f64::NEG_INFINITY };
    match known {
        None if relayed && !heard.engaged => Ok(heard),
        None => nothing.take_command(heard, now_s),
        Some(l) if relayed => l.take_relayed(heard, now_s),
        Some(l) => l.take_command(heard, now_s),
    }
}

/// The furthest ahead of the receiver's clock a stop command may be dated,
/// s: clocks on the bank agree within tens of milliseconds (the arms'
/// heartbeats check it), and an operator's tool within this.
pub const MAX_RELEASE_AHEAD_S: f64 = 1.0;

/// Why a stop command heard changed nothing.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StopIgnored {
    /// Heard on a key it does not belong on (a release on the engage key,
    /// where every credential may publish), or not a stop command at all.
    #[error("not a stop on the stop's key (a release there is refused)")]
    OffItsKey,
    /// A release dated this far ahead of the receiver's clock.
    #[error("a release dated {ahead_s:.1} s ahead of this clock")]
    ReleaseFromTheFuture {
        /// How far ahead, s.
        ahead_s: f64,
    },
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

    #[test]
    fn a_release_dated_in_the_future_is_refused_and_the_next_stop_still_stops() {
        let now = 1_000.0;
        let stopped = latch(true, 990.0);
        let forged = latch(false, now + 3.0e8);
        assert_eq!(stopped.take_command(forged, now), Err(StopIgnored::ReleaseFromTheFuture { ahead_s: 3.0e8 }));
        // Within the clocks' tolerance it counts.
        assert_eq!(stopped.take_command(latch(false, now + 0.5), now), Ok(latch(false, now + 0.5)));
        // A stop dated ahead is taken as of now, so a real release lifts it.
        let early = StopLatch::NEVER.take_command(latch(true, now + 3.0e8), now).unwrap();
        assert_eq!(early, latch(true, now));
        assert!(!early.take_command(latch(false, now + 0.2), now + 0.2).unwrap().engaged);
        // Had the forged release been taken, this stop would be ignored: it is not.
        let released = latch(false, now - 5.0);
        assert!(released.take_command(latch(true, now), now).unwrap().engaged);
    }

    #[test]
    fn a_relayed_latch_can_only_engage() {
        let now = 100.0;
        let stopped = latch(true, 50.0);
        assert_eq!(stopped.take_relayed(latch(false, 60.0), now), Ok(stopped), "a relayed release lifts nothing");
        assert_eq!(stopped.take_relayed(StopLatch::NEVER, now), Ok(stopped));
        assert_eq!(latch(false, 40.0).take_relayed(latch(true, 50.0), now), Ok(stopped), "a relayed stop engages");
        assert_eq!(StopLatch::NEVER.take_relayed(StopLatch::NEVER, now), Ok(StopLatch::NEVER), "no stop in force, and none known");
        // A relayed copy of a stop that a later release lifted does not re-engage.
        assert_eq!(latch(false, 60.0).take_relayed(stopped, now), Ok(latch(false, 60.0)));
    }

    #[test]
    fn a_participant_that_knew_nothing_takes_what_it_hears() {
        let now = 100.0;
        for relayed in [false, true] {
            assert_eq!(learn_stop(None, latch(true, 50.0), now, relayed), Ok(latch(true, 50.0)), "a stop, relayed {relayed}");
            assert_eq!(learn_stop(None, latch(true, now + 50.0), now, relayed), Ok(latch(true, now)), "dated ahead: as of now");
        }
        assert_eq!(learn_stop(None, latch(false, 60.0), now, true), Ok(latch(false, 60.0)), "told that none is in force");
        assert_eq!(learn_stop(None, latch(false, 60.0), now, false), Ok(latch(false, 60.0)));
        assert!(learn_stop(None, latch(false, now + 60.0), now, false).is_err());
        assert_eq!(learn_stop(Some(latch(true, 50.0)), latch(false, 60.0), now, true), Ok(latch(true, 50.0)));
    }
}
