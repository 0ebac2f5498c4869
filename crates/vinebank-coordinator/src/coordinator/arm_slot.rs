//! The coordinator's view of one arm: how it is heard ([`ArmLink`]), what
//! it is working on ([`ArmWork`]) and what its picks added up to
//! ([`PickTally`]).

use crate::reach::ArmReach;
use std::collections::VecDeque;
use vinebank_msg::{AppleId, ArmPhase};

/// The coordinator's view of one arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSlot {
    /// Geometry.
    pub reach: ArmReach,
    /// How it is heard: liveliness, silence, its process and clock.
    pub link: ArmLink,
    /// The apple it is on and the pick it reports.
    pub work: ArmWork,
    /// Its picks added up.
    pub tally: PickTally,
}

/// How an arm is heard: what the planner needs to know it may be given work.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmLink {
    /// Liveliness says it is there.
    pub alive: bool,
    /// How many times its agent's process has started, as its heartbeats
    /// say (0 before the first heartbeat).
    pub starts: u32,
    /// Why the planner leaves it out (`None`: it does not).
    pub excluded: Option<String>,
    /// When it was last heard (state, heartbeat, report), s.
    pub last_heard_s: Option<f64>,
    /// Since when it has been silent for longer than `arm_silence_s` (a
    /// hung process, or a cut link): no work meanwhile.
    pub silent_since_s: Option<f64>,
    /// Its heartbeats' stamps against their arrival, newest last, s: the
    /// clock offset plus each one's delay.
    pub(super) offset_samples_s: VecDeque<f64>,
    /// Its process's epoch, from its heartbeats (a new one: it restarted).
    pub(super) epoch: Option<u64>,
}

/// What an arm is working on, as the book gave it and as the arm reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmWork {
    /// The apple it is on.
    pub apple: Option<AppleId>,
    /// Last reported phase.
    pub phase: ArmPhase,
    /// The apple its gripper holds off the tree (it last reported it in
    /// Detach or Release): that pick no longer needs the platform to wait.
    pub holding: Option<AppleId>,
    /// When its apple goes back to the others, if it is gone or silent: its
    /// watchdog time after it was last heard, when its agent has surely
    /// given up a pick that held no fruit.
    pub reclaim_at_s: Option<f64>,
    /// The apple it held off the tree when it was lost: failed in the book,
    /// picked after all if the arm comes back and reports it picked.
    pub(super) lost_holding: Option<AppleId>,
    /// Since when its state says idle with no apple while the book has one
    /// assigned to it (an assignment it never got).
    pub(super) idle_without_apple_since_s: Option<f64>,
    /// The apple its last state says it is picking (`None`: none), until
    /// that pick's report: an arm still finishing a pick the book no longer
    /// gives it (reclaimed while it was hung or cut off) is not free.
    pub(super) reported_apple: Option<AppleId>,
    /// Since when it has had its apple, s (for [`PickTally::busy_s`]).
    pub(super) busy_since_s: Option<f64>,
    /// Over catching belts: where its pick will let go of the fruit, and
    /// where it started from, platform frame (the interference rule).
    pub(super) release_m: Option<nalgebra::Vector3<f64>>,
    pub(super) start_m: Option<nalgebra::Vector3<f64>>,
    /// Where its last pick left it (over a belt), until it is idle at home.
    pub(super) rests_at_m: Option<nalgebra::Vector3<f64>>,
    /// Its tip as its last state put it, platform frame: where the body of
    /// an arm that stopped talking out of home still is (a dead agent's
    /// motors hold), an obstacle for the interference rule until it is
    /// heard idle again.
    pub(super) last_tip_m: Option<nalgebra::Vector3<f64>>,
}

