//! Continuous motion planned with the picks: the speed the platform may
//! drive at, from the apples ahead and what each arm can get done before
//! they pass, ordered to the drive as a capped-speed lease.
//!
//! Each waiting apple is counted once, at the working arm whose window on
//! it closes last (its last chance). Each arm then has a queue of apples by
//! the x at which they are lost; to pick the k-th of them in time, the arm
//! needs what is left of its running pick plus k pick cycles before the
//! platform reaches that x, which caps the speed at the room left over that
//! time (the earliest-deadline-first test, per arm). A running pick caps it
//! too: its apple must stay in reach until the pick is expected to end.
//! The slowest of these, never above the configured speed nor below a
//! floor (a share of it), is the plan.

use super::Coordinator;
use crate::tuning::{SPEED_FLOOR_SHARE, SPEED_LEASE_S, SPEED_LOOKAHEAD_M, SPEED_PLAN_PERIOD_S, SPEED_RESEND_S, SPEED_STEP_SHARE};
use std::collections::BTreeMap;
use vinebank_msg::{ArmId, Message, PlatformCommand, PlatformOrder};

impl Coordinator {
    /// Whether this coordinator plans the continuous platform's speed: a
    /// policy that drives the platform, on a platform that does not stop.
    #[must_use]
    pub(super) fn plans_speed(&self) -> bool {
        self.params.stop_spacing_m.is_none() && self.plans_motion()
    }

    /// The speed the picks are planned at, m/s: the planned speed where the
    /// coordinator plans it, else the configured one.
    #[must_use]
    pub(super) fn planning_speed_mps(&self) -> f64 {
        if self.plans_speed() { self.planned_speed_mps.min(self.params.cruise_speed_mps) } else { self.params.cruise_speed_mps }
    }

    /// Every [`SPEED_PLAN_PERIOD_S`], plans the speed again and orders it
    /// when it changed by more than [`SPEED_STEP_SHARE`] or the last order
    /// is [`SPEED_RESEND_S`] old (each a lease of [`SPEED_LEASE_S`]).
    pub(super) fn speed_decision(&mut self, now_s: f64) {
        if !self.plans_speed() || now_s - self.speed_planned_s < SPEED_PLAN_PERIOD_S {
            return;
        }
        self.speed_planned_s = now_s;
        let v = self.speed_plan_mps(now_s);
        let changed = (v - self.planned_speed_mps).abs() > SPEED_STEP_SHARE * self.planned_speed_mps.max(1e-3);
        if v < self.planned_speed_mps {
            // Slower at once: the picks are planned at this speed from now on.
            self.planned_speed_mps = v;
        }
        if changed || now_s - self.last_speed_ordered_s >= SPEED_RESEND_S {
            self.planned_speed_mps = v;
            self.last_speed_ordered_s = now_s;
            self.ordered_speed_mps = v;
            self.ordered_speed_until_s = now_s + SPEED_LEASE_S;
            self.stats.speed_orders += 1;
            let order = PlatformOrder::Speed { max_speed_mps: v, for_s: SPEED_LEASE_S };
            self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, order }));
            self.dirty = true;
        }
    }

    /// The fastest the platform may drive now without losing an apple a
    /// working arm could still pick, by the rule of this module, m/s.
    #[must_use]
    pub(super) fn speed_plan_mps(&self, now_s: f64) -> f64 {
        let cruise = self.params.cruise_speed_mps;
        let x = self.platform_x_m(now_s);
        let margin = self.params.min_window_left_m;
        let mut v = cruise;
        // What is left of each arm's running pick, s; and the cap it sets.
        let mut busy_s: BTreeMap<ArmId, f64> = BTreeMap::new();
        for s in self.arms.values().filter(|s| s.workable()) {
            let estimate = s.tally.cycle_estimate_s;
            let Some(apple) = s.work.apple else { continue };
            let left_s = s.work.busy_since_s.map_or(estimate, |since| (estimate - (now_s - since)).max(0.0));
            busy_s.insert(s.reach.arm, left_s);
            if s.work.holding == Some(apple) {
                continue; // off the tree: it goes with the arm
            }
            let Some(rec) = self.apples.get(&apple) else { continue };
            let closes = rec.last_close_x_m(|w| w.arm == s.reach.arm && w.contains(x));
            if closes.is_finite() && left_s > 0.0 {
                v = v.min(((closes - x).max(0.0)) / left_s);
            }
        }
        // The waiting apples ahead, each at its last chance.
        let mut lost_at: BTreeMap<ArmId, Vec<f64>> = BTreeMap::new();
        let (lo, hi) = self.bank_apple_x_range_m(x);
        for a in self.waiting.between(lo, hi + SPEED_LOOKAHEAD_M).filter_map(|id| self.apples.get(&id)) {
            let last = a
                .windows
                .iter()
                .filter(|w| w.to_x_m - x >= margin && !self.not_holdable.contains(&(w.arm, a.id)))
                .filter(|w| self.arms.get(&w.arm).is_some_and(|s| s.workable()))
                .max_by(|p, q| p.to_x_m.total_cmp(&q.to_x_m));
            if let Some(w) = last {
                lost_at.entry(w.arm).or_default().push(w.to_x_m - margin);
            }
        }
        for (arm, mut deadlines) in lost_at {
            let Some(slot) = self.arms.get(&arm) else { continue };
            let cycle = slot.tally.cycle_estimate_s.max(1e-3);
            deadlines.sort_by(f64::total_cmp);
            let busy = busy_s.get(&arm).copied().unwrap_or(0.0);
            for (k, at) in deadlines.iter().enumerate() {
                let need_s = busy + (k + 1) as f64 * cycle;
                v = v.min((at - x).max(0.0) / need_s);
            }
        }
        // Never below the floor: an apple no arm can start (deferred, its
        // neighbour busy) must not hold the platform for ever.
        v.max(cruise * SPEED_FLOOR_SHARE)
    }
}
