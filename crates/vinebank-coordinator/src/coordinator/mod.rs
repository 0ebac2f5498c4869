//! The apple book and the re-planning around it: one owner type,
//! [`Coordinator`], with each of its jobs in a file of its own (time comes in
//! as `now_s`; messages out through the outbox):
//! * `book`: each apple's state and record, and the book's invariants;
//! * `arm_slot`, `links`: each arm as the coordinator hears it (liveliness,
//!   silence, epochs, clock offsets) and what happens when it goes away;
//! * `intake`: detections queued, then entered with their windows;
//! * `outcomes`: pick reports, the tally they feed and the cycle estimate;
//! * `planning`: the re-plan of each tick and the rules a plan must keep;
//! * `platform`: odometry in, orders to leave a stop or stay at it out;
//! * `speed`: the continuous platform's speed, planned with the picks;
//! * `motion_watch`: whether the motion may be planned (fresh odometry, a
//!   drive that follows its orders);
//! * `stop`: the emergency-stop latch as the coordinator knows it;
//! * `status`: the status report, its means and whether the harvest is over;
//! * `params`: its tuning and counters.
//!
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

mod arm_slot;
mod book;
mod clearance;
mod intake;
mod links;
mod motion_watch;
mod outcomes;
mod params;
mod planning;
mod platform;
mod speed;
mod status;
mod stop;
#[cfg(test)]
mod tests;

pub use arm_slot::{ArmLink, ArmSlot, ArmWork, PickTally};
pub use book::{AppleHistory, AppleRecord, AppleState};
pub use intake::{IntakeLimits, IntakeRefusal};
pub use params::{CoordinatorParams, CoordinatorStats};
pub use status::NEVER_HEARD;

use crate::policy::AssignmentPolicy;
use crate::waiting::WaitingIndex;
use intake::PendingApple;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use vinebank_msg::{AppleId, ArmEvent, ArmId, Message, StopBook};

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
    /// Intake refusals not yet taken by the runner, and which kinds were
    /// already told (each kind is logged once).
    intake_notices: Vec<IntakeRefusal>,
    intake_told: [bool; 3],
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
    /// What the coordinator knows of the emergency stop (presses, releases,
    /// the arms' heartbeats).
    stop_heard: StopBook,
    /// The number of the last assignment sent (each one more).
    assignment_seq: u64,
    /// Whether the latch is known: every arm was heard, or `stop_learn_s` passed.
    stop_known: bool,
    /// The first tick, s.
    started_s: Option<f64>,
    /// When the bank last made progress, s: a pick report came in, or the
    /// platform came to a stand. A stay lease is renewed only while this is recent.
    last_progress_s: f64,
    /// When the last stay order went out, s.
    last_stay_ordered_s: f64,
    /// The continuous platform's planned speed, m/s (the configured speed
    /// until the first plan), when it was last planned and last ordered, s.
    planned_speed_mps: f64,
    /// The furthest row x of any apple detected, m: fruit beyond it is not
    /// known yet, which bounds how far the platform may be sent on.
    seen_to_x_m: f64,
    speed_planned_s: f64,
    last_speed_ordered_s: f64,
    /// When odometry last arrived, on this coordinator's clock, s.
    odometry_heard_s: Option<f64>,
    /// When the standing leave order first went out, s.
    leave_ordered_s: f64,
    /// The last speed cap ordered, m/s, and until when its lease holds, s.
    ordered_speed_mps: f64,
    ordered_speed_until_s: f64,
    /// Since when the odometry shows the drive over that cap, s.
    speed_over_since_s: Option<f64>,
    /// Why the platform's motion is not planned now (`None`: it is, where
    /// the policy drives the platform).
    motion_off: Option<String>,
    /// The stop the drive was found not leaving when ordered.
    drive_ignored_at_x_m: Option<f64>,
}

impl Coordinator {
    /// A coordinator with no apples; every arm starts not alive until
    /// liveliness says otherwise.
    #[must_use]
    pub fn new(params: CoordinatorParams, policy: Box<dyn AssignmentPolicy>) -> Self {
        let arms = params.arms.iter().map(|r| (r.arm, ArmSlot::new(*r, params.cycle_estimate_s))).collect();
        let cruise_speed_mps = params.cruise_speed_mps;
        Self {
            params,
            policy,
            apples: BTreeMap::new(),
            waiting: WaitingIndex::default(),
            pending: VecDeque::new(),
            pending_ids: BTreeSet::new(),
            intake_notices: Vec::new(),
            intake_told: [false; 3],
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
            stop_heard: StopBook::new(),
            assignment_seq: 0,
            stop_known: false,
            started_s: None,
            last_progress_s: f64::NEG_INFINITY,
            last_stay_ordered_s: f64::NEG_INFINITY,
            planned_speed_mps: cruise_speed_mps,
            seen_to_x_m: f64::NEG_INFINITY,
            speed_planned_s: f64::NEG_INFINITY,
            last_speed_ordered_s: f64::NEG_INFINITY,
            odometry_heard_s: None,
            leave_ordered_s: f64::NEG_INFINITY,
            ordered_speed_mps: cruise_speed_mps,
            ordered_speed_until_s: f64::NEG_INFINITY,
            speed_over_since_s: None,
            motion_off: None,
            drive_ignored_at_x_m: None,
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

    /// Takes one incoming message.
    pub fn handle(&mut self, now_s: f64, msg: &Message) {
        match msg {
            Message::Detections(d) => self.detections(now_s, d),
            Message::PickReport(r) => self.report(now_s, r),
            Message::ArmStatus(s) => self.arm_state(now_s, s),
            Message::PlatformOdometry(o) => self.odometry(now_s, o),
            Message::Heartbeat(h) => {
                if let Some(arm) = h.arm {
                    self.heard(now_s, arm);
                    self.arm_heartbeat(now_s, arm, h);
                }
            }
            Message::EmergencyStop(e) => self.learn_stop(vinebank_msg::StopHeard::Press(e.id)),
            Message::StopRelease(r) => self.learn_stop(vinebank_msg::StopHeard::Release(r)),
            Message::Assignment(_) | Message::Cancel(_) | Message::AppleTruth(_) | Message::PlatformCommand(_) | Message::TipSample(_) => {}
        }
    }

    /// Arms appearing and going away, oldest first (the last few hundred).
    #[must_use]
    pub fn arm_events(&self) -> &[ArmEvent] {
        &self.arm_events
    }
}