/// An arm's picks added up: what the run's report and the planner's cycle
/// estimate are made of.
#[derive(Debug, Clone, PartialEq)]
pub struct PickTally {
    /// Picks reported.
    pub picks: u32,
    /// Sum of the cycle times of its picks, s.
    pub pick_cycle_sum_s: f64,
    /// Time spent with an apple assigned, s.
    pub busy_s: f64,
    /// How long its next pick is expected to take, s: the configured
    /// estimate at first, then learned from its reports.
    pub cycle_estimate_s: f64,
    /// Picks reported with phase times.
    pub timed_picks: u32,
    /// Sums over those picks of the time per phase, s (aim .. retract).
    pub phase_sum_s: [f64; 6],
    /// Picks reported with a physical bound.
    pub bounded_picks: u32,
    /// Sum over those picks of `cycle_s / bound_s`.
    pub bound_ratio_sum: f64,
    /// The smallest `cycle_s / bound_s` of those picks (infinite before the first).
    pub bound_ratio_min: f64,
    /// Grasp attempts over all its picks.
    pub grasp_attempts: u32,
}

impl PickTally {
    /// How long its picks have spent from pulling the fruit off the tree
    /// to free (Detach, Release and Retract), s: the mean over its timed
    /// picks, or half its cycle estimate before the first.
    #[must_use]
    pub fn release_estimate_s(&self) -> f64 {
        if self.timed_picks == 0 {
            return 0.5 * self.cycle_estimate_s;
        }
        let detach = ArmPhase::PICK.iter().position(|p| *p == ArmPhase::Detach).unwrap_or(0);
        self.phase_sum_s[detach..].iter().sum::<f64>() / f64::from(self.timed_picks)
    }
}

impl ArmSlot {
    /// An arm not heard yet, idle, with no picks; its next pick expected to
    /// take `cycle_estimate_s`.
    #[must_use]
    pub(super) fn new(reach: ArmReach, cycle_estimate_s: f64) -> Self {
        Self {
            reach,
            link: ArmLink::default(),
            work: ArmWork {
                apple: None,
                phase: ArmPhase::Idle,
                holding: None,
                reclaim_at_s: None,
                lost_holding: None,
                idle_without_apple_since_s: None,
                reported_apple: None,
                busy_since_s: None,
                release_m: None,
                start_m: None,
                rests_at_m: None,
                last_tip_m: None,
            },
            tally: PickTally {
                picks: 0,
                pick_cycle_sum_s: 0.0,
                busy_s: 0.0,
                cycle_estimate_s,
                timed_picks: 0,
                phase_sum_s: [0.0; 6],
                bounded_picks: 0,
                bound_ratio_sum: 0.0,
                bound_ratio_min: f64::INFINITY,
                grasp_attempts: 0,
            },
        }
    }

    /// Its clock's offset from the coordinator's, s: the smallest of its
    /// recent heartbeats' `stamp - arrival` against the coordinator clock
    /// (the least delayed heartbeat bounds the offset best), negated so that
    /// a positive offset is an agent clock ahead. `None` before a heartbeat.
    #[must_use]
    pub fn clock_offset_s(&self) -> Option<f64> {
        // arrival - stamp = delay - offset, smallest at the least delay.
        self.link.offset_samples_s.iter().copied().reduce(f64::min).map(|d| -d)
    }

    /// Alive, heard, not halted and not left out: it may be given work and
    /// counts for the windows it can reach.
    #[must_use]
    pub fn workable(&self) -> bool {
        self.link.alive && self.work.phase != ArmPhase::Halted && self.link.excluded.is_none() && self.link.silent_since_s.is_none()
    }

    /// Out of home and not workable (gone, silent, halted or left out): its
    /// body stays where it was last heard, and no pick may come near it.
    #[must_use]
    pub fn still_out(&self) -> bool {
        !self.workable() && self.work.phase != ArmPhase::Idle
    }

    /// Ends its time with an apple at `now_s` (the apple itself is the caller's).
    pub(super) fn stop_busy(&mut self, now_s: f64) {
        if let Some(since) = self.work.busy_since_s.take() {
            self.tally.busy_s += now_s - since;
        }
    }
}
