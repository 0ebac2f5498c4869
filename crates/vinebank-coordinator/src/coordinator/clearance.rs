//! The interference rule as the coordinator applies it to one planned
//! pick: against every pick running now (on the tree its body moves with
//! the row; holding its fruit off the tree it stays where its last state
//! put it), and against the bodies of arms that stopped talking out of
//! home (they stay where they were until heard idle).

use super::Coordinator;
use crate::interference::{self, PickSweep};
use crate::tuning::HOLD_ENDS_WITHIN;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use vinebank_msg::{AppleId, ArmId, ArmPhase};

/// The bodies of other arms that do not move with the row while the
/// platform drives (an arm carrying its fruit off the tree, one resting
/// where it let go, one that stopped talking out of home): the same at
/// every point of one start's sweep, so each is worked out once for the
/// sweep instead of at each point. Built from `&Coordinator` state that
/// the sweep does not change; dropped with the sweep.
#[derive(Debug, Default)]
pub(super) struct FixedBodies {
    by_arm: BTreeMap<ArmId, FixedOf>,
}

/// One arm's fixed bodies; `None` until first asked for, then what was
/// worked out (itself `None` when the arm has no such body).
#[derive(Debug, Default)]
struct FixedOf {
    carrying: Option<Option<PickSweep>>,
    resting_at_release: Option<Option<PickSweep>>,
    resting: Option<Option<PickSweep>>,
    still: Option<Option<PickSweep>>,
}

/// The memo's entry, working it out on first use.
fn once(slot: &mut Option<Option<PickSweep>>, make: impl FnOnce() -> Option<PickSweep>) -> Option<&PickSweep> {
    slot.get_or_insert_with(make).as_ref()
}

impl Coordinator {
    /// The interference rule against every pick running now, with the
    /// platform at `x`, `ahead_m` on from where the pick would start
    /// (checked along the stretch it may drive during the pick), and
    /// against the bodies of arms that stopped talking out of home.
    /// `fixed` carries the bodies that are the same at every point of the
    /// sweep from one point to the next.
    pub(super) fn clear_of_running_picks(
        &self,
        x: f64,
        ahead_m: f64,
        arm: ArmId,
        apple: AppleId,
        release_m: Option<Vector3<f64>>,
        fixed: &mut FixedBodies,
    ) -> bool {
        let Some(gap_m) = self.params.interference_gap_m.filter(|c| *c > 0.0) else { return true };
        let Some(me) = self.arms.get(&arm) else { return true };
        let Some(target) = self.target_m(apple, x) else { return true };
        // Every body lies within its longest reach of its collar: arms
        // whose reaches cannot meet need no bodies worked out.
        let my_reach_m =
            [Some(target), release_m, me.work.rests_at_m].into_iter().flatten().map(|p| (p - collar_of(me)).norm()).fold(0.0, f64::max);
        let mut mine = None;
        let cruise_mps = self.planning_speed_mps();
        self.arms.values().filter(|s| s.reach.arm != arm).all(|s| {
            let their_reach_m = self.longest_reach_m(s, x);
            if (collar_of(me) - collar_of(s)).norm() >= my_reach_m + their_reach_m + gap_m {
                return true;
            }
            let mine = mine.get_or_insert_with(|| PickSweep::pick(&me.reach, &target, release_m.as_ref(), me.work.rests_at_m.as_ref()));
            let memo = fixed.by_arm.entry(s.reach.arm).or_default();
            let on_the_row;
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
                            once(&mut memo.carrying, || Some(PickSweep::carrying(&s.reach, &tip, release_m.as_ref())))
                        }
                        (None, Some(rest)) => once(&mut memo.resting_at_release, || Some(PickSweep::standing(&s.reach, &rest, false))),
                        (None, None) => None,
                    }
                }
                Some(a) => {
                    on_the_row =
                        self.target_m(a, x).map(|t| PickSweep::pick(&s.reach, &t, s.work.release_m.as_ref(), s.work.start_m.as_ref()));
                    on_the_row.as_ref()
                }
                // Free, but still out where it let go of its last fruit.
                None => once(&mut memo.resting, || {
                    s.work
                        .rests_at_m
                        .filter(|_| s.work.phase != ArmPhase::Idle && s.workable())
                        .map(|p| PickSweep::standing(&s.reach, &p, false))
                }),
            };
            if !running.is_none_or(|o| interference::compatible(mine, o, gap_m)) {
                return false;
            }
            once(&mut memo.still, || self.still_body(s)).is_none_or(|o| interference::compatible(mine, o, gap_m))
        })
    }

    /// The farthest from its collar any body of `s` may be with the
    /// platform at `x` (its pick's target, where it starts from and lets
    /// go, where it rests, its last reported tip), m: a body of the
    /// model's curve never leaves the ball of its tip's distance.
    fn longest_reach_m(&self, s: &super::ArmSlot, x: f64) -> f64 {
        let target = s.work.apple.and_then(|a| self.target_m(a, x));
        [target, s.work.release_m, s.work.start_m, s.work.rests_at_m, s.work.last_tip_m]
            .into_iter()
            .flatten()
            .map(|p| (p - collar_of(s)).norm())
            .fold(0.0, f64::max)
    }

    /// Whether the body of an arm that stopped talking out of home stands in
    /// the way of `arm`'s pick of `apple` with the platform at `x`, swept as
    /// [`Self::start_pick`] sweeps it there (from where the arm rests, and
    /// over belts on to its release): no pick can start on it until the
    /// platform has carried it clear. The harvest's end is judged by this
    /// test, so it must refuse no less than the start does, or the harvest
    /// waits for ever on an apple no start takes.
    pub(super) fn blocked_by_a_still_arm(&self, x: f64, arm: ArmId, apple: AppleId) -> bool {
        let Some(gap_m) = self.params.interference_gap_m.filter(|c| *c > 0.0) else { return false };
        let mut bodies = self.arms.values().filter(|s| s.reach.arm != arm).filter_map(|s| self.still_body(s)).peekable();
        // (Almost always none: then no reach is worked out.)
        if bodies.peek().is_none() {
            return false;
        }
        let Some((me, target)) = self.arms.get(&arm).zip(self.target_m(apple, x)) else { return false };
        let release_m = self.release_point_m(arm, apple, x);
        let mine = PickSweep::pick(&me.reach, &target, release_m.as_ref(), me.work.rests_at_m.as_ref());
        bodies.any(|o| !interference::compatible(&mine, &o, gap_m))
    }

    /// Where `apple` is with the platform at `x`, platform frame.
    fn target_m(&self, apple: AppleId, x: f64) -> Option<Vector3<f64>> {
        self.apples.get(&apple).map(|rec| rec.world_m - Vector3::new(x, 0.0, 0.0))
    }

    /// The body of an arm that stopped talking out of home, through where
    /// its last state put its tip.
    fn still_body(&self, s: &super::ArmSlot) -> Option<PickSweep> {
        s.work.last_tip_m.filter(|_| s.still_out()).map(|tip| PickSweep::standing(&s.reach, &tip, s.work.holding.is_some()))
    }
}

/// An arm's collar, platform frame.
fn collar_of(s: &super::ArmSlot) -> Vector3<f64> {
    s.reach.mount.arm_to_platform.translation.vector
}
