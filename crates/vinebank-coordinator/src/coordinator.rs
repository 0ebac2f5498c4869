//! The apple book and the re-planning around it.
//!
//! Rules (each pinned by a test):
//! * every detected apple is in exactly one state, and it is never dropped;
//! * an apple is assigned to at most one arm, and an arm holds at most one apple;
//! * an outcome re-plans at once; an arm that goes away (liveliness) gives
//!   its apple back to the pool; an arm that comes back gets work again;
//! * an apple no arm can ever hold is `Unreachable` with the reason why;
//! * a detection is queued until its windows are searched
//!   (`take_in_detections`, never inside `tick`): a queued apple is counted,
//!   never lost or doubled, and keeps the harvest from finishing;
//! * an arm that reports working on an apple this coordinator did not give
//!   it (a coordinator restarted mid-pick) keeps it: the apple is adopted,
//!   never handed to a second arm.

use crate::interference;
use crate::policy::{AssignmentPolicy, Candidate, PlanInput, StopInput};
use crate::reach::{ArmReach, Window, windows_for_all};
use crate::waiting::WaitingIndex;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use vinebank_msg::coordinator_to_platform::STOP_MATCH_M;
use vinebank_msg::{
    AppleEntry, AppleId, ArmEvent, ArmId, ArmPhase, ArmQueue, Assignment, Cancel, CoordinatorStatusReport, Detections, Heartbeat, Message,
    PHASE_NAMES, PickReport, PickResult, PlatformCommand, StopLatch,
};

/// Where an apple is in its life.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum AppleState {
    /// Waiting for an arm.
    Unassigned,
    /// An arm is on it.
    Assigned {
        /// The arm.
        arm: ArmId,
    },
    /// In a catcher. Final.
    Picked {
        /// The arm that picked it.
        arm: ArmId,
    },
    /// An arm tried and missed (grasp failed, dropped, not reached). Final.
    Missed {
        /// The arm.
        arm: ArmId,
        /// Why.
        reason: String,
    },
    /// Arms failed on it too often (faults, aborts). Final.
    Failed {
        /// The last reason.
        reason: String,
    },
    /// No arm can hold it anywhere on the path. Final.
    Unreachable {
        /// Why, from the nearest arm's workspace check.
        reason: String,
    },
    /// Reachable once, but every window passed before an arm was free. Final.
    Expired,
}

impl AppleState {
    /// The state's name, as the status report and the harvest log spell it.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Unassigned => "unassigned",
            Self::Assigned { .. } => "assigned",
            Self::Picked { .. } => "picked",
            Self::Missed { .. } => "missed",
            Self::Failed { .. } => "failed",
            Self::Unreachable { .. } => "unreachable",
            Self::Expired => "expired",
        }
    }

    /// The arm it is assigned to, or that picked or missed it.
    #[must_use]
    pub fn arm(&self) -> Option<ArmId> {
        match self {
            Self::Assigned { arm } | Self::Picked { arm } | Self::Missed { arm, .. } => Some(*arm),
            _ => None,
        }
    }

    /// Why, for missed, failed and unreachable apples.
    #[must_use]
    pub fn reason(&self) -> Option<&str> {
        match self {
            Self::Missed { reason, .. } | Self::Failed { reason } | Self::Unreachable { reason } => Some(reason),
            _ => None,
        }
    }
}

impl AppleState {
    /// Whether the apple's story is over.
    #[must_use]
    pub fn is_final(&self) -> bool {
        !matches!(self, Self::Unassigned | Self::Assigned { .. })
    }
}

/// One apple in the book.
#[derive(Debug, Clone, PartialEq)]
pub struct AppleRecord {
    /// Id.
    pub id: AppleId,
    /// Row-frame position, m.
    pub world_m: Vector3<f64>,
    /// Diameter, m.
    pub diameter_m: f64,
    /// State.
    pub state: AppleState,
    /// Where along the path each arm can hold it.
    pub windows: Vec<Window>,
    /// Failed attempts so far.
    pub failures: u32,
    /// The harvest's record of it (times and attempts).
    pub history: AppleHistory,
}

/// When things happened to an apple: what a grower's harvest log keeps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AppleHistory {
    /// When it was first detected, s (the coordinator's clock).
    pub detected_s: f64,
    /// Times an arm was given it (or was found on it).
    pub assignments: u32,
    /// When an arm was last given it, s.
    pub last_assigned_s: Option<f64>,
    /// When it reached its final state, s.
    pub finished_s: Option<f64>,
    /// The cycle of the pick that ended it, s (picked or missed).
    pub cycle_s: Option<f64>,
}

/// The coordinator's view of one arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSlot {
    /// Geometry.
    pub reach: ArmReach,
    /// Liveliness says it is there.
    pub alive: bool,
    /// The apple it is on.
    pub apple: Option<AppleId>,
    /// Last reported phase.
    pub phase: ArmPhase,
    /// The apple its gripper holds off the tree (it last reported it in
    /// Detach or Release): that pick no longer needs the platform to wait.
    pub holding: Option<AppleId>,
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
    /// How many times its agent's process has started, as its heartbeats
    /// say (0 before the first heartbeat).
    pub starts: u32,
    /// Its heartbeats' stamps against their arrival, newest last, s: the
    /// clock offset plus each one's delay.
    offset_samples_s: VecDeque<f64>,
    /// Why the planner leaves it out (`None`: it does not).
    pub excluded: Option<String>,
    /// When it was last heard (state, heartbeat, report), s.
    pub last_heard_s: Option<f64>,
    /// Since when it has been silent for longer than `arm_silence_s` (a
    /// hung process, or a cut link): no work meanwhile.
    pub silent_since_s: Option<f64>,
    /// When its apple goes back to the others, if it is gone or silent: its
    /// watchdog time after it was last heard, when its agent has surely
    /// given up a pick that held no fruit.
    pub reclaim_at_s: Option<f64>,
    /// The apple it held off the tree when it was lost: failed in the book,
    /// picked after all if the arm comes back and reports it picked.
    lost_holding: Option<AppleId>,
    /// Its process's epoch, from its heartbeats (a new one: it restarted).
    epoch: Option<u64>,
    /// Since when its state says idle with no apple while the book has one
    /// assigned to it (an assignment it never got).
    idle_without_apple_since_s: Option<f64>,
    /// The apple its last state says it is picking (`None`: none), until
    /// that pick's report: an arm still finishing a pick the book no longer
    /// gives it (reclaimed while it was hung or cut off) is not free.
    reported_apple: Option<AppleId>,
    busy_since_s: Option<f64>,
}

/// How long an arm's state may say idle with no apple, while the book has
/// one assigned to it, before that assignment counts as lost, s (its pick
/// report, reliable, would have come long before).
const LOST_ASSIGNMENT_S: f64 = 1.0;

/// Heartbeats the clock-offset estimate looks back over.
const OFFSET_SAMPLES: usize = 16;

impl ArmSlot {
    /// Its clock's offset from the coordinator's, s: the smallest of its
    /// recent heartbeats' `stamp - arrival` against the coordinator clock
    /// (the least delayed heartbeat bounds the offset best), negated so that
    /// a positive offset is an agent clock ahead. `None` before a heartbeat.
    #[must_use]
    pub fn clock_offset_s(&self) -> Option<f64> {
        // arrival - stamp = delay - offset, smallest at the least delay.
        self.offset_samples_s.iter().copied().reduce(f64::min).map(|d| -d)
    }

    /// Alive, heard, not halted and not left out: it may be given work and
    /// counts for the windows it can reach.
    #[must_use]
    pub fn workable(&self) -> bool {
        self.alive && self.phase != ArmPhase::Halted && self.excluded.is_none() && self.silent_since_s.is_none()
    }
}

/// A detection waiting for its windows.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingApple {
    id: AppleId,
    world_m: Vector3<f64>,
    diameter_m: f64,
    detected_s: f64,
}

/// Weight of a new report in the learned cycle estimate.
const CYCLE_LEARNING_RATE: f64 = 0.2;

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
    /// Interference rule: concurrent targets at least this far apart, reaches
    /// half of it (`None`: no rule), m.
    pub interference_clearance_m: Option<f64>,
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
}

/// How many queued detections the simulation takes in before each tick
/// (it has no clock to budget by; the coordinator process takes them in
/// one at a time in its spare time instead): one apple's windows take about
/// 0.2-0.3 ms for an 8- or 16-arm bank in a release build (`vinebank
/// bench-replan`), so at most ~20 ms per tick, and 6,400 apples enter per
/// second at a 10 ms tick, more than a camera detects.
pub const DETECTIONS_PER_TICK: usize = 64;

