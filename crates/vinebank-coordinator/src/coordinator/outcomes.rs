//! Pick reports in: the apple's fate, the arm's tally and the cycle time
//! the planner expects of its next pick.

use super::{AppleState, Coordinator};
use crate::tuning::CYCLE_LEARNING_RATE;
use vinebank_msg::{PickReport, PickResult};

impl Coordinator {
    /// An arm's pick report: the apple's fate (a failure re-plans until
    /// `max_failures`), the arm free again, its tally and cycle estimate.
    pub(super) fn report(&mut self, now_s: f64, r: &PickReport) {
        self.heard(now_s, r.arm);
        let Some(slot) = self.arms.get_mut(&r.arm) else {
            self.stats.malformed += 1;
            return;
        };
        if slot.work.reported_apple == Some(r.apple) {
            slot.work.reported_apple = None; // that pick is over, whatever the book thinks
            self.dirty = true;
        }
        if slot.work.apple != Some(r.apple) {
            // The fruit a lost arm held, in its catcher after all.
            if slot.work.lost_holding == Some(r.apple) && r.result == PickResult::Picked {
                slot.work.lost_holding = None;
                slot.tally.picks += 1;
                slot.tally.pick_cycle_sum_s += r.cycle_s;
                if let Some(rec) = self.apples.get_mut(&r.apple) {
                    rec.state = AppleState::Picked { arm: r.arm };
                    rec.history.finished_s = Some(now_s);
                    rec.history.cycle_s = Some(r.cycle_s);
                }
                return;
            }
            self.stats.stale_reports += 1;
            return;
        }
        slot.work.apple = None;
        // Picked over a belt: the arm is where it let go of the fruit; else home.
        slot.work.rests_at_m = if r.result == PickResult::Picked { slot.work.release_m } else { None };
        slot.work.release_m = None;
        slot.work.start_m = None;
        slot.stop_busy(now_s);
        self.last_progress_s = now_s;
        slot.tally.grasp_attempts = slot.tally.grasp_attempts.saturating_add(r.grasp_attempts);
        let timed = r.cycle_s > 0.0 && r.cycle_s.is_finite() && r.phases_s.iter().all(|p| p.is_finite());
        if timed && r.result == PickResult::Picked {
            slot.tally.timed_picks += 1;
            for (sum, p) in slot.tally.phase_sum_s.iter_mut().zip(r.phases_s) {
                *sum += p;
            }
            if r.bound_s > 0.0 && r.bound_s.is_finite() {
                slot.tally.bound_ratio_sum += r.cycle_s / r.bound_s;
                slot.tally.bound_ratio_min = slot.tally.bound_ratio_min.min(r.cycle_s / r.bound_s);
                slot.tally.bounded_picks += 1;
            }
            slot.tally.cycle_estimate_s += CYCLE_LEARNING_RATE * (r.cycle_s - slot.tally.cycle_estimate_s);
        }
        let Some(rec) = self.apples.get_mut(&r.apple) else {
            // An adopted pick of an apple never detected here: done with it.
            if self.adopted.remove(&r.apple).is_none() {
                self.stats.malformed += 1;
            }
            return;
        };
        rec.state = match &r.result {
            PickResult::Picked => {
                slot.tally.picks += 1;
                slot.tally.pick_cycle_sum_s += r.cycle_s;
                AppleState::Picked { arm: r.arm }
            }
            PickResult::Missed(reason) => AppleState::Missed { arm: r.arm, reason: reason.clone() },
            PickResult::Failed(reason) => {
                rec.failures += 1;
                if rec.failures >= self.params.max_failures {
                    AppleState::Failed { reason: reason.clone() }
                } else {
                    self.waiting.insert(r.apple, rec.world_m.x);
                    AppleState::Unassigned
                }
            }
        };
        if rec.state.is_final() {
            rec.history.finished_s = Some(now_s);
        }
        if !matches!(r.result, PickResult::Failed(_)) {
            rec.history.cycle_s = Some(r.cycle_s);
        }
        self.dirty = true;
    }
}
