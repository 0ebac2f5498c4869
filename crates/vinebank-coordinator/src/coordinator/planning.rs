//! The re-plan of each tick: which free arm may start on which waiting
//! apple (the candidates), the policy's plan, and the rules every started
//! pick keeps (a candidate, a free arm, a waiting apple, the interference
//! rule along the stretch the platform may drive meanwhile: `clearance.rs`).

use super::{AppleState, Coordinator};
use crate::policy::{Candidate, PlanInput};
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet};
use vinebank_msg::coordinator_to_platform::STOP_MATCH_M;
use vinebank_msg::{AppleId, ArmId, Assignment, Heartbeat, Message, PlatformCommand, PlatformOrder};

impl Coordinator {
    /// Re-plans if anything changed, expires apples whose windows passed,
    /// and queues assignments, platform commands and heartbeats.
    pub fn tick(&mut self, now_s: f64) {
        self.watch_arms(now_s);
        // First: a stopped motion plan repeats no order either.
        self.watch_motion(now_s);
        let started_s = *self.started_s.get_or_insert(now_s);
        if !self.stop_known && now_s - started_s >= self.params.stop_learn_s {
            self.stop_known = true;
            self.dirty = true;
        }
        if now_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = now_s + self.params.heartbeat_period_s;
            self.heartbeat_seq += 1;
            self.outbox.push(Message::Heartbeat(Heartbeat {
                arm: None,
                seq: self.heartbeat_seq,
                time_s: now_s,
                epoch: self.params.epoch_us,
                starts: self.params.starts,
                stop: self.stop_latch(),
                assignments_sent: self.assignment_seq,
            }));
            // Repeat a standing leave order (a lost message must not strand
            // the platform), never under a stop: the held arms are in the canopy.
            if let Some(stop_x) = self.leave_ordered_at_x_m
                && !self.stop_holds()
                && self.platform_speed_mps.abs() < 1e-9
                && (self.platform_x_m - stop_x).abs() < STOP_MATCH_M
            {
                let order = PlatformOrder::Leave { stop_x_m: stop_x, stop_next_at_x_m: self.stop_next_ordered_x_m };
                self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, order }));
            }
        }
        // Checked every tick: a stop's lease can run out while nothing else
        // changes (every arm busy, no outcome yet); and so is the speed.
        self.stay_decision(now_s);
        self.speed_decision(now_s);
        let x = self.platform_x_m(now_s);
        if self.stop_holds() || (!self.dirty && (x - self.planned_at_x_m).abs() < self.params.replan_distance_m) {
            // (Under a stop, or before its latch is known, no work is given out.)
            return;
        }
        self.dirty = false;
        self.planned_at_x_m = x;
        self.stats.replans += 1;
        self.expire(now_s, x);
        // (A NaN position, before the first rejection, clears too.)
        let moved = (x - self.not_holdable_at_x_m).abs();
        if moved.is_nan() || moved >= self.params.replan_distance_m {
            self.not_holdable.clear();
        }
        let speed = self.platform_speed_mps;
        // The speed a pick started now is carried at: the planned one where
        // the coordinator plans the continuous platform's speed.
        let cruise_mps = self.planning_speed_mps();
        // (None left once this stop has been ordered left: the odometry may
        // not say so yet.)
        let leaving = self.leave_ordered_at_x_m.is_some_and(|stop| (stop - x).abs() < STOP_MATCH_M);
        let stop_left = if leaving {
            0.0
        } else if self.plans_motion() && self.params.stop_spacing_m.is_some() && speed.abs() < 1e-9 {
            // It stays as long as moving on would lose an apple (a stay
            // lease), so a pick started here keeps its stop.
            f64::INFINITY
        } else {
            (self.stop_left_s - (now_s - self.odometry_time_s).max(0.0)).max(0.0)
        };
        let free: Vec<ArmId> = self
            .arms
            .values()
            .filter(|s| s.workable() && s.work.apple.is_none() && s.work.reported_apple.is_none())
            .map(|s| s.reach.arm)
            .collect();
        let workable: BTreeSet<ArmId> = self.arms.values().filter(|s| s.workable()).map(|s| s.reach.arm).collect();
        let (sharers, own_work_s) = if self.policy.drives_platform() && !free.is_empty() {
            self.shared_and_own_work(x, &workable)
        } else {
            (BTreeMap::new(), BTreeMap::new())
        };
        let mut candidates = Vec::new();
        for &arm in &free {
            let Some(slot) = self.arms.get(&arm) else { continue };
            let reach = slot.reach;
            let estimate_s = slot.tally.cycle_estimate_s;
            // Travel during one pick: none while the stop lasts, cruise speed after.
            let moving_s = if speed > 1e-9 { estimate_s } else { (estimate_s - stop_left).max(0.0) };
            let margin = self.params.min_window_left_m.max(moving_s * cruise_mps);
            let (lo, hi) = reach.apple_x_range_m(x);
            for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
                // (Nor one behind the body of an arm that died out of home:
                // it does not move, so the pair is not worth a policy's choice.)
                if self.not_holdable.contains(&(arm, a.id)) || self.blocked_by_a_still_arm(x, arm, a.id) {
                    continue;
                }
                let Some(w) = a.windows.iter().find(|w| w.arm == arm && w.contains(x)) else { continue };
                let left_m = w.to_x_m - x;
                if left_m < margin {
                    continue;
                }
                let last = a.last_close_x_m(|v| workable.contains(&v.arm)).max(w.to_x_m);
                candidates.push(Candidate {
                    arm,
                    apple: a.id,
                    window_closes_x_m: w.to_x_m,
                    last_window_closes_x_m: last,
                    distance_m: reach.to_arm(&a.world_m, x).norm(),
                    pick_estimate_s: estimate_s,
                    share_penalty_s: if sharers.get(&a.id).is_some_and(|n| *n > 1) {
                        own_work_s.get(&arm).copied().unwrap_or(0.0)
                    } else {
                        0.0
                    },
                });
            }
        }
        let input = PlanInput { now_s, platform_x_m: x, cruise_speed_mps: cruise_mps, free_arms: &free, candidates: &candidates };
        let plan = self.policy.plan(&input);
        // How far the platform may carry running picks before the next
        // decision: to the next stop while standing, a pick's travel while
        // driving or when the policy may order it on at any moment.
        // Parked for good (the row's end), it carries nothing anywhere: a
        // pick checked along a stretch it will never drive could be refused
        // for ever while the harvest waits for it.
        let parked = self.stop_left_s.is_infinite() && speed.abs() < 1e-9;
        let sweep_m = if parked {
            0.0
        } else if speed > 1e-9 || self.policy.drives_platform() {
            cruise_mps * self.params.cycle_estimate_s
        } else {
            self.params.stop_spacing_m.unwrap_or(0.0)
        };
        for (arm, apple) in plan {
            self.start_pick(now_s, x, sweep_m, arm, apple, &candidates);
        }
        let arms_without_work = free.iter().filter(|arm| !candidates.iter().any(|c| c.arm == **arm)).count();
        self.platform_decision(now_s, x, &workable, arms_without_work);
    }

    /// For the waiting apples near the bank at `x`: how many working arms
    /// could start on each here, and for each arm the work (s, at its cycle
    /// estimate) of the apples only it could start here.
    fn shared_and_own_work(&self, x: f64, workable: &BTreeSet<ArmId>) -> (BTreeMap<AppleId, usize>, BTreeMap<ArmId, f64>) {
        let margin = self.params.min_window_left_m;
        let mut sharers = BTreeMap::new();
        let mut own_work_s: BTreeMap<ArmId, f64> = BTreeMap::new();
        let (lo, hi) = self.bank_apple_x_range_m(x);
        for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
            let mut arms = a
                .windows
                .iter()
                .filter(|w| {
                    workable.contains(&w.arm) && w.contains(x) && w.to_x_m - x >= margin && !self.not_holdable.contains(&(w.arm, a.id))
                })
                .map(|w| w.arm);
            let Some(first) = arms.next() else { continue };
            let n = 1 + arms.filter(|arm| *arm != first).count();
            if n == 1 {
                *own_work_s.entry(first).or_default() += self.arms.get(&first).map_or(0.0, |s| s.tally.cycle_estimate_s);
            }
            sharers.insert(a.id, n);
        }
        (sharers, own_work_s)
    }

    /// Starts one planned pick, unless it breaks a rule: not a candidate, the
    /// arm already busy, the apple not waiting, or interference with a
    /// running pick. A policy's mistake is counted, never obeyed.
    pub(super) fn start_pick(&mut self, now_s: f64, x: f64, sweep_m: f64, arm: ArmId, apple: AppleId, candidates: &[Candidate]) {
        let busy = self.arms.get(&arm).is_none_or(|s| s.work.apple.is_some());
        let waiting = self.apples.get(&apple).is_some_and(|r| r.state == AppleState::Unassigned);
        if busy || !waiting || !candidates.iter().any(|c| c.arm == arm && c.apple == apple) {
            self.stats.plan_rejected += 1;
            return;
        }
        // The windows are searched at a few centimetres' resolution: the
        // exact workspace test, here and now, for the pairs actually started.
        let holds = self.arms.get(&arm).zip(self.apples.get(&apple)).is_some_and(|(s, r)| s.reach.holds(&r.world_m, x));
        if !holds {
            self.stats.not_holdable_deferred += 1;
            self.not_holdable.insert((arm, apple));
            self.not_holdable_at_x_m = x;
            // Plan again at once without the pair.
            self.dirty = true;
            return;
        }
        // Checked along the stretch at half the gap: every target moves with
        // the row by the same step, so two bodies' corresponding points move
        // by at most one step against each other between two checks, and
        // bodies a gap apart at each check stay three quarters of it apart
        // in between (0.11 m at 0.15 m: still clear of one arm diameter).
        let step_m = self.params.interference_gap_m.filter(|c| *c > 0.0).map_or(f64::INFINITY, |c| c / 2.0);
        let samples = if sweep_m > 0.0 && step_m.is_finite() { (sweep_m / step_m).ceil().clamp(1.0, 200.0) as usize } else { 1 };
        let mut sweep = (0..=samples).map(|i| x + sweep_m * i as f64 / samples as f64);
        // Over the belts, where it will let go of the fruit (the platform
        // carries the belts with the arms: one point in the platform frame).
        let release_m = self.release_point_m(arm, apple, x);
        let mut fixed = super::clearance::FixedBodies::default();
        if !sweep.all(|at| self.clear_of_running_picks(at, at - x, arm, apple, release_m, &mut fixed)) {
            self.stats.interference_deferred += 1;
            return;
        }
        let Some(rec) = self.apples.get_mut(&apple) else { return };
        rec.state = AppleState::Assigned { arm };
        rec.history.assignments += 1;
        rec.history.last_assigned_s = Some(now_s);
        self.waiting.remove(apple);
        let world = rec.world_m;
        if let Some(slot) = self.arms.get_mut(&arm) {
            slot.work.apple = Some(apple);
            slot.work.busy_since_s = Some(now_s);
            slot.work.release_m = release_m;
            slot.work.start_m = slot.work.rests_at_m.take();
        }
        self.stats.assignments += 1;
        let stop = self.stop_latch().unwrap_or_default();
        self.assignment_seq += 1;
        let (epoch, seq) = (self.params.epoch_us, self.assignment_seq);
        self.outbox.push(Message::Assignment(Assignment { arm, apple, apple_world_m: world.into(), epoch, seq, stop }));
    }

    /// Over catching belts, where `arm` would let go of `apple` picked with
    /// the platform at `x`, platform frame (`None`: no belts).
    pub(super) fn release_point_m(&self, arm: ArmId, apple: AppleId, x: f64) -> Option<Vector3<f64>> {
        let slot = self.arms.get(&arm)?;
        let planner = slot.reach.catch.as_ref()?;
        let rec = self.apples.get(&apple)?;
        let held = vinebank_model::ArmPose::from_cartesian(&slot.reach.to_arm(&rec.world_m, x));
        let plan = planner.plan(&held)?;
        Some(slot.reach.mount.to_platform(&plan.release.to_cartesian()))
    }
}