impl CoordinatorParams {
    /// The coordinator of a bank, as both the simulation and the coordinator
    /// process use it.
    #[must_use]
    pub fn for_bank(bank: &vinebank_config::BankConfig) -> Self {
        let co = &bank.coordinator;
        Self {
            arms: bank.arms.iter().map(ArmReach::for_bank_arm).collect(),
            cycle_estimate_s: co.cycle_estimate_s,
            min_window_left_m: co.min_window_left_m,
            cruise_speed_mps: bank.platform.speed_mps,
            max_failures: co.max_failures,
            heartbeat_period_s: bank.heartbeat_period_s,
            replan_distance_m: co.replan_distance_m,
            stop_spacing_m: (bank.platform.mode == vinebank_config::PlatformMode::StopAndGo).then_some(bank.platform.stop_spacing_m),
            interference_clearance_m: Some(co.interference_clearance_m),
            epoch_us: 0,
            starts: 1,
            stop_learn_s: 2.5 * bank.heartbeat_period_s,
            max_clock_offset_s: co.max_clock_offset_ms * 1e-3,
            arm_silence_s: 3.0 * bank.heartbeat_period_s,
            arm_watchdog_s: bank.deploy.coordinator_watchdog_s + bank.heartbeat_period_s,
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
    /// Apples taken back from gone or silent arms (after their watchdog time).
    pub reclaimed: u64,
    /// Assignments an arm never got (its state said idle without them).
    pub lost_assignments: u64,
}

/// Arm events kept for the status report.
const MAX_ARM_EVENTS: usize = 256;

/// An added stop lies this far inside the window it is for, m (less when
/// the window is short).
const STOP_INSIDE_WINDOW_M: f64 = 0.02;

/// Why the status leaves out an arm of the bank that was never heard: no
/// liveliness token and no heartbeat since the coordinator started (its
/// agent not started, or still trying to reach the router over its link).
pub const NEVER_HEARD: &str = "never heard: its agent (or its host's gateway) has not reached the router yet";

/// The coordinator core.
pub struct Coordinator {
    params: CoordinatorParams,
    policy: Box<dyn AssignmentPolicy>,
    apples: BTreeMap<AppleId, AppleRecord>,
    /// The apples in `Unassigned`, by row x: the only ones a re-plan looks at.
    waiting: WaitingIndex,
    /// Detected apples not yet in the book: their windows are still to be
    /// searched ([`Coordinator::take_in_detections`]), oldest first.
    pending: VecDeque<PendingApple>,
    /// The ids in `pending`, so a second detection is a duplicate.
    pending_ids: BTreeSet<AppleId>,
    arms: BTreeMap<ArmId, ArmSlot>,
    platform_x_m: f64,
    platform_speed_mps: f64,
    stop_left_s: f64,
    odometry_time_s: f64,
    planned_at_x_m: f64,
    dirty: bool,
    outbox: Vec<Message>,
    next_heartbeat_s: f64,
    heartbeat_seq: u64,
    stats: CoordinatorStats,
    /// Apples arms were found working on before this coordinator knew them.
    adopted: BTreeMap<AppleId, ArmId>,
    arm_events: Vec<ArmEvent>,
    /// The stop the platform was last told to leave.
    leave_ordered_at_x_m: Option<f64>,
    /// And where it was told to stop next (`None`: the configured stop).
    stop_next_ordered_x_m: Option<f64>,
    /// Pairs found not holdable with the platform at `not_holdable_at_x_m`:
    /// left out of the candidates until the platform moves on.
    not_holdable: BTreeSet<(ArmId, AppleId)>,
    not_holdable_at_x_m: f64,
    /// The newest emergency-stop latch heard (stop messages, the arms' heartbeats).
    stop_heard: Option<StopLatch>,
    /// Whether the latch is known: every arm was heard, or `stop_learn_s` passed.
    stop_known: bool,
    /// The first tick, s.
    started_s: Option<f64>,
}

impl Coordinator {
    /// A coordinator with no apples; every arm starts not alive until
    /// liveliness says otherwise.
    #[must_use]
    pub fn new(params: CoordinatorParams, policy: Box<dyn AssignmentPolicy>) -> Self {
        let arms = params
            .arms
            .iter()
            .map(|r| {
                (
                    r.arm,
                    ArmSlot {
                        reach: *r,
                        alive: false,
                        apple: None,
                        phase: ArmPhase::Idle,
                        holding: None,
                        picks: 0,
                        pick_cycle_sum_s: 0.0,
                        busy_s: 0.0,
                        cycle_estimate_s: params.cycle_estimate_s,
                        timed_picks: 0,
                        phase_sum_s: [0.0; 6],
                        bounded_picks: 0,
                        bound_ratio_sum: 0.0,
                        bound_ratio_min: f64::INFINITY,
                        grasp_attempts: 0,
                        starts: 0,
                        offset_samples_s: VecDeque::new(),
                        excluded: None,
                        last_heard_s: None,
                        silent_since_s: None,
                        reclaim_at_s: None,
                        lost_holding: None,
                        epoch: None,
                        idle_without_apple_since_s: None,
                        reported_apple: None,
                        busy_since_s: None,
                    },
                )
            })
            .collect();
        Self {
            params,
            policy,
            apples: BTreeMap::new(),
            waiting: WaitingIndex::default(),
            pending: VecDeque::new(),
            pending_ids: BTreeSet::new(),
            arms,
            platform_x_m: 0.0,
            platform_speed_mps: 0.0,
            stop_left_s: 0.0,
            odometry_time_s: 0.0,
            planned_at_x_m: f64::NEG_INFINITY,
            dirty: true,
            outbox: Vec::new(),
            next_heartbeat_s: 0.0,
            heartbeat_seq: 0,
            stats: CoordinatorStats::default(),
            adopted: BTreeMap::new(),
            arm_events: Vec::new(),
            leave_ordered_at_x_m: None,
            stop_next_ordered_x_m: None,
            not_holdable: BTreeSet::new(),
            not_holdable_at_x_m: f64::NAN,
            stop_heard: None,
            stop_known: false,
            started_s: None,
        }
    }

    /// The coordinator of a bank with the policy its config names, as both
    /// the simulation and the coordinator process run it.
    pub fn for_bank(bank: &vinebank_config::BankConfig) -> Result<Self, crate::policy::UnknownPolicy> {
        Ok(Self::new(CoordinatorParams::for_bank(bank), crate::policy::policy_by_name(&bank.coordinator.policy)?))
    }

    /// The policy's name.
    #[must_use]
    pub fn policy_name(&self) -> &'static str {
        self.policy.name()
    }

    /// Every apple.
    pub fn apples(&self) -> impl Iterator<Item = &AppleRecord> {
        self.apples.values()
    }

    /// One apple.
    #[must_use]
    pub fn apple(&self, id: AppleId) -> Option<&AppleRecord> {
        self.apples.get(&id)
    }

    /// Every arm.
    pub fn arms(&self) -> impl Iterator<Item = &ArmSlot> {
        self.arms.values()
    }

    /// Counters.
    #[must_use]
    pub fn stats(&self) -> CoordinatorStats {
        self.stats
    }

    /// Counts a message that could not be used.
    pub fn note_malformed(&mut self) {
        self.stats.malformed += 1;
    }

    /// Messages produced since the last drain.
    pub fn drain_outbox(&mut self) -> std::vec::Drain<'_, Message> {
        self.outbox.drain(..)
    }

    /// The platform x believed at `now_s`.
    #[must_use]
    pub fn platform_x_m(&self, now_s: f64) -> f64 {
        self.platform_x_m + self.platform_speed_mps * (now_s - self.odometry_time_s).max(0.0)
    }

