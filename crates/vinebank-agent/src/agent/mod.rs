//! One arm's agent, one owner type ([`Agent`]) with each of its jobs in a
//! file of its own; time comes in as `now_s` and `dt_s`:
//! * `params`: what it is told about its arm, and its safety limits;
//! * `pick`: the pick in hand, from assignment to report;
//! * `halt`: holding still under an emergency stop or a board freeze;
//! * `watchdog`: what it does when the coordinator falls silent;
//! * `telemetry`: its state, heartbeats, state frames and status report.

mod halt;
mod odometry;
mod params;
mod pick;
mod telemetry;
#[cfg(test)]
mod tests;
mod watchdog;

pub use params::{AgentParams, safety_limits};

use crate::driver::ArmDriver;
use crate::limits::LimitBreach;
use crate::tuning::STALL_S;
use halt::Halt;
use nalgebra::Vector3;
use pick::Current;
use telemetry::Telemetry;
use vinebank_control::{ArmController, PickPhase, PickRecord, PickSequencer, SequencerOutput};
use vinebank_model::{ArmCommand, ArmPose};
use vinebank_msg::StopHeard;
use vinebank_msg::{AppleId, ArmId, ArmStatus, Message, PlatformOdometry};
use watchdog::CoordinatorWatch;

/// What the agent counts for its status: picks done, commands the limits
/// corrected, assignments refused.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Counts {
    /// Picks completed.
    picks: u32,
    /// Commands the limits corrected.
    limit_faults: u64,
    /// The last breach the limits corrected.
    last_breach: Option<LimitBreach>,
    /// Assignments refused as nonsense (not finite, older or future epoch,
    /// replayed).
    refused_assignments: u64,
    /// Coordinator heartbeats refused (an epoch from the future).
    refused_heartbeats: u64,
    /// Stop commands that changed nothing because they were refused.
    ignored_stops: u64,
    /// Why the last of them was.
    last_ignored_stop: Option<vinebank_msg::StopIgnored>,
    /// Odometry refused (not finite, dated ahead of the agent's clock, older than the one held).
    refused_odometry: u64,
}

/// One arm's agent.
#[derive(Debug, Clone)]
pub struct Agent {
    params: AgentParams,
    controller: ArmController,
    sequencer: PickSequencer,
    /// The pick in hand.
    current: Option<Current>,
    odometry: PlatformOdometry,
    /// Whether any odometry was taken yet.
    odometry_heard: bool,
    /// Why the arm is held still, if it is.
    halt: Halt,
    /// The coordinator as this agent hears it.
    watch: CoordinatorWatch,
    /// When it next tells, and what it told last.
    telemetry: Telemetry,
    counts: Counts,
    outbox: Vec<Message>,
    /// The set point of the last period (what a frozen arm keeps).
    last_setpoint: Option<vinebank_control::ArmSetpoint>,
    last_command: ArmCommand,
    last_phase: PickPhase,
    /// When the last control period ran (a stall shows as a gap).
    last_step_s: Option<f64>,
    /// The measured length of the last step, m (a new pick's bound starts there).
    length_m: f64,
}

