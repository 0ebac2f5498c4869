//! What the coordinator tells an operator: the status report, the means
//! over the picks, and whether the harvest is over.

use super::{ArmSlot, Coordinator};
use crate::tuning::STATUS_APPLES_LISTED;
use std::collections::BTreeMap;
use vinebank_msg::{AppleEntry, AppleStateKind, ArmId, ArmQueue, CoordinatorStatusReport, PHASE_NAMES};

/// Why the status leaves out an arm of the bank that was never heard: no
/// liveliness token and no heartbeat since the coordinator started (its
/// agent not started, or still trying to reach the router over its link).
pub const NEVER_HEARD: &str = "never heard: its agent (or its host's gateway) has not reached the router yet";

impl Coordinator {
    /// Whether the harvest is over: the platform will not move again, no
    /// arm is on an apple, and no waiting apple is in reach of a free arm.
    #[must_use]
    pub fn harvest_finished(&self, now_s: f64) -> bool {
        let parked = self.stop_left_s.is_infinite() && self.platform_speed_mps.abs() < 1e-9;
        if !parked || !self.pending.is_empty() || self.arms.values().any(|s| s.work.apple.is_some()) {
            return false;
        }
        let x = self.platform_x_m(now_s);
        if self.stop_holds() {
            return false; // stopped, not finished
        }
        let workable = |arm: ArmId| self.arms.get(&arm).is_some_and(ArmSlot::workable);
        // The same test `tick` applies when parked: in the window, with the
        // margin left, not a pair the exact workspace test refused here, and
        // not behind the body of an arm that died out of home (parked,
        // nothing changes either).
        let margin = self.params.min_window_left_m;
        let (lo, hi) = self.bank_apple_x_range_m(x);
        !self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)).any(|a| {
            a.windows.iter().any(|w| {
                w.contains(x)
                    && w.to_x_m - x >= margin
                    && workable(w.arm)
                    && !self.not_holdable.contains(&(w.arm, a.id))
                    && !self.blocked_by_a_still_arm(x, w.arm, a.id)
            })
        })
    }

    /// The book as a status report (re-plan latency is the runner's to fill in).
    #[must_use]
    pub fn status_report(&self, now_s: f64) -> CoordinatorStatusReport {
        let mut by_state: BTreeMap<AppleStateKind, usize> = AppleStateKind::ALL.into_iter().map(|k| (k, 0)).collect();
        for a in self.apples.values() {
            *by_state.entry(a.state.kind()).or_insert(0) += 1;
        }
        let apples: Vec<AppleEntry> = self
            .apples
            .values()
            .take(STATUS_APPLES_LISTED)
            .map(|a| {
                let (state, arm, reason) = (a.state.kind(), a.state.arm(), a.state.reason().map(str::to_owned));
                AppleEntry { apple: a.id, state, arm, reason, world_m: a.world_m.into(), diameter_m: Some(a.diameter_m) }
            })
            .collect();
        let apples_unlisted = self.apples.len() - apples.len();
        CoordinatorStatusReport {
            time_s: now_s,
            apples_by_state: by_state,
            arms: self
                .arms
                .values()
                .map(|s| ArmQueue {
                    arm: s.reach.arm,
                    alive: s.link.alive,
                    phase: s.work.phase,
                    queue: s.work.apple.into_iter().collect(),
                    picks: s.tally.picks,
                    starts: s.link.starts,
                    clock_offset_ms: s.clock_offset_s().map(|o| o * 1e3),
                    excluded: match s.link.silent_since_s {
                        Some(t) => Some(format!(
                            "silent for {:.1} s (no state or heartbeat): a hung process or a cut link",
                            (now_s - t).max(0.0) + self.params.arm_silence_s
                        )),
                        None if !s.link.alive && s.link.starts == 0 && !self.arm_events.iter().any(|e| e.arm == s.reach.arm) => {
                            Some(NEVER_HEARD.to_owned())
                        }
                        None => s.link.excluded.clone(),
                    },
                })
                .collect(),
            arm_events: self.arm_events.clone(),
            apples,
            finished: self.harvest_finished(now_s),
            platform_x_m: self.platform_x_m(now_s),
            malformed_messages: self.stats.malformed,
            replans: self.stats.replans,
            adopted: self.stats.adopted,
            replan_p50_us: 0.0,
            replan_max_us: 0.0,
            replan_last_us: 0.0,
            policy: self.policy.name().to_owned(),
            phase_means_s: self.phase_means_s(),
            mean_cycle_bound_ratio: self.mean_cycle_bound_ratio(),
            apples_pending: self.pending.len(),
            stop: self.stop_latch(),
            epoch_us: self.params.epoch_us,
            starts: self.params.starts,
            wire_version: vinebank_msg::WIRE_VERSION,
            foreign_versions: BTreeMap::new(),
            reclaimed: self.stats.reclaimed,
            lost_assignments: self.stats.lost_assignments,
            motion: self.motion_off.clone(),
            detections_refused: self.stats.detections_refused,
            apples_refused: self.stats.apples_refused,
            apples_unlisted,
        }
    }

    /// Mean time per phase over every arm's picks, s, by lower-case phase name.
    #[must_use]
    pub fn phase_means_s(&self) -> BTreeMap<String, f64> {
        let n: u32 = self.arms.values().map(|s| s.tally.timed_picks).sum();
        PHASE_NAMES
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let sum: f64 = self.arms.values().map(|s| s.tally.phase_sum_s[i]).sum();
                ((*name).to_owned(), if n > 0 { sum / f64::from(n) } else { 0.0 })
            })
            .collect()
    }

    /// Mean `cycle / bound` over every arm's picks (0 before the first).
    #[must_use]
    pub fn mean_cycle_bound_ratio(&self) -> f64 {
        let n: u32 = self.arms.values().map(|s| s.tally.bounded_picks).sum();
        let sum: f64 = self.arms.values().map(|s| s.tally.bound_ratio_sum).sum();
        if n > 0 { sum / f64::from(n) } else { 0.0 }
    }
}