    /// Takes one incoming message.
    pub fn handle(&mut self, now_s: f64, msg: &Message) {
        match msg {
            Message::Detections(d) => self.detections(now_s, d),
            Message::PickReport(r) => self.report(now_s, r),
            Message::ArmStatus(s) => {
                self.heard(now_s, s.arm);
                self.check_assignment_held(now_s, s);
                if let Some(slot) = self.arms.get_mut(&s.arm) {
                    // A pick that now holds its fruit no longer keeps the
                    // platform at its stop: decide again.
                    // (The apple is matched: a status from the arm's last
                    // pick must not release the platform from its next.)
                    let holding = s.apple.filter(|_| matches!(s.phase, ArmPhase::Detach | ArmPhase::Release));
                    if holding.is_some() && holding != slot.holding && holding == slot.apple {
                        self.dirty = true;
                    }
                    slot.holding = holding;
                    slot.phase = s.phase;
                    if slot.reported_apple.is_some() && s.apple.is_none() {
                        self.dirty = true; // done with a pick the book did not give it: free again
                    }
                    slot.reported_apple = s.apple;
                    // A dead arm's late state must not take an apple back.
                    if let Some(apple) = s.apple
                        && slot.apple.is_none()
                        && slot.alive
                    {
                        self.adopt(now_s, s.arm, apple);
                    }
                }
            }
            Message::PlatformOdometry(o) => {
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
            Message::Heartbeat(h) => {
                if let Some(arm) = h.arm {
                    self.heard(now_s, arm);
                    self.arm_heartbeat(now_s, arm, h);
                }
            }
            Message::EmergencyStop(e) => self.learn_stop(e.latch()),
            Message::Assignment(_) | Message::Cancel(_) | Message::AppleTruth(_) | Message::PlatformCommand(_) | Message::TipSample(_) => {}
        }
    }

    /// An idle slot's arm says it is on `apple`: a pick this coordinator did
    /// not start (it restarted while the arm worked). A final apple's report
    /// is simply late; an apple given to another arm is cancelled on this
    /// one; otherwise the arm keeps it.
    fn adopt(&mut self, now_s: f64, arm: ArmId, apple: AppleId) {
        let state = self.apples.get(&apple).map(|a| a.state.clone());
        match state {
            Some(s) if s.is_final() => return,
            Some(AppleState::Assigned { arm: other }) if other != arm => {
                self.outbox.push(Message::Cancel(Cancel { arm, apple }));
                return;
            }
            Some(_) => {
                if let Some(rec) = self.apples.get_mut(&apple) {
                    rec.state = AppleState::Assigned { arm };
                    rec.history.assignments += 1;
                    rec.history.last_assigned_s = Some(now_s);
                }
                self.waiting.remove(apple);
            }
            None => {
                self.adopted.insert(apple, arm);
            }
        }
        if let Some(slot) = self.arms.get_mut(&arm) {
            slot.apple = Some(apple);
            slot.busy_since_s = Some(now_s);
        }
        self.stats.adopted += 1;
        self.dirty = true;
    }

    /// The emergency-stop latch the coordinator knows: `None` while it is
    /// still learning it from the arms' heartbeats.
    #[must_use]
    pub fn stop_latch(&self) -> Option<StopLatch> {
        self.stop_known.then(|| self.stop_heard.unwrap_or(StopLatch::NEVER))
    }

    /// Whether a stop is in force, or not known yet: no work is given out.
    fn stop_holds(&self) -> bool {
        self.stop_latch().is_none_or(|l| l.engaged)
    }

    fn learn_stop(&mut self, heard: StopLatch) {
        let was = self.stop_holds();
        self.stop_heard = Some(self.stop_heard.map_or(heard, |l| l.merge(heard)));
        if was != self.stop_holds() {
            self.dirty = true;
        }
    }

    /// An arm was heard: it is not silent, and a reclaim pending because it
    /// went silent or gone is called off (it still has its pick).
    fn heard(&mut self, now_s: f64, arm: ArmId) {
        if let Some(slot) = self.arms.get_mut(&arm) {
            slot.last_heard_s = Some(now_s);
            if slot.silent_since_s.take().is_some() {
                self.dirty = true;
            }
            if slot.alive {
                slot.reclaim_at_s = None;
            }
        }
    }

    /// An arm whose state says idle with no apple, for [`LOST_ASSIGNMENT_S`],
    /// while the book has one assigned to it never got that assignment (or
    /// restarted): the apple goes back to the others.
    fn check_assignment_held(&mut self, now_s: f64, s: &vinebank_msg::ArmStatus) {
        let Some(slot) = self.arms.get_mut(&s.arm) else { return };
        let Some(apple) = slot.apple.filter(|_| s.apple.is_none() && s.phase == ArmPhase::Idle) else {
            slot.idle_without_apple_since_s = None;
            return;
        };
        let since = *slot.idle_without_apple_since_s.get_or_insert(now_s);
        if now_s - since >= LOST_ASSIGNMENT_S {
            slot.idle_without_apple_since_s = None;
            self.stats.lost_assignments += 1;
            self.give_back(now_s, s.arm, apple);
        }
    }

    /// Takes `apple` off `arm` and back into the waiting apples.
    fn give_back(&mut self, now_s: f64, arm: ArmId, apple: AppleId) {
        if let Some(slot) = self.arms.get_mut(&arm) {
            if slot.apple != Some(apple) {
                return;
            }
            slot.apple = None;
            slot.reclaim_at_s = None;
            if let Some(since) = slot.busy_since_s.take() {
                slot.busy_s += now_s - since;
            }
        }
        self.adopted.remove(&apple);
        if let Some(rec) = self.apples.get_mut(&apple)
            && !rec.state.is_final()
        {
            rec.state = AppleState::Unassigned;
            self.waiting.insert(apple, rec.world_m.x);
        }
        self.dirty = true;
    }

    /// Silent arms get no work; a gone or silent arm's apple goes to the
    /// others once its watchdog time since it was last heard has passed, or
    /// fails if its gripper held it off the tree (no other arm can pick it).
    fn watch_arms(&mut self, now_s: f64) {
        let (silence_s, watchdog_s) = (self.params.arm_silence_s, self.params.arm_watchdog_s);
        let mut due = Vec::new();
        for slot in self.arms.values_mut() {
            let quiet = slot.last_heard_s.is_some_and(|t| now_s - t > silence_s);
            if quiet && slot.alive && slot.silent_since_s.is_none() {
                slot.silent_since_s = Some(now_s);
                self.dirty = true;
            }
            if (quiet || !slot.alive) && slot.apple.is_some() && slot.reclaim_at_s.is_none() {
                slot.reclaim_at_s = Some(slot.last_heard_s.unwrap_or(now_s) + watchdog_s);
            }
            if let (Some(at), Some(apple)) = (slot.reclaim_at_s, slot.apple)
                && now_s >= at
            {
                due.push((slot.reach.arm, apple, slot.holding == Some(apple)));
            }
        }
        for (arm, apple, held) in due {
            self.stats.reclaimed += 1;
            if held {
                if let Some(slot) = self.arms.get_mut(&arm) {
                    slot.apple = None;
                    slot.reclaim_at_s = None;
                    slot.lost_holding = Some(apple);
                    if let Some(since) = slot.busy_since_s.take() {
                        slot.busy_s += now_s - since;
                    }
                }
                if let Some(rec) = self.apples.get_mut(&apple) {
                    rec.state = AppleState::Failed { reason: format!("arm {arm} was lost holding it off the tree") };
                    rec.history.finished_s = Some(now_s);
                }
                self.adopted.remove(&apple);
                self.dirty = true;
            } else {
                // An arm that still hears the coordinator but is not heard
                // (a one-way loss) has no watchdog reason to stop: tell it.
                // One that hears nothing has tripped its watchdog by now.
                self.outbox.push(Message::Cancel(Cancel { arm, apple }));
                self.give_back(now_s, arm, apple);
            }
        }
    }

    /// An arm's heartbeat: its start count, its clock offset, the stop latch it knows.
    fn arm_heartbeat(&mut self, now_s: f64, arm: ArmId, h: &vinebank_msg::Heartbeat) {
        let limit_s = self.params.max_clock_offset_s;
        let restarted = self.arms.get(&arm).and_then(|s| s.epoch).is_some_and(|e| e != h.epoch);
        if restarted && let Some(apple) = self.arms.get(&arm).and_then(|s| s.apple) {
            // A new process of that arm: whatever the old one was doing is gone.
            self.give_back(now_s, arm, apple);
        }
        let Some(slot) = self.arms.get_mut(&arm) else {
            self.stats.malformed += 1;
            return;
        };
        slot.epoch = Some(h.epoch);
        slot.starts = h.starts;
        if h.time_s.is_finite() {
            if slot.offset_samples_s.len() >= OFFSET_SAMPLES {
                slot.offset_samples_s.pop_front();
            }
            slot.offset_samples_s.push_back(now_s - h.time_s);
        }
        let excluded = match slot.clock_offset_s() {
            Some(off) if off.abs() > limit_s => Some(format!(
                "clock offset {:+.0} ms from the coordinator's exceeds the {:.0} ms limit (reach windows depend on shared time): fix the host's clock sync",
                off * 1e3,
                limit_s * 1e3
            )),
            _ => None,
        };
        if excluded != slot.excluded {
            slot.excluded = excluded;
            self.dirty = true;
        }
        if let Some(l) = h.stop {
            self.learn_stop(l);
        }
        if !self.stop_known && self.arms.values().all(|s| s.starts > 0) {
            self.stop_known = true;
            self.dirty = true;
        }
    }

    /// An arm's liveliness changed.
    pub fn arm_alive(&mut self, now_s: f64, arm: ArmId, alive: bool) {
        let Some(slot) = self.arms.get_mut(&arm) else { return };
        if slot.alive != alive {
            if self.arm_events.len() >= MAX_ARM_EVENTS {
                self.arm_events.remove(0);
            }
            self.arm_events.push(ArmEvent { arm, alive, time_s: now_s });
        }
        slot.alive = alive;
        // A gone arm keeps its apple until its watchdog time since it was
        // last heard (`watch_arms`): a cut link looks the same as a dead
        // process, and a cut-off agent goes on with its pick until its
        // watchdog aborts it.
        if !alive && slot.apple.is_some() && slot.reclaim_at_s.is_none() {
            slot.reclaim_at_s = Some(slot.last_heard_s.unwrap_or(now_s) + self.params.arm_watchdog_s);
        }
        self.dirty = true;
    }

    /// Queues new detections; their windows are searched by
    /// [`Coordinator::take_in_detections`], a bounded number per tick.
    fn detections(&mut self, now_s: f64, d: &Detections) {
        for a in &d.apples {
            if !a.position_platform_m.iter().all(|v| v.is_finite()) || !d.platform_x_m.is_finite() || !a.diameter_m.is_finite() {
                self.stats.malformed += 1;
                continue;
            }
            if self.apples.contains_key(&a.apple) || !self.pending_ids.insert(a.apple) {
                self.stats.duplicate_detections += 1;
                continue;
            }
            let p = a.position_platform_m;
            let world_m = Vector3::new(p[0] + d.platform_x_m, p[1], p[2]);
            self.pending.push_back(PendingApple { id: a.apple, world_m, diameter_m: a.diameter_m, detected_s: now_s });
        }
    }

    /// Detected apples whose windows are not searched yet.
    #[must_use]
    pub fn pending_detections(&self) -> usize {
        self.pending.len()
    }

    /// Searches the windows of up to `max_apples` queued detections, oldest
    /// first, and enters them in the book; returns how many. The runner
    /// decides how much per turn (`tick` never searches windows, so a burst
    /// cannot hold up a heartbeat or a plan).
    pub fn take_in_detections(&mut self, max_apples: usize) -> usize {
        let mut n = 0;
        while n < max_apples {
            let Some(p) = self.pending.pop_front() else { break };
            self.pending_ids.remove(&p.id);
            self.enter(p);
            n += 1;
        }
        if n > 0 {
            self.dirty = true;
        }
        n
    }

    /// Enters one detected apple in the book with its windows.
    fn enter(&mut self, p: PendingApple) {
        let PendingApple { id, world_m: world, diameter_m, detected_s } = p;
        let windows: Vec<Window> = windows_for_all(&self.params.arms, &world);
        let adopted_by = self.adopted.remove(&id).filter(|arm| self.arms.get(arm).is_some_and(|s| s.apple == Some(id)));
        let state = if let Some(arm) = adopted_by {
            AppleState::Assigned { arm }
        } else if windows.is_empty() {
            AppleState::Unreachable { reason: self.why_unreachable(&world) }
        } else {
            self.waiting.insert(id, world.x);
            AppleState::Unassigned
        };
        let history = AppleHistory {
            detected_s,
            assignments: u32::from(matches!(state, AppleState::Assigned { .. })),
            last_assigned_s: matches!(state, AppleState::Assigned { .. }).then_some(detected_s),
            finished_s: state.is_final().then_some(detected_s),
            cycle_s: None,
        };
        self.apples.insert(id, AppleRecord { id, world_m: world, diameter_m, state, windows, failures: 0, history });
    }

    /// The nearest arm's verdict when the apple is abeam of it.
    fn why_unreachable(&self, world: &Vector3<f64>) -> String {
        let best = self
            .params
            .arms
            .iter()
            .map(|r| {
                let x = r.abeam_x_m(world);
                (r.arm, r.to_arm(world, x).norm(), r.check(world, x))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((arm, _, Err(e))) => format!("nearest arm {arm}: {e}"),
            Some((arm, _, Ok(()))) => format!("arm {arm} holds it only between path samples"),
            None => "no arms".to_owned(),
        }
    }

    fn report(&mut self, now_s: f64, r: &PickReport) {
        self.heard(now_s, r.arm);
        let Some(slot) = self.arms.get_mut(&r.arm) else {
            self.stats.malformed += 1;
            return;
        };
        if slot.reported_apple == Some(r.apple) {
            slot.reported_apple = None; // that pick is over, whatever the book thinks
            self.dirty = true;
        }
        if slot.apple != Some(r.apple) {
            // The fruit a lost arm held, in its catcher after all.
            if slot.lost_holding == Some(r.apple) && r.result == PickResult::Picked {
                slot.lost_holding = None;
                slot.picks += 1;
                slot.pick_cycle_sum_s += r.cycle_s;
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
        slot.apple = None;
        if let Some(since) = slot.busy_since_s.take() {
            slot.busy_s += now_s - since;
        }
        slot.grasp_attempts += r.grasp_attempts;
        let timed = r.cycle_s > 0.0 && r.cycle_s.is_finite() && r.phases_s.iter().all(|p| p.is_finite());
        if timed && r.result == PickResult::Picked {
            slot.timed_picks += 1;
            for (sum, p) in slot.phase_sum_s.iter_mut().zip(r.phases_s) {
                *sum += p;
            }
            if r.bound_s > 0.0 && r.bound_s.is_finite() {
                slot.bound_ratio_sum += r.cycle_s / r.bound_s;
                slot.bound_ratio_min = slot.bound_ratio_min.min(r.cycle_s / r.bound_s);
                slot.bounded_picks += 1;
            }
            slot.cycle_estimate_s += CYCLE_LEARNING_RATE * (r.cycle_s - slot.cycle_estimate_s);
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
                slot.picks += 1;
                slot.pick_cycle_sum_s += r.cycle_s;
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

    /// Re-plans if anything changed, expires apples whose windows passed,
    /// and queues assignments, platform commands and heartbeats.
    pub fn tick(&mut self, now_s: f64) {
        self.watch_arms(now_s);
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
            }));
            // Repeat a standing leave order (a lost message must not strand the platform).
            if let Some(stop_x) = self.leave_ordered_at_x_m
                && self.platform_speed_mps.abs() < 1e-9
                && (self.platform_x_m - stop_x).abs() < STOP_MATCH_M
            {
                let stop_next_at_x_m = self.stop_next_ordered_x_m;
                self.outbox.push(Message::PlatformCommand(PlatformCommand { time_s: now_s, leave_stop_at_x_m: stop_x, stop_next_at_x_m }));
            }
        }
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
        // (None left once this stop has been ordered left: the odometry may
        // not say so yet.)
        let leaving = self.leave_ordered_at_x_m.is_some_and(|stop| (stop - x).abs() < STOP_MATCH_M);
        let stop_left = if leaving { 0.0 } else { (self.stop_left_s - (now_s - self.odometry_time_s).max(0.0)).max(0.0) };
        let free: Vec<ArmId> =
            self.arms.values().filter(|s| s.workable() && s.apple.is_none() && s.reported_apple.is_none()).map(|s| s.reach.arm).collect();
        let workable: BTreeSet<ArmId> = self.arms.values().filter(|s| s.workable()).map(|s| s.reach.arm).collect();
        let mut candidates = Vec::new();
        for &arm in &free {
            let Some(slot) = self.arms.get(&arm) else { continue };
            let reach = slot.reach;
            let estimate_s = slot.cycle_estimate_s;
            // Travel during one pick: none while the stop lasts, cruise speed after.
            let moving_s = if speed > 1e-9 { estimate_s } else { (estimate_s - stop_left).max(0.0) };
            let margin = self.params.min_window_left_m.max(moving_s * self.params.cruise_speed_mps);
            let (lo, hi) = reach.apple_x_range_m(x);
            for a in self.waiting.between(lo, hi).filter_map(|id| self.apples.get(&id)) {
                if self.not_holdable.contains(&(arm, a.id)) {
                    continue;
                }
                let Some(w) = a.windows.iter().find(|w| w.arm == arm && w.contains(x)) else { continue };
                let left_m = w.to_x_m - x;
                if left_m < margin {
                    continue;
                }
                let last = a.windows.iter().filter(|w| workable.contains(&w.arm)).map(|w| w.to_x_m).fold(w.to_x_m, f64::max);
                candidates.push(Candidate {
                    arm,
                    apple: a.id,
                    window_closes_x_m: w.to_x_m,
                    last_window_closes_x_m: last,
                    distance_m: reach.to_arm(&a.world_m, x).norm(),
                    pick_estimate_s: estimate_s,
                });
            }
        }
        let input =
            PlanInput { now_s, platform_x_m: x, cruise_speed_mps: self.params.cruise_speed_mps, free_arms: &free, candidates: &candidates };
        let plan = self.policy.plan(&input);
        // How far the platform may carry running picks before the next
        // decision: to the next stop while standing, a pick's travel while
        // driving or when the policy may order it on at any moment.
        let sweep_m = if speed > 1e-9 || self.policy.drives_platform() {
            self.params.cruise_speed_mps * self.params.cycle_estimate_s
        } else {
            self.params.stop_spacing_m.unwrap_or(0.0)
        };
        for (arm, apple) in plan {
            self.start_pick(now_s, x, sweep_m, arm, apple, &candidates);
        }
        self.platform_decision(now_s, x, &workable);
    }

    /// Starts one planned pick, unless it breaks a rule: not a candidate, the
    /// arm already busy, the apple not waiting, or interference with a
    /// running pick. A policy's mistake is counted, never obeyed.
    fn start_pick(&mut self, now_s: f64, x: f64, sweep_m: f64, arm: ArmId, apple: AppleId, candidates: &[Candidate]) {
        let busy = self.arms.get(&arm).is_none_or(|s| s.apple.is_some());
        let waiting = self.apples.get(&apple).is_some_and(|r| r.state == AppleState::Unassigned);
        if busy || !waiting || !candidates.iter().any(|c| c.arm == arm && c.apple == apple) {
            self.stats.plan_rejected += 1;
            return;
        }
        // The windows are searched at a few centimetres' resolution: the
        // exact workspace test, here and now, for the pairs actually started.
        let holds = self.arms.get(&arm).zip(self.apples.get(&apple)).is_some_and(|(s, r)| s.reach.check(&r.world_m, x).is_ok());
        if !holds {
            self.stats.not_holdable_deferred += 1;
            self.not_holdable.insert((arm, apple));
            self.not_holdable_at_x_m = x;
            // Plan again at once without the pair.
            self.dirty = true;
            return;
        }
        // Checked along the stretch at a quarter of the clearance, so that two
        // reaches cannot cross between two checks.
        let step_m = self.params.interference_clearance_m.filter(|c| *c > 0.0).map_or(f64::INFINITY, |c| c / 4.0);
        let samples = if sweep_m > 0.0 && step_m.is_finite() { (sweep_m / step_m).ceil().clamp(1.0, 200.0) as usize } else { 1 };
        let mut sweep = (0..=samples).map(|i| x + sweep_m * i as f64 / samples as f64);
        if !sweep.all(|at| self.clear_of_running_picks(at, arm, apple)) {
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
            slot.apple = Some(apple);
            slot.busy_since_s = Some(now_s);
        }
        self.stats.assignments += 1;
        let stop = self.stop_latch().unwrap_or(StopLatch::NEVER);
        self.outbox.push(Message::Assignment(Assignment { arm, apple, apple_world_m: world.into(), epoch: self.params.epoch_us, stop }));
    }

    /// The interference rule against every pick running now, with the
    /// platform at `x` (checked along the stretch it may drive during the pick).
    fn clear_of_running_picks(&self, x: f64, arm: ArmId, apple: AppleId) -> bool {
        let Some(clearance) = self.params.interference_clearance_m.filter(|c| *c > 0.0) else { return true };
        let reach_of = |arm: ArmId, apple: AppleId| -> Option<interference::Reach> {
            let slot = self.arms.get(&arm)?;
            let rec = self.apples.get(&apple)?;
            let collar = slot.reach.mount.arm_to_platform.translation.vector;
            Some(interference::Reach { collar_m: collar, target_m: rec.world_m - Vector3::new(x, 0.0, 0.0) })
        };
        let Some(mine) = reach_of(arm, apple) else { return true };
        self.arms
            .values()
            .filter(|s| s.reach.arm != arm)
            .filter_map(|s| s.apple.and_then(|a| reach_of(s.reach.arm, a)))
            .all(|other| interference::compatible(&mine, &other, clearance))
    }

    /// At a stop, asks the policy whether to leave it, and orders it once.
    fn platform_decision(&mut self, now_s: f64, x: f64, workable: &BTreeSet<ArmId>) {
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
        for (arm, a, holding) in self.arms.values().filter_map(|s| Some((s.reach.arm, self.apples.get(&s.apple?)?, s.holding))) {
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

    /// Expires the waiting apples whose every window closed before `x`.
    /// Only apples behind the bank's far edge can have (a window opens
    /// at most a reach ahead of the apple's abeam position), so the scan
    /// reads the index up to there.
    fn expire(&mut self, now_s: f64, x: f64) {
        let (_, hi) = self.bank_apple_x_range_m(x);
        let gone: Vec<AppleId> =
            self.waiting.below(hi).filter(|id| self.apples.get(id).is_some_and(|a| a.windows.iter().all(|w| w.to_x_m < x))).collect();
        for id in gone {
            self.waiting.remove(id);
            if let Some(a) = self.apples.get_mut(&id) {
                a.state = AppleState::Expired;
                a.history.finished_s = Some(now_s);
            }
        }
    }

    /// The row-frame x of every apple any arm could hold with the platform at `x`, m.
    fn bank_apple_x_range_m(&self, x: f64) -> (f64, f64) {
        self.params
            .arms
            .iter()
            .map(|r| r.apple_x_range_m(x))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
    }

    /// Ends the run: apples still waiting become `Expired`, assigned ones are
    /// cancelled and become `Expired` too, so every apple ends final.
    pub fn close(&mut self, now_s: f64) {
        // Every detection gets a state, however late.
        self.take_in_detections(usize::MAX);
        for slot in self.arms.values_mut() {
            if let Some(apple) = slot.apple.take() {
                if let Some(since) = slot.busy_since_s.take() {
                    slot.busy_s += now_s - since;
                }
                self.outbox.push(Message::Cancel(Cancel { arm: slot.reach.arm, apple }));
            }
        }
        for a in self.apples.values_mut() {
            if !a.state.is_final() {
                a.state = AppleState::Expired;
                a.history.finished_s = Some(now_s);
            }
        }
        self.waiting.clear();
        self.adopted.clear();
    }

    /// Whether the harvest is over: the platform will not move again, no
    /// arm is on an apple, and no waiting apple is in reach of a free arm.
    #[must_use]
    pub fn harvest_finished(&self, now_s: f64) -> bool {
        let parked = self.stop_left_s.is_infinite() && self.platform_speed_mps.abs() < 1e-9;
        if !parked || !self.pending.is_empty() || self.arms.values().any(|s| s.apple.is_some()) {
            return false;
        }
        let x = self.platform_x_m(now_s);
        if self.stop_holds() {
            return false; // stopped, not finished
        }
        let workable = |arm: ArmId| self.arms.get(&arm).is_some_and(ArmSlot::workable);
        // The same test `tick` applies when parked: in the window, with the margin left.
        let margin = self.params.min_window_left_m;
        let (lo, hi) = self.bank_apple_x_range_m(x);
        !self
            .waiting
            .between(lo, hi)
            .filter_map(|id| self.apples.get(&id))
            .any(|a| a.windows.iter().any(|w| w.contains(x) && w.to_x_m - x >= margin && workable(w.arm)))
    }

    /// Arms appearing and going away, oldest first (the last few hundred).
    #[must_use]
    pub fn arm_events(&self) -> &[ArmEvent] {
        &self.arm_events
    }

    /// The book as a status report (re-plan latency is the runner's to fill in).
    #[must_use]
    pub fn status_report(&self, now_s: f64) -> CoordinatorStatusReport {
        let mut by_state: BTreeMap<String, usize> = ["unassigned", "assigned", "picked", "missed", "failed", "unreachable", "expired"]
            .iter()
            .map(|s| ((*s).to_owned(), 0))
            .collect();
        let apples: Vec<AppleEntry> = self
            .apples
            .values()
            .map(|a| {
                let (state, arm, reason) = (a.state.name(), a.state.arm(), a.state.reason().map(str::to_owned));
                *by_state.entry(state.to_owned()).or_insert(0) += 1;
                AppleEntry { apple: a.id, state: state.to_owned(), arm, reason, world_m: a.world_m.into(), diameter_m: Some(a.diameter_m) }
            })
            .collect();
        CoordinatorStatusReport {
            time_s: now_s,
            apples_by_state: by_state,
            arms: self
                .arms
                .values()
                .map(|s| ArmQueue {
                    arm: s.reach.arm,
                    alive: s.alive,
                    phase: s.phase,
                    queue: s.apple.into_iter().collect(),
                    picks: s.picks,
                    starts: s.starts,
                    clock_offset_ms: s.clock_offset_s().map(|o| o * 1e3),
                    excluded: match s.silent_since_s {
                        Some(t) => Some(format!(
                            "silent for {:.1} s (no state or heartbeat): a hung process or a cut link",
                            (now_s - t).max(0.0) + self.params.arm_silence_s
                        )),
                        None if !s.alive && s.starts == 0 && !self.arm_events.iter().any(|e| e.arm == s.reach.arm) => {
                            Some(NEVER_HEARD.to_owned())
                        }
                        None => s.excluded.clone(),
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
        }
    }

    /// Mean time per phase over every arm's picks, s, by lower-case phase name.
    #[must_use]
    pub fn phase_means_s(&self) -> BTreeMap<String, f64> {
        let n: u32 = self.arms.values().map(|s| s.timed_picks).sum();
        PHASE_NAMES
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let sum: f64 = self.arms.values().map(|s| s.phase_sum_s[i]).sum();
                ((*name).to_owned(), if n > 0 { sum / f64::from(n) } else { 0.0 })
            })
            .collect()
    }

    /// Mean `cycle / bound` over every arm's picks (0 before the first).
    #[must_use]
    pub fn mean_cycle_bound_ratio(&self) -> f64 {
        let n: u32 = self.arms.values().map(|s| s.bounded_picks).sum();
        let sum: f64 = self.arms.values().map(|s| s.bound_ratio_sum).sum();
        if n > 0 { sum / f64::from(n) } else { 0.0 }
    }

    /// Checks the book's invariants; `Err` names the first broken one.
    pub fn check_invariants(&self) -> Result<(), String> {
        let unassigned: BTreeSet<AppleId> = self.apples.values().filter(|a| a.state == AppleState::Unassigned).map(|a| a.id).collect();
        let waiting: BTreeSet<AppleId> = self.waiting.ids().collect();
        if unassigned != waiting || self.waiting.len() != waiting.len() {
            return Err(format!("the waiting index {waiting:?} differs from the unassigned apples {unassigned:?}"));
        }
        for id in &waiting {
            let Some(a) = self.apples.get(id) else { continue };
            if self.waiting.between(a.world_m.x, a.world_m.x).all(|w| w != *id) {
                return Err(format!("waiting apple {id} is not indexed at its x {}", a.world_m.x));
            }
        }
        if self.pending.iter().any(|p| self.apples.contains_key(&p.id)) || self.pending.len() != self.pending_ids.len() {
            return Err("a pending detection is also in the book, or the pending ids are out of step".to_owned());
        }
        for slot in self.arms.values() {
            if let Some(apple) = slot.apple {
                match self.apples.get(&apple).map(|a| &a.state) {
                    Some(AppleState::Assigned { arm }) if *arm == slot.reach.arm => {}
                    None if self.adopted.get(&apple) == Some(&slot.reach.arm) => {}
                    other => return Err(format!("arm {} holds apple {apple} whose state is {other:?}", slot.reach.arm)),
                }
            }
        }
        for a in self.apples.values() {
            if let AppleState::Assigned { arm } = a.state {
                let holders = self.arms.values().filter(|s| s.apple == Some(a.id)).count();
                if holders != 1 || self.arms.get(&arm).and_then(|s| s.apple) != Some(a.id) {
                    return Err(format!("apple {} assigned to arm {arm} but held by {holders} arms", a.id));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::GreedySoonest;
    use vinebank_msg::{ArmStatus, DetectedApple, PlatformOdometry};

    fn reach(id: u16, x: f64) -> ArmReach {
        crate::reach::tests::reach(id, x, 1.5)
    }

    fn coordinator(arms: &[(u16, f64)]) -> Coordinator {
        let params = CoordinatorParams {
            arms: arms.iter().map(|&(id, x)| reach(id, x)).collect(),
            cycle_estimate_s: 7.0,
            min_window_left_m: 0.05,
            cruise_speed_mps: 0.25,
            max_failures: 2,
            heartbeat_period_s: 0.5,
            replan_distance_m: 0.01,
            stop_spacing_m: Some(0.45),
            interference_clearance_m: None,
            epoch_us: 7,
            starts: 1,
            stop_learn_s: 0.0,
            max_clock_offset_s: 0.05,
            arm_silence_s: 1.5,
            arm_watchdog_s: 2.5,
        };
        let mut c = Coordinator::new(params, Box::new(GreedySoonest));
        for &(id, _) in arms {
            c.arm_alive(0.0, ArmId(id), true);
        }
        c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 60.0 }));
        c
    }

    fn detect(c: &mut Coordinator, id: u32, p: [f64; 3]) {
        let d = Detections {
            time_s: 0.0,
            platform_x_m: 0.0,
            apples: vec![DetectedApple { apple: AppleId(id), position_platform_m: p, diameter_m: 0.08 }],
        };
        c.handle(0.0, &Message::Detections(d));
        c.take_in_detections(usize::MAX);
    }

    fn assignments(c: &mut Coordinator) -> Vec<Assignment> {
        c.drain_outbox().filter_map(|m| if let Message::Assignment(a) = m { Some(a) } else { None }).collect()
    }

    fn report(arm: u16, apple: u32, result: PickResult) -> Message {
        Message::PickReport(PickReport {
            arm: ArmId(arm),
            apple: AppleId(apple),
            result,
            time_s: 1.0,
            cycle_s: 8.0,
            grasp_at_arm_m: None,
            phases_s: [0.0; 6],
            grasp_attempts: 1,
            bound_s: 0.0,
        })
    }

    #[test]
    fn an_arm_never_heard_is_named_so_in_the_status_until_it_joins() {
        let mut c = coordinator(&[(0, 0.0)]);
        let mut params = c.params.clone();
        params.arms.push(reach(1, 0.5));
        c = Coordinator::new(params, Box::new(GreedySoonest));
        c.arm_alive(0.0, ArmId(0), true);
        let excluded =
            |c: &Coordinator, arm: u16| c.status_report(1.0).arms.iter().find(|a| a.arm == ArmId(arm)).and_then(|a| a.excluded.clone());
        assert_eq!(excluded(&c, 1).as_deref(), Some(NEVER_HEARD));
        assert_eq!(excluded(&c, 0), None, "an arm whose token is there is heard");
        c.arm_alive(2.0, ArmId(1), true);
        c.arm_alive(3.0, ArmId(1), false);
        assert_ne!(excluded(&c, 1).as_deref(), Some(NEVER_HEARD), "an arm that went away was heard once");
    }

    #[test]
    fn queued_detections_wait_outside_the_book_and_are_never_lost_or_doubled() {
        let mut c = coordinator(&[(0, 0.0)]);
        let apples = (1..=5).map(|i| DetectedApple { apple: AppleId(i), position_platform_m: [0.0, 1.3, 1.6], diameter_m: 0.08 }).collect();
        c.handle(0.0, &Message::Detections(Detections { time_s: 0.0, platform_x_m: 0.0, apples }));
        c.handle(
            0.0,
            &Message::Detections(Detections {
                time_s: 0.0,
                platform_x_m: 0.0,
                apples: vec![DetectedApple { apple: AppleId(3), position_platform_m: [0.0, 1.3, 1.6], diameter_m: 0.08 }],
            }),
        );
        assert_eq!((c.pending_detections(), c.apples().count()), (5, 0), "queued, not in the book yet");
        assert_eq!(c.stats().duplicate_detections, 1, "a queued apple detected again is a duplicate");
        c.tick(0.01);
        assert_eq!(c.pending_detections(), 5, "a tick searches no windows");
        assert!(assignments(&mut c).is_empty());
        c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: f64::INFINITY }));
        assert!(!c.harvest_finished(0.02), "not finished while detections wait");
        assert_eq!(c.take_in_detections(2), 2);
        assert_eq!((c.pending_detections(), c.apples().count()), (3, 2));
        c.check_invariants().expect("invariants while half taken in");
        c.tick(0.03);
        assert_eq!(assignments(&mut c).len(), 1, "taken-in apples are planned");
        c.close(0.04);
        assert_eq!((c.pending_detections(), c.apples().count()), (0, 5), "closing takes every queued apple in");
        assert!(c.apples().all(|a| a.state.is_final()));
        c.check_invariants().expect("invariants after close");
    }

    #[test]
    fn a_reachable_apple_goes_to_one_free_arm_and_a_pick_is_final() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let a = assignments(&mut c);
        assert_eq!(a.len(), 1);
        assert_eq!((a[0].arm, a[0].apple), (ArmId(0), AppleId(1)));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(0) });
        c.handle(1.0, &report(0, 1, PickResult::Picked));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
        c.check_invariants().unwrap();
    }