impl Agent {
    /// An idle agent.
    #[must_use]
    pub fn new(params: AgentParams) -> Self {
        let sequencer = match params.catch {
            Some(planner) => PickSequencer::new(params.sequencer).with_catcher(planner),
            None => PickSequencer::new(params.sequencer),
        };
        Self {
            controller: ArmController::new(params.controller),
            sequencer,
            current: None,
            odometry: PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 0.0 },
            odometry_heard: false,
            halt: Halt::default(),
            watch: CoordinatorWatch::default(),
            telemetry: Telemetry::default(),
            counts: Counts::default(),
            outbox: Vec::new(),
            last_setpoint: None,
            last_command: ArmCommand::relaxed(params.sequencer.pressure_pa),
            last_phase: PickPhase::Idle,
            last_step_s: None,
            length_m: params.sequencer.home_length_m,
            params,
        }
    }

    /// This arm's id.
    #[must_use]
    pub fn arm(&self) -> ArmId {
        self.params.arm
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &AgentParams {
        &self.params
    }

    /// The state the agent published last (None before the first).
    #[must_use]
    pub fn last_status(&self) -> Option<&ArmStatus> {
        self.telemetry.last_status.as_ref()
    }

    /// The pick phase.
    #[must_use]
    pub fn phase(&self) -> PickPhase {
        self.sequencer.phase()
    }

    /// The apple being picked.
    #[must_use]
    pub fn current_apple(&self) -> Option<AppleId> {
        self.current.map(|c| c.apple)
    }

    /// Commands the limits had to correct.
    #[must_use]
    pub fn limit_faults(&self) -> u64 {
        self.counts.limit_faults
    }

    /// Picks completed.
    #[must_use]
    pub fn picks(&self) -> u32 {
        self.counts.picks
    }

    /// The last command sent to the driver.
    #[must_use]
    pub fn last_command(&self) -> &ArmCommand {
        &self.last_command
    }

    /// The sequencer's current target (arm frame), if picking.
    #[must_use]
    pub fn target(&self) -> Option<ArmPose> {
        self.sequencer.target()
    }

    /// The latest measured tip pose.
    #[must_use]
    pub fn measured_tip(&self) -> Option<ArmPose> {
        self.controller.measured_tip()
    }

    /// Messages produced since the last drain.
    pub fn drain_outbox(&mut self) -> std::vec::Drain<'_, Message> {
        self.outbox.drain(..)
    }

    /// The platform x the agent believes at `now_s` (odometry extrapolated).
    #[must_use]
    pub fn platform_x_m(&self, now_s: f64) -> f64 {
        let o = &self.odometry;
        o.x_m + o.speed_mps * (now_s - o.time_s).max(0.0)
    }

    /// Where a row-frame point is in this arm's frame at `now_s`.
    #[must_use]
    pub fn world_to_arm(&self, world_m: &Vector3<f64>, now_s: f64) -> Vector3<f64> {
        self.params.mount.row_to_arm(world_m, self.platform_x_m(now_s))
    }

    /// Takes one incoming message. Messages for other arms are ignored.
    pub fn handle(&mut self, now_s: f64, msg: &Message) {
        match msg {
            Message::Assignment(a) if a.arm == self.params.arm => self.assign(now_s, a),
            Message::Cancel(c) if c.arm == self.params.arm => self.cancel(now_s, c),
            Message::EmergencyStop(e) => self.learn_stop(now_s, StopHeard::Press(e.id)),
            Message::StopRelease(r) => self.learn_stop(now_s, StopHeard::Release(r)),
            Message::PlatformOdometry(o) => self.take_odometry(now_s, o),
            Message::Heartbeat(h) if h.arm.is_none() => self.coordinator_heartbeat(now_s, h),
            _ => {}
        }
    }

    /// One control period: read the arm, run sequencer and controllers,
    /// command the arm, and queue any state, heartbeat or outcome message.
    pub fn step(&mut self, now_s: f64, dt_s: f64, driver: &mut dyn ArmDriver) {
        if let Some(last) = self.last_step_s {
            // A period long after the last (the process was stopped or
            // starved): the pick did not run meanwhile, so its phase clocks
            // do not count the gap, as they do not count a stop's freeze.
            let gap_s = now_s - last - dt_s;
            if gap_s > STALL_S {
                self.sequencer.resume_after(gap_s);
                if let Some(cur) = self.current.as_mut() {
                    cur.started_s += gap_s;
                }
            }
        }
        self.last_step_s = Some(now_s);
        self.watch_coordinator(now_s);
        self.watch_odometry(now_s);
        let sensors = driver.sensors();
        self.watch_board(now_s, &sensors);
        self.retarget(now_s);
        let tip = self.controller.measured_tip();
        let still = self.holding_still();
        let out = match self.last_setpoint {
            // Frozen: the sequencer does not run, so no phase moves on and no timeout counts.
            Some(setpoint) if still => SequencerOutput { setpoint, phase: self.sequencer.phase(), outcome: None, record: None },
            _ => self.sequencer.step(now_s, &sensors, tip.as_ref()),
        };
        self.last_setpoint = Some(out.setpoint);
        let mut cmd = self.controller.update(&out.setpoint, &sensors, dt_s);
        if still {
            self.hold(&mut cmd, &sensors);
        } else {
            self.ran_unheld();
        }
        if let Some(b) = self.params.limits.enforce(&mut cmd, &sensors, self.last_command.pressure_setpoint_pa) {
            self.counts.limit_faults += 1;
            self.counts.last_breach = Some(b);
        }
        driver.command(&cmd);
        self.last_command = cmd;
        self.telemetry.last_period = Some((sensors, out.setpoint.pose));

        if out.phase == PickPhase::Detach
            && self.last_phase == PickPhase::Grasp
            && let (Some(cur), Some(t)) = (self.current.as_mut(), self.sequencer.target())
        {
            cur.grasp_at_arm_m = Some(t.to_cartesian().into());
        }
        self.last_phase = out.phase;

        self.length_m = sensors.length_m;
        if let Some(outcome) = out.outcome {
            self.finish(now_s, outcome, out.record.unwrap_or(PickRecord { phases: Default::default(), grasp_attempts: 0 }));
        }
        self.publish(now_s, &out.setpoint.pose, &sensors);
    }
}
