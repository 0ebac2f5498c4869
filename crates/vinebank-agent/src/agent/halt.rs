//! Holding the arm still: the emergency-stop latch the agent knows, and
//! the freeze of a pick whose board went silent past the grasp. Either way
//! the arm keeps its position, pressure and grip (a held fruit is neither
//! vented nor dropped) and the pick's phase clocks do not run.

use super::Agent;
use vinebank_control::PickPhase;
use vinebank_model::{ArmCommand, ArmSensors};
use vinebank_msg::{StopBook, StopHeard, StopLatch};

/// The agent's reasons to hold the arm still.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Halt {
    /// What this agent knows of the emergency stop (`None`: it has not
    /// learnt it yet: it holds the arm and takes no work).
    pub(super) stop: Option<StopBook>,
    /// When the stop in force began, agent time, s.
    pub(super) stopped_at_s: Option<f64>,
    /// Since when a board fault has frozen a pick past its grasp.
    pub(super) board_frozen_since_s: Option<f64>,
    /// The command the arm is held at, taken once when the hold began.
    pub(super) held: Option<ArmCommand>,
    /// This process has commanded the arm itself (a period ran unheld):
    /// until then a hold is built from what the sensors measure, not from
    /// this process's defaults.
    pub(super) commanded: bool,
}

impl Agent {
    /// Whether an emergency stop holds the arm.
    #[must_use]
    pub fn halted(&self) -> bool {
        self.halt.stop.as_ref().is_some_and(StopBook::engaged)
    }

    /// The emergency-stop latch this agent knows (`None` before it learnt one).
    #[must_use]
    pub fn stop_latch(&self) -> Option<&StopLatch> {
        self.halt.stop.as_ref().map(StopBook::latch)
    }

    /// Takes a stop command (`vinebank_msg::stop` has the rules: a press
    /// always engages; a release lifts only if an operator of the bank
    /// signed it and it names every stop in force; a relayed latch can only
    /// engage, and the releases it carries are checked as if heard).
    /// Engaging freezes the pick where it is: the arm holds position,
    /// pressure and gripper (a held fruit is neither vented nor dropped).
    /// Releasing resumes a pick that holds its fruit (its phase clocks do
    /// not count the stop) and aborts one that does not (the platform may
    /// have moved the apple meanwhile: the coordinator plans it again). A
    /// command refused is counted, with why (a repeat of one taken is
    /// not); a refused release leaves an agent that knew nothing knowing
    /// nothing.
    pub(super) fn learn_stop(&mut self, now_s: f64, heard: StopHeard<'_>) {
        let was = self.halted();
        let before = self.halt.stop.as_ref().map(|b| b.latch().in_force.clone());
        let (_, refused) = vinebank_msg::learn_stop(&mut self.halt.stop, heard, &self.params.operators);
        if let Some(why) = refused.filter(|w| !w.is_repeat()) {
            self.stop_refused(why);
        }
        let after = self.halt.stop.as_ref().map(|b| b.latch().in_force.clone());
        self.telemetry.stop_news |= after.is_some() && after != before;
        match (was, self.halted()) {
            (false, true) => self.halt.stopped_at_s = Some(now_s),
            (true, false) => self.resume(now_s),
            _ => {}
        }
    }

    /// The stop was lifted at `now_s`.
    fn resume(&mut self, now_s: f64) {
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
    /// runner's stop tap heard something that is not a press): counted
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

    /// Turns this period's command into the one the arm is held at: taken
    /// once, when the hold begins, and kept (a hold that re-read the
    /// sensors every period would follow their drift). Cables at their
    /// encoder angles, rope still, pressure and gripper as commanded last
    /// (no vent, no drop); if this process has commanded nothing yet (a
    /// restarted agent finds the arm as the last process left it, perhaps
    /// extended and holding a fruit) pressure and gripper as measured.
    pub(super) fn hold(&mut self, cmd: &mut ArmCommand, sensors: &ArmSensors) {
        let last = self.last_command;
        let commanded = self.halt.commanded;
        *cmd = *self.halt.held.get_or_insert_with(|| held_command(&last, sensors, commanded));
    }

    /// A period ran unheld: the next hold is taken afresh.
    pub(super) fn ran_unheld(&mut self) {
        self.halt.held = None;
        self.halt.commanded = true;
    }
}

/// The command that holds the arm where it is: see [`Agent::hold`].
fn held_command(last: &ArmCommand, sensors: &ArmSensors, commanded: bool) -> ArmCommand {
    let mut steer_motor_deg = last.steer_motor_deg;
    for (held, measured) in steer_motor_deg.iter_mut().zip(sensors.steer_motor_deg) {
        if measured.is_finite() {
            *held = measured;
        }
    }
    let measured_pa = sensors.pressure_pa;
    let (pressure_setpoint_pa, gripper_closed) = if commanded {
        (last.pressure_setpoint_pa, last.gripper_closed)
    } else {
        let pa = if measured_pa.is_finite() && measured_pa > 0.0 { measured_pa } else { last.pressure_setpoint_pa };
        (pa, sensors.gripper_holding || last.gripper_closed)
    };
    ArmCommand { steer_motor_deg, rope_speed_mps: 0.0, pressure_setpoint_pa, gripper_closed }
}
