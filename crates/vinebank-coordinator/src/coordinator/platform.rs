//! The platform: its odometry in, and at a stop the decision to leave it
//! early or to stop short of the configured next stop.

use super::{AppleState, Coordinator};
use crate::policy::StopInput;
use crate::tuning::STOP_INSIDE_WINDOW_M;
use std::collections::BTreeSet;
use vinebank_msg::coordinator_to_platform::STOP_MATCH_M;
use vinebank_msg::{ArmId, Message, PlatformCommand, PlatformOdometry};

impl Coordinator {
    /// The platform x believed at `now_s`.
    #[must_use]
    pub fn platform_x_m(&self, now_s: f64) -> f64 {
        self.platform_x_m + self.platform_speed_mps * (now_s - self.odometry_time_s).max(0.0)
    }

    /// The platform's odometry: where it is, how fast it goes, how long its stop lasts.
    pub(super) fn odometry(&mut self, o: &PlatformOdometry) {
        if o.x_m.is_finite() && o.speed_mps.is_finite() && o.time_s.is_finite() && !o.stop_left_s.is_nan() {
            // Starting or stopping changes which apples are feasible.
            if (o.speed_mps > 1e-9) != (self.platform_speed_mps > 1e-9) {
                self.dirty = true;
            }
            self.platform_x_m = o.x_m;
            self.stop_left_s = o.stop_left_s.max(0.0);
            self.platform_speed_mps = o.speed_mps;
            self.odometry_time_s = o.time_s;
        } else {
            self.stats.malformed += 1;
        }
    }

    /// At a stop, asks the policy whether to leave it, and orders it once.
    pub(super) fn platform_decision(&mut self, now_s: f64, x: f64, workable: &BTreeSet<ArmId>) {
        let dwelling = self.platform_speed_mps.abs() < 1e-9 && self.stop_left_s > 0.0 && self.stop_left_s.is_finite();
        let Some(spacing) = self.params.stop_spacing_m.filter(|_| dwelling) else { return };
        if self.leave_ordered_at_x_m.is_some_and(|s| (s - x).abs() < STOP_MATCH_M) {
            return;
        }
        let next = x + spacing;
        let margin = self.params.min_window_left_m;
        let lost_after_move = |last_close: f64| last_close < next + margin;
        let mut at_risk = 0;
        // Waiting apples that a working arm could start on here: only those near the bank.
        let (lo, hi) = self.bank_apple_x_range_m(x);
        for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
            // (Not a pair found not holdable right here: waiting for it would
            // only run the dwell out.)
            let startable = a.windows.iter().any(|w| {
                workable.contains(&w.arm) && w.contains(x) && w.to_x_m - x >= margin && !self.not_holdable.contains(&(w.arm, a.id))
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
            let closes = a.windows.iter().filter(|w| w.arm == arm && w.contains(x)).map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
            if lost_after_move(closes) {
                at_risk += 1;
            }
        }
        // Where to stop next: short of the configured next stop if some
        // apple's only chances lie between the two (inside a window ahead
        // that holds no later stop), at the first such chance.
        let stop_next_at_x_m = if self.policy.drives_platform() {
            let mut first: Option<f64> = None;
            for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
                let windows = || a.windows.iter().filter(|w| workable.contains(&w.arm));
                if windows().any(|w| w.holds_a_later_stop(x, spacing, margin)) {
                    continue;
                }
                for w in windows().filter(|w| w.from_x_m > x + STOP_MATCH_M && w.from_x_m < next) {
                    let at = (w.from_x_m + STOP_INSIDE_WINDOW_M).min(w.to_x_m - margin);
                    if at >= w.from_x_m && first.is_none_or(|f| at < f) {
                        first = Some(at);
                    }
                }
            }
            first
        } else {
            None
        };
        let stop = StopInput { stop_x_m: x, next_stop_x_m: stop_next_at_x_m.unwrap_or(next), at_risk };
        if self.policy.leave_stop(&stop) == Some(true) {
            self.leave_ordered_at_x_m = Some(x);
            self.stop_next_ordered_x_m = stop_next_at_x_m;
            self.stats.stops_left_early += 1;
            if stop_next_at_x_m.is_some() {
                self.stats.stops_added += 1;
            }
            self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, leave_stop_at_x_m: x, stop_next_at_x_m }));
        }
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
