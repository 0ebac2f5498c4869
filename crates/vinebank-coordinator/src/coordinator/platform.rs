//! The platform: its odometry in, and at a stop the decisions to leave it
//! early (and to stop short of the configured next stop) or to stay past
//! its dwell while moving on would lose apples.

use super::{AppleState, Coordinator};
use crate::policy::StopInput;
use crate::tuning::{MIN_STOP_ADVANCE_M, STAY_LEAD_S, STAY_LEASE_S, STAY_RESEND_S, STAY_STALL_S, STOP_INSIDE_WINDOW_M};
use std::collections::BTreeSet;
use vinebank_msg::coordinator_to_platform::STOP_MATCH_M;
use vinebank_msg::{ArmId, Message, PlatformCommand, PlatformOdometry, PlatformOrder};

impl Coordinator {
    /// The platform x believed at `now_s`.
    #[must_use]
    pub fn platform_x_m(&self, now_s: f64) -> f64 {
        self.platform_x_m + self.platform_speed_mps * (now_s - self.odometry_time_s).max(0.0)
    }

    /// The platform's odometry: where it is, how fast it goes, how long its stop lasts.
    pub(super) fn odometry(&mut self, now_s: f64, o: &PlatformOdometry) {
        if o.x_m.is_finite() && o.speed_mps.is_finite() && o.time_s.is_finite() && !o.stop_left_s.is_nan() {
            // Starting or stopping changes which apples are feasible.
            if (o.speed_mps > 1e-9) != (self.platform_speed_mps > 1e-9) {
                self.dirty = true;
                if o.speed_mps <= 1e-9 {
                    // A new stop: its arms have not had their chance yet.
                    self.last_progress_s = now_s;
                }
            }
            self.platform_x_m = o.x_m;
            self.stop_left_s = o.stop_left_s.max(0.0);
            self.platform_speed_mps = o.speed_mps;
            self.odometry_time_s = o.time_s;
            self.heard_odometry(now_s);
        } else {
            self.stats.malformed += 1;
        }
    }

