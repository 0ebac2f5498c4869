//! The end-of-run report (the keys `vinebank sim --report` writes).

use serde::Serialize;
use std::collections::BTreeMap;

/// One arm's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmReport {
    /// Arm id.
    pub arm: u16,
    /// Apples it put in the catcher.
    pub picks: u32,
    /// Share of the run it had an apple assigned.
    pub utilisation: f64,
    /// Mean assignment-to-report time of its picks, s (0 if none).
    pub mean_cycle_s: f64,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Scene and noise seed.
    pub seed: u64,
    /// Bank name.
    pub bank: String,
    /// Arms in the bank.
    pub arms: usize,
    /// Simulated time, s.
    pub sim_duration_s: f64,
    /// Wall-clock time of the run, s (not deterministic).
    pub wall_time_s: f64,
    /// Simulated seconds per wall second (not deterministic).
    pub sim_speed_x: f64,
    /// Apples in the scene.
    pub apples_total: usize,
    /// Apples some arm can hold at some point of the platform's path (ground truth).
    pub apples_reachable: usize,
    /// Apples the vision system reported.
    pub apples_detected: usize,
    /// Apples in a catcher.
    pub apples_picked: usize,
    /// Apples tried and missed.
    pub apples_missed: usize,
    /// Apples given up after arm failures.
    pub apples_failed: usize,
    /// Detected apples no arm could ever hold.
    pub apples_unreachable: usize,
    /// Reachable apples whose windows passed with no arm free.
    pub apples_never_reached: usize,
    /// Picked share of the reachable apples.
    pub picked_share_of_reachable: f64,
    /// Picks per hour of simulated time.
    pub apples_per_hour: f64,
    /// Mean pick cycle over all arms, s.
    pub mean_cycle_s: f64,
    /// Apples picked more than once (must be 0).
    pub double_picks: usize,
    /// Fruit let go over catching belts that fell further than the largest
    /// drop or missed the padding, as the plant saw the fruit (must be 0;
    /// always 0 without `[catcher]`).
    pub drops_over_limit: usize,
    /// The longest fall of a fruit onto a belt's padding, m (0 without
    /// `[catcher]`).
    pub worst_drop_m: f64,
    /// Picks whose grasp was outside the picking arm's workspace (must be 0).
    pub picks_outside_workspace: usize,
    /// Messages that failed to decode.
    pub malformed_messages: u64,
    /// Coordinator re-plans.
    pub replans: u64,
    /// Per arm.
    pub per_arm: Vec<ArmReport>,
    /// The planning policy.
    pub policy: String,
    /// Apples reachable and graspable as they really are, and detected at least once.
    pub apples_pickable: usize,
    /// Pickable apples that were picked (an apple just outside every cone
    /// that the gripper still caught within its grasp radius is picked but
    /// not pickable, so this can be less than `apples_picked`).
    pub apples_picked_pickable: usize,
    /// `apples_picked_pickable / apples_pickable`.
    pub picked_share_of_pickable: f64,
    /// The most pickable apples any policy could pick with this run's
    /// platform motion (a relaxation, see the coordinator's `bound` module).
    pub upper_bound_apples: usize,
    /// `1 - apples_picked_pickable / upper_bound_apples` (never below 0: the
    /// bound counts pickable apples only).
    pub gap_to_bound: f64,
    /// Every arm busy all the time at its physical per-pick bound.
    pub upper_bound_apples_per_hour: f64,
    /// The least time any policy could need to pick the pickable apples
    /// this run picked (`vinebank-coordinator::bound::least_time_to_pick_s`), s.
    pub least_time_s: f64,
    /// When this run's last pickable apple was reported picked, s.
    pub last_pick_s: f64,
    /// `1 - least_time_s / last_pick_s` (0 when nothing was picked).
    pub gap_to_time_bound: f64,
    /// Mean seconds per phase over the picks (`aim` .. `retract`).
    pub phase_means_s: BTreeMap<String, f64>,
    /// Mean of `cycle / physical bound` over the picks.
    pub mean_cycle_bound_ratio: f64,
    /// Grasp attempts, retries included.
    pub grasp_attempts: u32,
    /// Coordinator ticks at which two working arms' bodies were closer than
    /// one arm diameter (axis to axis, plus the motion between checks; must be 0).
    pub interference_violations: u64,
    /// The closest two working arms' bodies came, axis to axis, m (0 when never two at once).
    pub closest_bodies_m: f64,
    /// Stops the coordinator told the platform to leave before the dwell ran out.
    pub stops_left_early: u64,
    /// Stops the coordinator added between the configured ones (an apple's
    /// only windows lay between two stops).
    #[serde(default)]
    pub stops_added: u64,
    /// Stay orders the coordinator sent: each renews a lease that keeps the
    /// platform at a stop past its dwell while its arms have work there.
    #[serde(default)]
    pub stays_ordered: u64,
    /// Speed orders the coordinator sent to a continuous platform (its
    /// speed planned with the picks).
    #[serde(default)]
    pub speed_orders: u64,
    /// Short moves on the coordinator ordered while a full stop's move
    /// would lose apples, because arms stood without work (each loses nothing).
    #[serde(default)]
    pub hops: u64,
    /// Arms whose agent process died during the run (`--kill-arm`).
    #[serde(default)]
    pub dead_arms: Vec<u16>,
    /// Apples the coordinator took back from a dead, silent or restarted
    /// arm and gave to the others (its watchdog hand-back).
    #[serde(default)]
    pub apples_handed_back: u64,
}

impl Report {
    /// The report with the non-deterministic fields zeroed, for comparisons.
    #[must_use]
    pub fn deterministic(&self) -> Self {
        Self { wall_time_s: 0.0, sim_speed_x: 0.0, ..self.clone() }
    }
}
