//! The interference rule as the coordinator applies it to one planned
//! pick: against every pick running now (on the tree its body moves with
//! the row; holding its fruit off the tree it stays where its last state
//! put it), and against the bodies of arms that stopped talking out of
//! home (they stay where they were until heard idle).

use super::Coordinator;
use crate::interference;
use crate::tuning::HOLD_ENDS_WITHIN;
use nalgebra::Vector3;
use vinebank_msg::{AppleId, ArmId, ArmPhase};

impl Coordinator {
    /// The interference rule against every pick running now, with the
    /// platform at `x`, `ahead_m` on from where the pick would start
    /// (checked along the stretch it may drive during the pick), and
    /// against the bodies of arms that stopped talking out of home.
    pub(super) fn clear_of_running_picks(&self, x: f64, ahead_m: f64, arm: ArmId, apple: AppleId, release_m: Option<Vector3<f64>>) -> bool {
        let Some(clearance) = self.params.interference_clearance_m.filter(|c| *c > 0.0) else { return true };
        let Some(me) = self.arms.get(&arm) else { return true };
        let Some(mine) = self.reach_for(me, apple, x).map(|r| interference::Reach { release_m, start_m: me.work.rests_at_m, ..r }) else {
            return true;
        };
        let cruise_mps = self.planning_speed_mps();
        self.arms.values().filter(|s| s.reach.arm != arm).all(|s| {
            let running = match s.work.apple {
                // Off the tree, the fruit goes with the arm, not with the
                // row: its body stays put in the platform frame (from its
                // last reported tip) while the platform drives on, until it
                // has let go of the fruit (then over a belt it rests at
                // its release; without belts it is home).
                Some(a) if s.work.holding == Some(a) && s.work.last_tip_m.is_some() => {
                    let out_for_m = cruise_mps * HOLD_ENDS_WITHIN * s.tally.release_estimate_s();
                    match (s.work.last_tip_m.filter(|_| ahead_m <= out_for_m), s.work.release_m) {
                        (Some(tip), release_m) => {
                            Some(interference::Reach { release_m, ..interference::Reach::straight(collar_of(s), tip) })
                        }
                        (None, Some(rest)) => Some(interference::Reach::straight(collar_of(s), rest)),
                        (None, None) => None,
                    }
                }
                Some(a) => {
                    self.reach_for(s, a, x).map(|r| interference::Reach { release_m: s.work.release_m, start_m: s.work.start_m, ..r })
                }
                // Free, but still out where it let go of its last fruit.
                None => s
                    .work
                    .rests_at_m
                    .filter(|_| s.work.phase != ArmPhase::Idle && s.workable())
                    .map(|p| interference::Reach::straight(collar_of(s), p)),
            };
            running.is_none_or(|o| interference::compatible(&mine, &o, clearance))
                && self.still_body(s).is_none_or(|o| interference::compatible(&mine, &o, clearance))
        })
    }

    /// Whether the body of an arm that stopped talking out of home stands in
    /// the way of `arm`'s straight reach to `apple` with the platform at
    /// `x`: no pick can start on it until the platform has carried it clear.
    pub(super) fn blocked_by_a_still_arm(&self, x: f64, arm: ArmId, apple: AppleId) -> bool {
        let Some(clearance) = self.params.interference_clearance_m.filter(|c| *c > 0.0) else { return false };
        let mut bodies = self.arms.values().filter(|s| s.reach.arm != arm).filter_map(|s| self.still_body(s)).peekable();
        // (Almost always none: then no reach is worked out.)
        if bodies.peek().is_none() {
            return false;
        }
        let Some(mine) = self.arms.get(&arm).and_then(|me| self.reach_for(me, apple, x)) else { return false };
        bodies.any(|o| !interference::compatible(&mine, &o, clearance))
    }

    /// An arm's straight reach to `apple` with the platform at `x`, platform frame.
    fn reach_for(&self, s: &super::ArmSlot, apple: AppleId, x: f64) -> Option<interference::Reach> {
        let rec = self.apples.get(&apple)?;
        Some(interference::Reach::straight(collar_of(s), rec.world_m - Vector3::new(x, 0.0, 0.0)))
    }

    /// The body of an arm that stopped talking out of home, from its collar
    /// to where its last state put its tip.
    fn still_body(&self, s: &super::ArmSlot) -> Option<interference::Reach> {
        s.work.last_tip_m.filter(|_| s.still_out()).map(|tip| interference::Reach::straight(collar_of(s), tip))
    }
}

/// An arm's collar, platform frame.
fn collar_of(s: &super::ArmSlot) -> Vector3<f64> {
    s.reach.mount.arm_to_platform.translation.vector
}