    #[test]
    fn an_apple_out_of_every_cone_is_unreachable_with_a_reason() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 3.5, 1.5]);
        match &c.apple(AppleId(1)).unwrap().state {
            AppleState::Unreachable { reason } => assert!(reason.contains("too far"), "{reason}"),
            other => panic!("{other:?}"),
        }
        c.tick(0.01);
        assert!(assignments(&mut c).is_empty());
    }

    #[test]
    fn two_apples_two_arms_never_one_apple_twice() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let a = assignments(&mut c);
        assert_eq!(a.len(), 1, "one apple goes to one arm: {a:?}");
        c.check_invariants().unwrap();
        detect(&mut c, 2, [0.1, 1.3, 1.75]);
        c.tick(0.02);
        let b = assignments(&mut c);
        assert_eq!(b.len(), 1);
        assert_ne!(a[0].arm, b[0].arm);
        assert_ne!(a[0].apple, b[0].apple);
        c.check_invariants().unwrap();
    }

    #[test]
    fn an_arm_that_goes_away_gives_its_apple_to_another() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let first = assignments(&mut c)[0].arm;
        c.arm_alive(0.5, first, false);
        c.tick(0.6);
        assert!(assignments(&mut c).is_empty(), "not before its watchdog time: a cut-off arm may still be picking");
        c.tick(3.01);
        let again = assignments(&mut c);
        assert_eq!(again.len(), 1);
        assert_ne!(again[0].arm, first);
        // A late report from the dead arm is stale and changes nothing.
        c.handle(3.1, &report(first.0, 1, PickResult::Picked));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: again[0].arm });
        assert_eq!(c.stats().stale_reports, 1);
        c.check_invariants().unwrap();
        // The arm comes back and gets work again.
        c.arm_alive(3.5, first, true);
        detect(&mut c, 2, [0.05, 1.3, 1.4]);
        c.tick(3.6);
        let back = assignments(&mut c);
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].arm, first);
    }

    #[test]
    fn failures_re_plan_until_the_limit_then_fail() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        assert_eq!(assignments(&mut c).len(), 1);
        c.handle(1.0, &report(0, 1, PickResult::Failed("timeout".into())));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Unassigned);
        c.tick(1.1);
        assert_eq!(assignments(&mut c).len(), 1, "re-planned");
        c.handle(2.0, &report(0, 1, PickResult::Failed("timeout".into())));
        assert!(matches!(c.apple(AppleId(1)).unwrap().state, AppleState::Failed { .. }));
    }

    #[test]
    fn a_miss_is_final_and_the_arm_moves_on() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        detect(&mut c, 2, [0.1, 1.3, 1.75]);
        c.tick(0.01);
        let a = assignments(&mut c);
        c.handle(1.0, &report(0, a[0].apple.0, PickResult::Missed("grasp failed".into())));
        c.tick(1.1);
        let b = assignments(&mut c);
        assert_eq!(b.len(), 1);
        assert_ne!(b[0].apple, a[0].apple);
        assert!(matches!(c.apple(a[0].apple).unwrap().state, AppleState::Missed { .. }));
    }

    #[test]
    fn closing_leaves_every_apple_final() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        detect(&mut c, 2, [0.1, 1.3, 1.75]);
        c.tick(0.01);
        c.close(5.0);
        assert!(c.apples().all(|a| a.state.is_final()));
        c.check_invariants().unwrap();
    }

    #[test]
    fn nonsense_odometry_and_duplicate_detections_are_counted() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: f64::NAN, speed_mps: 0.0, stop_left_s: 0.0 }));
        assert_eq!(c.stats().malformed, 1);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        assert_eq!(c.stats().duplicate_detections, 1);
        assert_eq!(c.apples().count(), 1);
    }

    fn working_on(arm: u16, apple: Option<u32>) -> Message {
        let phase = if apple.is_some() { ArmPhase::Extend } else { ArmPhase::Idle };
        Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 1.0, phase, apple.map(AppleId)))
    }

    #[test]
    fn a_fruit_in_the_gripper_does_not_keep_the_platform_at_its_stop() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.policy = Box::new(crate::policy::LookAhead);
        detect(&mut c, 1, [-0.6, 1.3, 1.6]);
        let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
        assert!(closes > 0.05 && closes < 0.45, "the apple is lost by moving to the next stop: {closes}");
        let leave_orders = |c: &mut Coordinator| c.drain_outbox().filter(|m| matches!(m, Message::PlatformCommand(_))).count();
        c.tick(0.01);
        assert_eq!(assignments(&mut c).len(), 1);
        let status = |phase| Message::ArmStatus(ArmStatus::synthetic(ArmId(0), 0.1, phase, Some(AppleId(1))));
        // The arm's last status from its previous pick (fruit in the gripper)
        // says nothing of this one.
        c.handle(0.05, &Message::ArmStatus(ArmStatus::synthetic(ArmId(0), 0.05, ArmPhase::Release, Some(AppleId(99)))));
        c.tick(0.06);
        assert_eq!(leave_orders(&mut c), 0, "a stale status of the last pick: stay");
        c.handle(0.1, &status(ArmPhase::Extend));
        c.tick(0.11);
        assert_eq!(leave_orders(&mut c), 0, "growing to an apple the next stop would lose: stay");
        c.handle(0.2, &status(ArmPhase::Grasp));
        c.tick(0.21);
        assert_eq!(leave_orders(&mut c), 0, "still on the tree");
        c.handle(0.3, &status(ArmPhase::Detach));
        c.tick(0.31);
        assert_eq!(leave_orders(&mut c), 1, "held: moving on loses nothing");
    }

    #[test]
    fn no_pick_starts_at_a_stop_the_platform_was_just_told_to_leave_that_its_window_would_not_outlast() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.policy = Box::new(crate::policy::LookAhead);
        c.tick(0.01);
        let leave = c.drain_outbox().filter(|m| matches!(m, Message::PlatformCommand(_))).count();
        assert_eq!(leave, 1, "nothing to pick here: leave");
        // An apple seen before the odometry says the platform has started.
        detect(&mut c, 1, [-0.6, 1.3, 1.6]);
        let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
        assert!(closes > 0.05 && closes < 0.45, "its window closes short of the next stop: {closes}");
        c.tick(0.02);
        assert!(assignments(&mut c).is_empty(), "the platform is leaving: the pick would be carried out of reach");
        // Had the platform stayed, it would have been started.
        let mut stay = coordinator(&[(0, 0.0)]);
        detect(&mut stay, 1, [-0.6, 1.3, 1.6]);
        stay.tick(0.02);
        assert_eq!(assignments(&mut stay).len(), 1);
    }

    #[test]
    fn an_apple_whose_only_window_lies_between_two_stops_gets_a_stop_of_its_own() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.policy = Box::new(crate::policy::LookAhead);
        c.params.stop_spacing_m = Some(2.0);
        // Where the window of an apple at x = 0 lies, to shift it between the stops at 0 and 2 m.
        let probe = windows_for_all(&c.params.arms, &Vector3::new(0.0, 1.3, 1.6));
        let (from, to) = (probe[0].from_x_m, probe[0].to_x_m);
        assert!(to - from < 1.6, "the window must fit between two stops: {from}..{to}");
        let shift = 0.3 - from;
        detect(&mut c, 1, [shift, 1.3, 1.6]);
        let w = c.apple(AppleId(1)).unwrap().windows[0];
        assert!(w.from_x_m > 0.0 && !w.holds_a_later_stop(0.0, 2.0, 0.05), "{w:?}");
        c.tick(0.01);
        let orders: Vec<PlatformCommand> =
            c.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p) } else { None }).collect();
        assert_eq!(orders.len(), 1, "nothing to do here: leave");
        let at = orders[0].stop_next_at_x_m.expect("a stop inside the window");
        assert!(at > w.from_x_m && at <= w.from_x_m + STOP_INSIDE_WINDOW_M + 1e-12 && at < 2.0, "{at} for {w:?}");
        assert_eq!(c.stats().stops_added, 1);
        // Greedy keeps the configured motion: no order at all.
        let mut g = coordinator(&[(0, 0.0)]);
        g.params.stop_spacing_m = Some(2.0);
        detect(&mut g, 1, [shift, 1.3, 1.6]);
        g.tick(0.01);
        assert!(!g.drain_outbox().any(|m| matches!(m, Message::PlatformCommand(_))));
    }

    #[test]
    fn a_restarted_coordinator_adopts_picks_in_flight_and_never_doubles_them() {
        let mut c = coordinator(&[(0, 0.0), (1, 0.1)]);
        // Arm 0 is on apple 5 (given by the coordinator before the restart).
        c.handle(0.1, &working_on(0, Some(5)));
        // Then vision sees apple 5 (and 6) again.
        detect(&mut c, 5, [0.0, 1.3, 1.6]);
        detect(&mut c, 6, [0.05, 1.3, 1.7]);
        c.tick(0.2);
        let a = assignments(&mut c);
        assert!(a.iter().all(|a| a.apple != AppleId(5)), "apple 5 must not go to a second arm: {a:?}");
        assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Assigned { arm: ArmId(0) });
        c.check_invariants().unwrap();
        c.handle(5.0, &report(0, 5, PickResult::Picked));
        assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
        assert_eq!(c.stats().adopted, 1);
        // A late status naming a final apple changes nothing.
        c.handle(5.1, &working_on(0, Some(5)));
        assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
        c.check_invariants().unwrap();
    }

    #[test]
    fn an_arm_working_on_an_apple_given_to_another_is_cancelled() {
        let mut c2 = coordinator(&[(0, 0.0), (1, 0.1)]);
        detect(&mut c2, 1, [0.0, 1.3, 1.6]);
        c2.tick(0.01);
        let given = assignments(&mut c2);
        let holder = given[0].arm;
        let other = if holder == ArmId(0) { 1 } else { 0 };
        c2.handle(0.5, &working_on(other, Some(1)));
        let cancels: Vec<Message> = c2.drain_outbox().filter(|m| matches!(m, Message::Cancel(_))).collect();
        assert_eq!(cancels, vec![Message::Cancel(Cancel { arm: ArmId(other), apple: AppleId(1) })]);
        c2.check_invariants().unwrap();
    }

    #[test]
    fn the_harvest_is_finished_only_when_parked_and_idle() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        assert!(!c.harvest_finished(0.0), "the platform still has a stop to finish");
        c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: f64::INFINITY }));
        assert!(!c.harvest_finished(0.0), "an apple in reach of a free arm waits");
        c.tick(0.01);
        let a = assignments(&mut c);
        assert!(!c.harvest_finished(0.02), "an arm is on an apple");
        c.handle(5.0, &report(0, a[0].apple.0, PickResult::Picked));
        assert!(c.harvest_finished(5.0));
        let r = c.status_report(5.0);
        assert!(r.finished);
        assert_eq!(r.apples_by_state["picked"], 1);
        assert_eq!(r.apples_by_state["unassigned"], 0);
        assert_eq!(r.apples.len(), 1);
    }

    #[test]
    fn a_gone_arm_adopts_nothing() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.arm_alive(1.0, ArmId(0), false);
        c.handle(1.01, &working_on(0, Some(5)));
        detect(&mut c, 5, [0.0, 1.3, 1.6]);
        assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Unassigned, "a late state of a dead arm");
        assert_eq!(c.stats().adopted, 0);
        c.check_invariants().unwrap();
    }

    #[test]
    fn liveliness_changes_are_kept_as_arm_events() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.arm_alive(3.0, ArmId(0), false);
        c.arm_alive(3.5, ArmId(0), false);
        c.arm_alive(4.0, ArmId(0), true);
        let ev: Vec<(bool, f64)> = c.arm_events().iter().map(|e| (e.alive, e.time_s)).collect();
        assert_eq!(ev, vec![(true, 0.0), (false, 3.0), (true, 4.0)], "one event per change");
    }

    fn arm_beat(arm: u16, time_s: f64, stop: Option<StopLatch>) -> Message {
        Message::Heartbeat(Heartbeat { arm: Some(ArmId(arm)), seq: 1, time_s, epoch: 3, starts: 2, stop })
    }

    fn stop_message(engaged: bool, issued_s: f64) -> Message {
        Message::EmergencyStop(vinebank_msg::EmergencyStop { engaged, reason: "test".into(), issued_s })
    }

    fn beats(c: &mut Coordinator) -> Vec<Heartbeat> {
        c.drain_outbox().filter_map(|m| if let Message::Heartbeat(h) = m { Some(h) } else { None }).collect()
    }

    #[test]
    fn under_an_emergency_stop_no_work_is_given_out_and_the_harvest_is_not_finished() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.handle(0.0, &stop_message(true, 10.0));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.1);
        let out: Vec<Message> = c.drain_outbox().collect();
        assert!(!out.iter().any(|m| matches!(m, Message::Assignment(_))), "{out:?}");
        let beat = out.iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h.clone()) } else { None }).expect("a heartbeat");
        assert_eq!(beat.stop, Some(StopLatch { engaged: true, issued_s: 10.0 }), "the latch goes out with every heartbeat");
        assert_eq!((beat.epoch, beat.starts), (7, 1));
        c.handle(0.1, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.1, x_m: 0.0, speed_mps: 0.0, stop_left_s: f64::INFINITY }));
        assert!(!c.harvest_finished(0.2), "stopped is not finished");
        // An arm that missed the release and still reports the old stop does not re-engage it.
        c.handle(0.3, &stop_message(false, 11.0));
        c.handle(0.3, &arm_beat(0, 0.3, Some(StopLatch { engaged: true, issued_s: 10.0 })));
        c.tick(0.4);
        let a = assignments(&mut c);
        assert_eq!(a.len(), 1, "work again after the release");
        assert_eq!((a[0].epoch, a[0].stop), (7, StopLatch { engaged: false, issued_s: 11.0 }), "assignments carry epoch and latch");
    }

    #[test]
    fn a_new_coordinator_learns_a_stop_in_force_from_the_arms_before_it_gives_out_work() {
        let params = CoordinatorParams { stop_learn_s: 1.25, ..coordinator(&[(0, 0.0), (1, 1.1)]).params.clone() };
        let mut c = Coordinator::new(params, Box::new(GreedySoonest));
        c.arm_alive(0.0, ArmId(0), true);
        c.arm_alive(0.0, ArmId(1), true);
        c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 60.0 }));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.0);
        assert_eq!(beats(&mut c)[0].stop, None, "it does not claim to know the latch before it heard the arms");
        assert_eq!(c.status_report(0.0).stop, None);
        // Arm 0 (started before the coordinator) knows the stop that is in force.
        c.handle(0.2, &arm_beat(0, 0.2, Some(StopLatch { engaged: true, issued_s: 5.0 })));
        c.tick(0.3);
        assert!(assignments(&mut c).is_empty(), "still learning: arm 1 not heard");
        // Arm 1 was restarted after the stop and knows nothing: the bank is still stopped.
        c.handle(0.6, &arm_beat(1, 0.6, None));
        c.tick(0.6);
        assert_eq!(c.stop_latch(), Some(StopLatch { engaged: true, issued_s: 5.0 }));
        assert!(assignments(&mut c).is_empty(), "no work under the stop it learnt");
        c.handle(0.7, &stop_message(false, 6.0));
        c.tick(0.7);
        assert_eq!(assignments(&mut c).len(), 1);
    }

    #[test]
    fn without_the_arms_the_latch_is_taken_as_never_stopped_once_the_learning_time_passed() {
        let params = CoordinatorParams { stop_learn_s: 1.25, ..coordinator(&[(0, 0.0)]).params.clone() };
        let mut c = Coordinator::new(params, Box::new(GreedySoonest));
        c.tick(0.0);
        c.tick(1.0);
        assert_eq!(c.stop_latch(), None);
        c.tick(1.3);
        assert_eq!(c.stop_latch(), Some(StopLatch::NEVER));
    }

    #[test]
    fn an_arm_whose_clock_is_off_gets_no_work_and_the_status_says_why() {
        let mut c = coordinator(&[(0, 0.0), (1, 0.3)]);
        // Arm 0's clock runs 200 ms ahead; arm 1's 3 ms (its heartbeats 1-4 ms late).
        for (k, delay) in [0.004, 0.001, 0.003].iter().enumerate() {
            let sent = 0.5 * k as f64;
            c.handle(sent + delay, &arm_beat(0, sent + 0.2, Some(StopLatch::NEVER)));
            c.handle(sent + delay, &arm_beat(1, sent + 0.003, Some(StopLatch::NEVER)));
        }
        let r = c.status_report(1.1);
        let arm = |id: u16| r.arms.iter().find(|a| a.arm == ArmId(id)).cloned().expect("arm");
        let off0 = arm(0).clock_offset_ms.expect("estimated");
        assert!((off0 - 199.0).abs() < 0.5, "offset less the smallest delay: {off0}");
        assert!(arm(0).excluded.as_deref().is_some_and(|w| w.contains("clock offset") && w.contains("50 ms")), "{:?}", arm(0));
        assert!(arm(1).excluded.is_none() && arm(1).clock_offset_ms.is_some_and(|o| o.abs() < 5.0), "{:?}", arm(1));
        assert_eq!(arm(0).starts, 2, "the start count its heartbeats carry");
        detect(&mut c, 1, [0.15, 1.3, 1.6]);
        c.tick(1.2);
        let a = assignments(&mut c);
        assert_eq!(a.iter().map(|a| a.arm).collect::<Vec<_>>(), vec![ArmId(1)], "only the arm with a good clock: {a:?}");
        // Its clock is fixed: the next heartbeats bring it back (the window forgets the old stamps).
        for k in 0..OFFSET_SAMPLES {
            let t = 2.0 + 0.5 * k as f64;
            c.handle(t + 0.001, &arm_beat(0, t, Some(StopLatch::NEVER)));
        }
        assert!(c.arms().find(|s| s.reach.arm == ArmId(0)).is_some_and(|s| s.excluded.is_none()));
    }

    fn beat_of(arm: u16, time_s: f64, epoch: u64) -> Message {
        Message::Heartbeat(Heartbeat { arm: Some(ArmId(arm)), seq: 1, time_s, epoch, starts: 1, stop: Some(StopLatch::NEVER) })
    }

    fn state_of(arm: u16, phase: ArmPhase, apple: Option<u32>) -> Message {
        Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 0.0, phase, apple.map(AppleId)))
    }

    #[test]
    fn a_silent_arm_gets_no_work_and_its_apple_goes_to_another_only_after_its_watchdog_time() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        c.handle(0.0, &beat_of(0, 0.0, 3));
        c.handle(0.0, &beat_of(1, 0.0, 3));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let first = assignments(&mut c)[0].arm;
        let other = if first == ArmId(0) { 1 } else { 0 };
        // `first` falls silent (a hung process, a cut link: its token may stay); the other goes on.
        for t in [0.5, 1.0, 1.6, 2.0, 2.4] {
            c.handle(t, &beat_of(other, t, 3));
            c.tick(t);
        }
        assert!(assignments(&mut c).is_empty(), "within its watchdog time the silent arm may still be picking");
        let r = c.status_report(2.4);
        let silent = r.arms.iter().find(|a| a.arm == first).expect("arm");
        assert!(silent.excluded.as_deref().is_some_and(|w| w.contains("silent")), "{silent:?}");
        c.handle(2.6, &beat_of(other, 2.6, 3));
        c.tick(2.6);
        let out: Vec<Message> = c.drain_outbox().collect();
        let again: Vec<_> = out.iter().filter_map(|m| if let Message::Assignment(a) = m { Some((a.arm, a.apple)) } else { None }).collect();
        assert_eq!(again, vec![(ArmId(other), AppleId(1))]);
        // The silent arm is told too, in case it hears what it cannot answer (a one-way loss).
        assert!(out.contains(&Message::Cancel(Cancel { arm: first, apple: AppleId(1) })), "{out:?}");
        let cancel_at = out.iter().position(|m| matches!(m, Message::Cancel(_)));
        let assign_at = out.iter().position(|m| matches!(m, Message::Assignment(_)));
        assert!(cancel_at < assign_at, "the cancel goes out before the apple's new assignment: {out:?}");
        assert_eq!(c.stats().reclaimed, 1);
        // Heard again: it works again (its late abort report is stale).
        c.handle(3.0, &beat_of(first.0, 3.0, 3));
        c.handle(3.0, &report(first.0, 1, PickResult::Failed("aborted".into())));
        assert!(c.arms().find(|s| s.reach.arm == first).is_some_and(ArmSlot::workable));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(other) });
        c.check_invariants().unwrap();
    }

    #[test]
    fn an_arm_back_with_a_pick_the_book_gave_away_gets_no_work_until_that_pick_is_over() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        c.handle(0.0, &beat_of(0, 0.0, 3));
        c.handle(0.0, &beat_of(1, 0.0, 3));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let first = assignments(&mut c)[0].arm;
        let other = if first == ArmId(0) { 1 } else { 0 };
        c.handle(0.02, &state_of(first.0, ArmPhase::Extend, Some(1)));
        for t in [0.5, 1.0, 1.6, 2.0, 2.6] {
            c.handle(t, &beat_of(other, t, 3));
            c.tick(t);
        }
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(other) }, "reclaimed and given away");
        let _ = c.drain_outbox();
        // `first` wakes up still on apple 1 (a hung process resumed): it is
        // told to cancel, and a new apple it could reach is not given to it.
        c.handle(3.0, &beat_of(first.0, 3.0, 3));
        c.handle(3.0, &state_of(first.0, ArmPhase::Extend, Some(1)));
        detect(&mut c, 2, [0.0, 1.3, 1.6]);
        c.tick(3.01);
        let out: Vec<Message> = c.drain_outbox().collect();
        assert!(out.contains(&Message::Cancel(Cancel { arm: first, apple: AppleId(1) })), "{out:?}");
        assert!(
            !out.iter().any(|m| matches!(m, Message::Assignment(a) if a.arm == first)),
            "an arm still on a pick got new work (it would refuse it: \"arm busy\", a failure against the apple): {out:?}"
        );
        // Its pick over (its state says so), it works again.
        c.handle(3.5, &state_of(first.0, ArmPhase::Idle, None));
        c.tick(3.51);
        let again = assignments(&mut c);
        assert_eq!(again.iter().map(|a| (a.arm, a.apple)).collect::<Vec<_>>(), vec![(first, AppleId(2))]);
        c.check_invariants().unwrap();
    }

    #[test]
    fn an_arm_heard_again_before_its_watchdog_time_keeps_its_apple() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        c.handle(0.0, &beat_of(0, 0.0, 3));
        c.handle(0.0, &beat_of(1, 0.0, 3));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let first = assignments(&mut c)[0].arm;
        c.arm_alive(1.0, first, false);
        c.tick(1.5);
        c.arm_alive(2.0, first, true);
        c.handle(2.0, &beat_of(first.0, 2.0, 3));
        c.tick(3.0);
        assert!(assignments(&mut c).is_empty());
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: first }, "a healed link: the arm goes on");
    }

    #[test]
    fn a_fruit_a_lost_arm_held_is_never_given_to_another_and_its_late_pick_counts() {
        let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        let first = assignments(&mut c)[0].arm;
        c.handle(0.5, &state_of(first.0, ArmPhase::Detach, Some(1)));
        c.arm_alive(1.0, first, false);
        c.tick(4.0);
        assert!(assignments(&mut c).is_empty(), "off the tree: no other arm can pick it");
        let st = c.apple(AppleId(1)).unwrap().state.clone();
        assert!(matches!(&st, AppleState::Failed { reason } if reason.contains("lost holding")), "{st:?}");
        c.check_invariants().unwrap();
        c.handle(6.0, &report(first.0, 1, PickResult::Picked));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Picked { arm: first }, "it reached the catcher after all");
    }

    #[test]
    fn an_assignment_the_arm_never_got_goes_back_after_a_second_of_idle_state() {
        let mut c = coordinator(&[(0, 0.0)]);
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        assert_eq!(assignments(&mut c).len(), 1);
        for t in [0.1, 0.5, 0.9] {
            c.handle(t, &state_of(0, ArmPhase::Idle, None));
        }
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(0) }, "a state may predate the assignment");
        c.handle(1.15, &state_of(0, ArmPhase::Idle, None));
        assert_eq!(c.stats().lost_assignments, 1);
        c.tick(1.2);
        assert_eq!(assignments(&mut c).len(), 1, "sent again");
        c.check_invariants().unwrap();
    }

    #[test]
    fn a_restarted_agent_gives_back_what_its_old_process_was_on() {
        let mut c = coordinator(&[(0, 0.0)]);
        c.handle(0.0, &beat_of(0, 0.0, 3));
        detect(&mut c, 1, [0.0, 1.3, 1.6]);
        c.tick(0.01);
        assert_eq!(assignments(&mut c).len(), 1);
        c.handle(0.5, &beat_of(0, 0.5, 4));
        assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Unassigned, "a new process knows nothing of the old one's pick");
        c.tick(0.6);
        assert_eq!(assignments(&mut c).len(), 1);
    }
}
