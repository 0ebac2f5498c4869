//! Holding the arm still: the emergency-stop latch the agent knows, and
//! the freeze of a pick whose board went silent past the grasp. Either way
//! the arm keeps its position, pressure and grip (a held fruit is neither
//! vented nor dropped) and the pick's phase clocks do not run.

use super::Agent;
use vinebank_control::PickPhase;
use vinebank_model::{ArmCommand, ArmSensors};
use vinebank_msg::StopLatch;

/// The agent's reasons to hold the arm still.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Halt {
    /// The emergency-stop latch this agent knows (`None`: it has not learnt
    /// it yet, and takes no work).
    pub(super) stop: Option<StopLatch>,
    /// When the stop in force began, agent time, s.
    pub(super) stopped_at_s: Option<f64>,
    /// Since when a board fault has frozen a pick past its grasp.
    pub(super) board_frozen_since_s: Option<f64>,
}

impl Agent {
    /// Whether an emergency stop holds the arm.
    #[must_use]
    pub fn halted(&self) -> bool {
        self.halt.stop.is_some_and(|l| l.engaged)
    }

    /// The emergency-stop latch this agent knows (`None` before it learnt one).
    #[must_use]
    pub fn stop_latch(&self) -> Option<StopLatch> {
        self.halt.stop
    }

    /// Takes a stop command heard on the stop's own keys (`relayed` false)
    /// or a latch passed on by the coordinator (`relayed` true: it may only
    /// engage; `StopLatch::take_relayed`). Engaging freezes the pick where
    /// it is: the arm holds position, pressure and gripper (a held fruit is
    /// neither vented nor dropped). Releasing resumes a pick that holds its
    /// fruit (its phase clocks do not count the stop) and aborts one that
    /// does not (the platform may have moved the apple meanwhile: the
    /// coordinator plans it again). A command refused is counted, with why.
    pub(super) fn learn_stop(&mut self, now_s: f64, heard: StopLatch, relayed: bool) {
        let was = self.halted();
        let latch = match vinebank_msg::learn_stop(self.halt.stop, heard, now_s, relayed) {
            Ok(l) => l,
            Err(why) => {
                self.stop_refused(why);
                return;
            }
        };
        self.halt.stop = Some(latch);
        if latch.engaged && !was {
            self.halt.stopped_at_s = Some(now_s);
        } else if !latch.engaged && was {
            let paused_s = self.halt.stopped_at_s.map_or(0.0, |t| (now_s - t).max(0.0));
            self.halt.stopped_at_s = None;
            self.sequencer.resume_after(paused_s);
            if let Some(cur) = self.current.as_mut() {
                cur.started_s += paused_s;
            }
            if matches!(self.sequencer.phase(), PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp) {
                self.sequencer.abort(now_s);
            }
        }
    }

    /// A real arm's board went silent or faulted. Before the grasp the
    /// sequencer ends the pick (failed: the coordinator re-plans its apple);
    /// from the grasp on (fruit in the gripper, or released into the
    /// catcher) the pick is frozen as under an emergency stop, the arm held
    /// where it is with its grip, and goes on when the board answers again.
    pub(super) fn watch_board(&mut self, now_s: f64, sensors: &vinebank_model::ArmSensors) {
        let board_fault = sensors.fault.is_some_and(|f| f.is_board());
        let past_grasp = matches!(self.sequencer.phase(), PickPhase::Detach | PickPhase::Release | PickPhase::Retract);
        if board_fault && (past_grasp || self.halt.board_frozen_since_s.is_some()) {
            self.halt.board_frozen_since_s.get_or_insert(now_s);
        } else if let Some(since) = self.halt.board_frozen_since_s.take() {
            self.sequencer.resume_after(now_s - since);
        }
    }

    /// A stop command refused before it reached [`Agent::handle`] (the
    /// runner's stop tap heard something that is not an engage): counted
    /// with the others, with why.
    pub fn stop_refused(&mut self, why: vinebank_msg::StopIgnored) {
        self.counts.ignored_stops += 1;
        self.counts.last_ignored_stop = Some(why);
    }

    /// Whether the arm is held still this period: under a stop, while the
    /// stop's state is not known yet (a restarted agent may be under one),
    /// or frozen by the board.
    pub(super) fn holding_still(&self) -> bool {
        self.halted() || self.halt.stop.is_none() || self.halt.board_frozen_since_s.is_some()
    }

    /// Turns this period's command into one that holds the arm where it is:
    /// cables at their encoder angles, rope still, pressure and gripper as
    /// they were (no vent, no drop). Until the stop's state is known this
    /// process has commanded nothing of its own: pressure and gripper are
    /// then held as measured (a restarted agent finds the arm as the last
    /// process left it, perhaps extended and holding a fruit).
    pub(super) fn hold(&self, cmd: &mut ArmCommand, sensors: &ArmSensors) {
        cmd.steer_motor_deg = sensors.steer_motor_deg.map(|a| if a.is_finite() { a } else { 0.0 });
        cmd.rope_speed_mps = 0.0;
        if self.halt.stop.is_none() {
            let measured = sensors.pressure_pa;
            cmd.pressure_setpoint_pa =
                if measured.is_finite() && measured > 0.0 { measured } else { self.last_command.pressure_setpoint_pa };
            cmd.gripper_closed = sensors.gripper_holding || self.last_command.gripper_closed;
        } else {
            cmd.pressure_setpoint_pa = self.last_command.pressure_setpoint_pa;
            cmd.gripper_closed = self.last_command.gripper_closed;
        }
    }
}
