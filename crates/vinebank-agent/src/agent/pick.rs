//! The pick in hand: an assignment taken (or refused, with the reason in
//! a report), its target moved as the platform drives, a cancel, and the
//! report that ends it.

use super::Agent;
use crate::tuning::RETARGET_STEP_M;
use nalgebra::Vector3;
use vinebank_control::{PickOutcome, PickRecord};
use vinebank_model::ArmPose;
use vinebank_msg::{AppleId, Assignment, Cancel, Message, PickReport, PickResult};

/// The pick in hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Current {
    pub(super) apple: AppleId,
    pub(super) world_m: Vector3<f64>,
    pub(super) started_s: f64,
    pub(super) grasp_at_arm_m: Option<[f64; 3]>,
    cancelled: bool,
    bound_s: f64,
    start_length_m: f64,
    /// The platform x at which its target was last moved, m.
    retargeted_at_x_m: f64,
}

/// An assigned apple farther than this from the row's origin on any axis
/// is nonsense (a row is at most a few hundred metres), m.
const MAX_ROW_COORDINATE_M: f64 = 1.0e4;

impl Agent {
    /// An assignment: taken if it is for a known position, from this
    /// coordinator or a newer one, and the arm is free and not stopped;
    /// otherwise refused at once with the reason in a report.
    pub(super) fn assign(&mut self, now_s: f64, a: &Assignment) {
        let world = Vector3::from(a.apple_world_m);
        let arm = self.params.arm;
        let report = |result: &str| PickReport::refused(arm, a.apple, now_s, result);
        if !a.apple_world_m.iter().all(|v| v.is_finite() && v.abs() < MAX_ROW_COORDINATE_M) {
            self.counts.refused_assignments += 1;
            self.outbox.push(Message::PickReport(report("assignment refused: apple position not finite or out of range")));
            return;
        }
        // A stop it carries counts whatever becomes of the work (a latch
        // passed on can only engage).
        if super::watchdog::epoch_from_the_future(a.epoch, now_s) {
            self.counts.refused_assignments += 1;
            self.learn_stop(now_s, vinebank_msg::StopHeard::Relayed(&a.stop));
            return;
        }
        if a.epoch < self.watch.coordinator_epoch {
            self.counts.refused_assignments += 1;
            let why = format!("assignment refused: from coordinator epoch {}, older than {}", a.epoch, self.watch.coordinator_epoch);
            self.outbox.push(Message::PickReport(report(&why)));
            return;
        }
        // Replayed or late (the same coordinator's), or before this process
        // knows where the numbering stands (no coordinator heartbeat yet: it
        // could be a replay of its predecessor's work): no report (the pick
        // it names may be running: a refusal would fail it), no watchdog
        // reset, nothing started. The coordinator sends a refused one again
        // once the arm's state shows it idle without it.
        if self.watch.last_assignment.is_none_or(|last| (a.epoch, a.seq) <= last) {
            self.counts.refused_assignments += 1;
            self.learn_stop(now_s, vinebank_msg::StopHeard::Relayed(&a.stop));
            return;
        }
        self.watch.coordinator_epoch = a.epoch;
        self.watch.last_assignment = Some((a.epoch, a.seq));
        // An assignment is the coordinator's word as much as a heartbeat:
        // one after a partition heals is taken (refused until the next
        // heartbeat, it would count against the apple).
        self.heard_coordinator(now_s);
        self.learn_stop(now_s, vinebank_msg::StopHeard::Relayed(&a.stop));
        if self.halted() {
            self.outbox.push(Message::PickReport(report("emergency stop engaged")));
            return;
        }
        if let Some(age) = self.odometry_stale_s(now_s) {
            self.outbox.push(Message::PickReport(report(&format!("assignment refused: odometry {age:.1} s old"))));
            return;
        }
        if self.current.is_some() || !self.sequencer.can_start() {
            self.outbox.push(Message::PickReport(report("arm busy")));
            return;
        }
        let target = ArmPose::from_cartesian(&self.world_to_arm(&world, now_s));
        match self.sequencer.start(now_s, target) {
            Ok(()) => {
                // The agent does not weigh the fruit: the bound of the lightest (none).
                let bound_s =
                    vinebank_model::catcher::pick_bound(&self.params.pick_time, self.length_m, &target, 0.0, self.params.catch.as_ref())
                        .total_s;
                self.current = Some(Current {
                    apple: a.apple,
                    world_m: world,
                    started_s: now_s,
                    grasp_at_arm_m: None,
                    cancelled: false,
                    bound_s,
                    start_length_m: self.length_m,
                    retargeted_at_x_m: self.platform_x_m(now_s),
                });
            }
            Err(e) => self.outbox.push(Message::PickReport(report(&e.to_string()))),
        }
    }

    /// A cancel of the pick in hand: it aborts (retracts) and reports cancelled.
    pub(super) fn cancel(&mut self, now_s: f64, c: &Cancel) {
        // From an older coordinator than the newest heard: not its word any more.
        if c.epoch < self.watch.coordinator_epoch {
            return;
        }
        if let Some(cur) = self.current.as_mut().filter(|cur| cur.apple == c.apple) {
            cur.cancelled = true;
            self.sequencer.abort(now_s);
        }
    }

    /// Moves the target of the pick in hand with the platform (the apple
    /// moves in the arm frame only while the platform drives).
    pub(super) fn retarget(&mut self, now_s: f64) {
        let x = self.platform_x_m(now_s);
        let Some(cur) = self.current.as_mut() else { return };
        if (x - cur.retargeted_at_x_m).abs() > RETARGET_STEP_M {
            cur.retargeted_at_x_m = x;
            let world_m = cur.world_m;
            let target = ArmPose::from_cartesian(&self.world_to_arm(&world_m, now_s));
            self.sequencer.retarget(target);
        }
    }

    /// Ends the pick in hand with its report.
    pub(super) fn finish(&mut self, now_s: f64, outcome: PickOutcome, record: PickRecord) {
        let Some(cur) = self.current.take() else { return };
        // The platform may have moved the fruit during the pick: the bound of
        // the target where the gripper closed on it, from the same start.
        let bound_s = match cur.grasp_at_arm_m {
            Some(g) => {
                let at_grasp = ArmPose::from_cartesian(&Vector3::from(g));
                vinebank_model::catcher::pick_bound(&self.params.pick_time, cur.start_length_m, &at_grasp, 0.0, self.params.catch.as_ref())
                    .total_s
            }
            None => cur.bound_s,
        };
        let result = match outcome {
            PickOutcome::Picked => {
                self.counts.picks += 1;
                PickResult::Picked
            }
            PickOutcome::Missed { reason } => PickResult::Missed(reason.to_string()),
            PickOutcome::Fault { .. } if cur.cancelled => PickResult::Failed("cancelled".into()),
            PickOutcome::Fault { reason } => PickResult::Failed(reason.to_string()),
        };
        self.outbox.push(Message::PickReport(PickReport {
            arm: self.params.arm,
            apple: cur.apple,
            result,
            time_s: now_s,
            cycle_s: now_s - cur.started_s,
            grasp_at_arm_m: cur.grasp_at_arm_m,
            phases_s: record.phases.to_array(),
            grasp_attempts: record.grasp_attempts,
            bound_s,
        }));
    }
}
