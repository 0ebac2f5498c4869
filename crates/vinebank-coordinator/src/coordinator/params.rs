//! The coordinator's tuning, as a bank's config gives it, and its counters.

use crate::reach::ArmReach;
use crate::tuning::{ODOMETRY_LOST_MIN_S, ODOMETRY_LOST_PERIODS};
use serde::Serialize;

/// Coordinator tuning.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinatorParams {
    /// The arms.
    pub arms: Vec<ArmReach>,
    /// How long a pick takes, for feasibility against a closing window, s.
    pub cycle_estimate_s: f64,
    /// An apple must stay in reach at least this far along the path, m.
    pub min_window_left_m: f64,
    /// The platform's driving speed, m/s: with the odometry's time left at a
    /// stop, how far it may travel during one pick (an apple is only started
    /// if it stays in reach that far ahead).
    pub cruise_speed_mps: f64,
    /// Failed attempts after which an apple is `Failed`.
    pub max_failures: u32,
    /// Coordinator heartbeat period, s.
    pub heartbeat_period_s: f64,
    /// Re-plan when the platform has moved this far since the last plan, m.
    pub replan_distance_m: f64,
    /// Stop-and-go: distance between stops, m (`None` for continuous motion).
    pub stop_spacing_m: Option<f64>,
    /// Interference rule: every body two concurrent picks take (the model's
    /// sagging curves) stays this far apart, centre line to centre line
    /// (`None`: no rule), m.
    pub interference_gap_m: Option<f64>,
    /// This coordinator's epoch: its start, us since the Unix epoch. Every
    /// assignment carries it; agents refuse older ones.
    pub epoch_us: u64,
    /// How many times the coordinator's process has started.
    pub starts: u32,
    /// How long after its first tick the coordinator waits for the arms'
    /// heartbeats (and the emergency-stop latch they carry) before it plans
    /// without the silent ones, s.
    pub stop_learn_s: f64,
    /// An arm whose clock is further than this from the coordinator's is
    /// not planned with (reach windows hang on odometry time), s.
    pub max_clock_offset_s: f64,
    /// An arm not heard for this long is silent: it gets no work, s.
    pub arm_silence_s: f64,
    /// A gone or silent arm's apple goes to another arm this long after the
    /// arm was last heard: its agent's watchdog (plus a heartbeat period)
    /// has then surely aborted a pick that held no fruit, so two arms never
    /// reach for one apple, s.
    pub arm_watchdog_s: f64,
    /// Odometry older than this stops the motion plan, s
    /// (`motion_watch`; infinite: never).
    pub odometry_lost_s: f64,
    /// Who may release the bank's emergency stops.
    pub operators: vinebank_msg::OperatorKeys,
    /// How much detection input is taken.
    pub intake: super::IntakeLimits,
}

impl CoordinatorParams {
    /// The coordinator of a bank, as both the simulation and the coordinator
    /// process use it.
    #[must_use]
    pub fn for_bank(bank: &vinebank_config::BankConfig) -> Self {
        let co = &bank.coordinator;
        Self {
            arms: ArmReach::all_for_bank(bank),
            cycle_estimate_s: co.cycle_estimate_s,
            min_window_left_m: co.min_window_left_m,
            cruise_speed_mps: bank.platform.speed_mps,
            max_failures: co.max_failures,
            heartbeat_period_s: bank.heartbeat_period_s,
            replan_distance_m: co.replan_distance_m,
            stop_spacing_m: (bank.platform.mode == vinebank_config::PlatformMode::StopAndGo).then_some(bank.platform.stop_spacing_m),
            interference_gap_m: Some(co.interference_gap_m),
            epoch_us: 0,
            starts: 1,
            stop_learn_s: 2.5 * bank.heartbeat_period_s,
            max_clock_offset_s: co.max_clock_offset_ms * 1e-3,
            arm_silence_s: 3.0 * bank.heartbeat_period_s,
            arm_watchdog_s: bank.deploy.coordinator_watchdog_s + bank.heartbeat_period_s,
            odometry_lost_s: (ODOMETRY_LOST_PERIODS / bank.odometry_rate_hz).max(ODOMETRY_LOST_MIN_S),
            operators: bank.operators.clone(),
            intake: super::IntakeLimits::for_bank(bank),
        }
    }
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CoordinatorStats {
    /// Re-plans run.
    pub replans: u64,
    /// Assignments sent.
    pub assignments: u64,
    /// Reports that matched no assignment (late, duplicate or cancelled).
    pub stale_reports: u64,
    /// Messages that did not decode (counted by the runner) or made no sense.
    pub malformed: u64,
    /// Detections of an apple already known.
    pub duplicate_detections: u64,
    /// In-flight picks taken over from arms (after a coordinator restart).
    pub adopted: u64,
    /// Planned pairs dropped because they broke a rule (a policy's mistake).
    pub plan_rejected: u64,
    /// Planned pairs put off by the interference rule.
    pub interference_deferred: u64,
    /// Planned pairs put off because the arm cannot hold the apple at this
    /// very platform position (a hole in its window narrower than the
    /// window search's resolution, such as the gravity band near the collar).
    pub not_holdable_deferred: u64,
    /// Stops the policy ordered the platform to leave before its dwell ran out.
    pub stops_left_early: u64,
    /// Stops the coordinator added short of the configured next stop (an
    /// apple's only windows lay between two stops).
    pub stops_added: u64,
    /// Short moves on ordered while a full stop's move would lose apples,
    /// because arms stood without work (each loses nothing; the look-ahead
    /// policy only).
    pub hops: u64,
    /// Stops placed beyond the configured next one (nothing there to wait
    /// for: every column of the bank meets fresh fruit at the new stop).
    pub stops_further: u64,
    /// Stay orders sent: leases that keep the platform at a stop past its
    /// dwell while apples there would be lost by moving on.
    pub stays_ordered: u64,
    /// Speed orders sent to a continuous platform (each a capped speed's lease).
    pub speed_orders: u64,
    /// Apples taken back from gone or silent arms (after their watchdog time).
    pub reclaimed: u64,
    /// Assignments an arm never got (its state said idle without them).
    pub lost_assignments: u64,
    /// Times the coordinator stopped planning the platform's motion (lost
    /// odometry, or a drive that did not follow its orders).
    pub motion_planning_stopped: u64,
    /// Stop commands refused (a release dated ahead of this clock).
    pub stop_commands_ignored: u64,
    /// Detections messages refused whole: more apples than
    /// `coordinator.max_apples_per_message`.
    pub detections_refused: u64,
    /// Apples refused because the pending queue or the book was full
    /// (`coordinator.max_pending_detections`, `coordinator.max_book_apples`).
    pub apples_refused: u64,
}