    /// At a stop, asks the policy whether to leave it, and orders it once.
    pub(super) fn platform_decision(&mut self, now_s: f64, x: f64, workable: &BTreeSet<ArmId>, arms_without_work: usize) {
        let dwelling = self.platform_speed_mps.abs() < 1e-9 && self.stop_left_s > 0.0 && self.stop_left_s.is_finite();
        let Some(spacing) = self.params.stop_spacing_m.filter(|_| dwelling) else { return };
        if self.leave_ordered_at_x_m.is_some_and(|s| (s - x).abs() < STOP_MATCH_M) || self.motion_off.is_some() {
            return;
        }
        let at_risk = self.apples_at_risk(x, spacing, workable);
        // (Only worth working out where some arm stands without work.)
        let lossless_hop_m = if at_risk > 0 && arms_without_work > 0 { self.lossless_hop_m(x, spacing, workable) } else { 0.0 };
        let stop = StopInput { stop_x_m: x, next_stop_x_m: x + spacing, at_risk, arms_without_work, lossless_hop_m };
        if self.policy.leave_stop(&stop) == Some(true) {
            // Where to stop next, for a policy that drives the platform: as
            // far as loses nothing, or just that far when a full move would.
            let stop_next_at_x_m = if !self.policy.drives_platform() {
                None
            } else if at_risk > 0 {
                self.stats.hops += 1;
                Some(x + lossless_hop_m)
            } else {
                self.next_stop_x_m(x, spacing, workable)
            };
            self.leave_ordered_at_x_m = Some(x);
            self.leave_ordered_s = now_s;
            self.stop_next_ordered_x_m = stop_next_at_x_m;
            self.stats.stops_left_early += 1;
            match stop_next_at_x_m {
                _ if at_risk > 0 => {}
                Some(n) if n < x + spacing => self.stats.stops_added += 1,
                Some(_) => self.stats.stops_further += 1,
                None => {}
            }
            let order = PlatformOrder::Leave { stop_x_m: x, stop_next_at_x_m };
            self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, order }));
        }
    }

    /// Where a platform leaving the stop at `x` should stop next: as far on
    /// as it can without passing an apple by. Every apple still on the tree
    /// (waiting, or in a running pick) must be inside a working arm's
    /// window at that stop or at a later one, so the stop lies short of the
    /// x where its last window closes; and an apple not yet detected (past
    /// the furthest one seen) must be too: it stays in reach at least until
    /// it is straight ahead of the rearmost collar, which bounds how far a
    /// stop may go beyond the configured next one. Far from where the bank last
    /// picked, every column of the bank meets fresh fruit; where an apple's
    /// only chances lie short of the configured next stop, the stop is
    /// added there. `None`: the configured next stop.
    fn next_stop_x_m(&self, x: f64, spacing: f64, workable: &BTreeSet<ArmId>) -> Option<f64> {
        // A stop inside a window by the margin a pick needs there, and a
        // little more (at exactly the margin, rounding may leave the apple
        // just short of it, and the stop after would pass it by).
        let margin = self.params.min_window_left_m + STOP_INSIDE_WINDOW_M;
        let configured = x + spacing;
        let least = x + MIN_STOP_ADVANCE_M;
        // An apple at row x `a` is in reach no later than platform x `a - lo_offset` (a bound
        // wider than any window), and until at least `a - rear_m`: straight ahead of the
        // rearmost collar, where every arm reaches.
        let lo_offset_m = self.bank_apple_x_range_m(0.0).0;
        let rear_m = self.rearmost_collar_x_m();
        let mut next = (self.seen_to_x_m - rear_m - margin).max(configured);
        let closes_for =
            |a: &super::AppleRecord, arm: Option<ArmId>| a.last_close_x_m(|w| workable.contains(&w.arm) && arm.is_none_or(|m| m == w.arm));
        // (Only apples whose last chance can lie short of `next` matter.)
        for a in self.waiting.between(x + lo_offset_m, next + rear_m + STOP_MATCH_M).filter_map(|id| self.apples.get(&id)) {
            let last = closes_for(a, None) - margin;
            if last >= least {
                next = next.min(last);
            }
        }
        for s in self.arms.values() {
            let Some(a) = s.work.apple.filter(|a| s.work.holding != Some(*a)).and_then(|a| self.apples.get(&a)) else { continue };
            let last = closes_for(a, Some(s.reach.arm)) - margin;
            if last >= least {
                next = next.min(last);
            }
        }
        ((next - configured).abs() >= STOP_MATCH_M).then_some(next)
    }

    /// How far the platform may move on from `x` (at most `spacing`)
    /// without passing an apple by: every waiting apple that a working arm
    /// can still start on, here or further on, and every running pick's
    /// apple still on the tree, stays inside a window with a pick's margin
    /// left (and a little more, see [`STOP_INSIDE_WINDOW_M`]), m (0 when
    /// none may move at all).
    fn lossless_hop_m(&self, x: f64, spacing: f64, workable: &BTreeSet<ArmId>) -> f64 {
        let margin = self.params.min_window_left_m + STOP_INSIDE_WINDOW_M;
        let start_margin = self.params.min_window_left_m;
        let mut furthest = x + spacing;
        // (Only apples whose last chance can lie short of it matter: one at
        // row x `a` stays in reach until it is straight ahead of the
        // rearmost collar, platform x `a - rear_m`.)
        let lo_offset_m = self.bank_apple_x_range_m(0.0).0;
        let rear_m = self.rearmost_collar_x_m();
        for a in self.waiting.between(x + lo_offset_m, furthest + rear_m + STOP_MATCH_M).filter_map(|id| self.apples.get(&id)) {
            // Still to be started on by some working arm, here or later.
            let last = a.last_close_x_m(|w| workable.contains(&w.arm) && !self.not_holdable.contains(&(w.arm, a.id)));
            if last - x >= start_margin {
                furthest = furthest.min(last - margin);
            }
        }
        for s in self.arms.values() {
            let Some(a) = s.work.apple.filter(|a| s.work.holding != Some(*a)).and_then(|a| self.apples.get(&a)) else { continue };
            furthest = furthest.min(a.last_close_x_m(|w| w.arm == s.reach.arm) - margin);
        }
        (furthest - x).max(0.0)
    }

    /// Apples, waiting or being picked, that moving on from the stop at `x`
    /// to the next one `spacing` ahead would lose: no working arm could
    /// start on them (or go on holding them) from a later stop.
    fn apples_at_risk(&self, x: f64, spacing: f64, workable: &BTreeSet<ArmId>) -> usize {
        let next = x + spacing;
        let margin = self.params.min_window_left_m;
        let lost_after_move = |last_close: f64| last_close < next + margin;
        let mut at_risk = 0;
        // Waiting apples that a working arm could start on here: only those near the bank.
        let (lo, hi) = self.bank_apple_x_range_m(x);
        for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
            // (Not a pair found not holdable right here: waiting for it would
            // only run the dwell out.
            // Nor one behind the body of an arm that died out of home: it
            // stays blocked for as long as the platform stands here.)
            let startable = a.windows.iter().any(|w| {
                workable.contains(&w.arm)
                    && w.contains(x)
                    && w.to_x_m - x >= margin
                    && !self.not_holdable.contains(&(w.arm, a.id))
                    && !self.blocked_by_a_still_arm(x, w.arm, a.id)
            });
            // Lost by moving on unless a working arm can start on it at a
            // later stop (a window that falls between stops is passed by).
            let later = a.windows.iter().any(|w| workable.contains(&w.arm) && w.holds_a_later_stop(x, spacing, margin));
            if startable && !later {
                at_risk += 1;
            }
        }
        // Apples being picked: at most one per arm. One the gripper holds
        // (Detach on) has left the tree with the arm: moving on loses nothing.
        for (arm, a, holding) in self.arms.values().filter_map(|s| Some((s.reach.arm, self.apples.get(&s.work.apple?)?, s.work.holding))) {
            if holding == Some(a.id) || a.state != (AppleState::Assigned { arm }) {
                continue;
            }
            let closes = a.last_close_x_m(|w| w.arm == arm && w.contains(x));
            if lost_after_move(closes) {
                at_risk += 1;
            }
        }
        at_risk
    }

    /// Near the end of a stop's time, asks the policy whether to stay for
    /// the apples moving on would lose, and renews the stay lease if so:
    /// only while the bank makes progress here (a pick report, or the
    /// platform's arrival, within [`STAY_STALL_S`]: arms that die mid-pick
    /// again and again do not hold it), never under the emergency stop, never
    /// after the stop was ordered left. Each lease is [`STAY_LEASE_S`] on the
    /// drive's clock; one goes out when the stop has less than
    /// [`STAY_LEAD_S`] left, at most every [`STAY_RESEND_S`].
    pub(super) fn stay_decision(&mut self, now_s: f64) {
        let x = self.platform_x_m;
        let left_s = self.stop_left_s - (now_s - self.odometry_time_s).max(0.0);
        let standing = self.platform_speed_mps.abs() < 1e-9 && self.stop_left_s.is_finite() && self.stop_left_s > 0.0;
        let Some(spacing) = self.params.stop_spacing_m.filter(|_| standing && left_s < STAY_LEAD_S) else { return };
        if self.leave_ordered_at_x_m.is_some_and(|s| (s - x).abs() < STOP_MATCH_M)
            || now_s - self.last_stay_ordered_s < STAY_RESEND_S
            || now_s - self.last_progress_s.max(self.started_s.unwrap_or(now_s)) > STAY_STALL_S
            || self.stop_holds()
            || self.motion_off.is_some()
        {
            return;
        }
        let workable: BTreeSet<ArmId> = self.arms.values().filter(|s| s.workable()).map(|s| s.reach.arm).collect();
        let at_risk = self.apples_at_risk(x, spacing, &workable);
        let stop = StopInput { stop_x_m: x, next_stop_x_m: x + spacing, at_risk, arms_without_work: 0, lossless_hop_m: 0.0 };
        if self.policy.stay_at_stop(&stop) {
            self.last_stay_ordered_s = now_s;
            self.stats.stays_ordered += 1;
            let order = PlatformOrder::Stay { stop_x_m: x, for_s: STAY_LEASE_S };
            self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, order }));
        }
    }

    /// The platform-frame x of the rearmost collar, m: an apple stays in
    /// reach at least until it is straight ahead of it.
    fn rearmost_collar_x_m(&self) -> f64 {
        self.params.arms.iter().map(|r| r.mount.arm_to_platform.translation.vector.x).fold(f64::INFINITY, f64::min)
    }

    /// The row-frame x of every apple any arm could hold with the platform at `x`, m.
    pub(super) fn bank_apple_x_range_m(&self, x: f64) -> (f64, f64) {
        self.params
            .arms
            .iter()
            .map(|r| r.apple_x_range_m(x))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
    }
}
