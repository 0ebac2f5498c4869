//! The agent state machine.

use crate::driver::ArmDriver;
use crate::limits::{LimitBreach, SafetyLimits};
use nalgebra::Vector3;
use vinebank_control::{
    ArmController, ArmControllerParams, PickOutcome, PickPhase, PickRecord, PickSequencer, SequencerOutput, SequencerParams,
};
use vinebank_model::{ArmCommand, ArmMount, ArmPose, PickTimeModel};
use vinebank_msg::{
    AppleId, ArmId, ArmPhase, ArmStatus, ArmStatusReport, Assignment, Heartbeat, LoopTiming, Message, PickReport, PickResult,
    PlatformOdometry, StateFrame, StopLatch, fault_bits,
};

/// Radius of the central pulley that reels the tip rope, m. Assumed: the
/// paper gives no size. Only the state frame's `length_motor_deg` uses it.
pub const CENTRAL_PULLEY_RADIUS_M: f64 = 0.02;

/// Everything an agent needs to know about its arm and its duties.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentParams {
    /// This arm.
    pub arm: ArmId,
    /// Where it sits on the platform.
    pub mount: ArmMount,
    /// Its controllers.
    pub controller: ArmControllerParams,
    /// Its pick sequence.
    pub sequencer: SequencerParams,
    /// Its actuators' figures, for each pick's physical bound.
    pub pick_time: PickTimeModel,
    /// Period of `ArmStatus` messages, s (default 50 Hz).
    pub state_period_s: f64,
    /// Period of heartbeats, s.
    pub heartbeat_period_s: f64,
    /// With no coordinator heartbeat for this long (once one was heard) the
    /// agent aborts a pick that holds no apple yet, lets one that holds an
    /// apple finish, and takes no new work until heartbeats return, s.
    pub coordinator_watchdog_s: f64,
    /// What every command is checked against before it reaches the arm.
    pub limits: SafetyLimits,
    /// This process's epoch: its start time, us since the Unix epoch (0 in
    /// the simulation). Sent in every heartbeat.
    pub epoch_us: u64,
    /// How many times this agent's process has started (1 the first time).
    pub starts: u32,
}

impl AgentParams {
    /// The parameters of one arm of a bank, as both the simulation and the
    /// agent process use them.
    #[must_use]
    pub fn for_bank_arm(bank: &vinebank_config::BankConfig, arm: &vinebank_config::BankArm) -> Self {
        let c = &arm.config;
        Self {
            arm: ArmId(arm.id),
            mount: arm.mount,
            controller: c.controller_params_on(&arm.mount),
            sequencer: c.sequencer_params(),
            pick_time: c.pick_time_model(),
            state_period_s: 1.0 / bank.state_rate_hz,
            heartbeat_period_s: bank.heartbeat_period_s,
            coordinator_watchdog_s: bank.deploy.coordinator_watchdog_s,
            limits: safety_limits(c),
            epoch_us: 0,
            starts: 1,
        }
    }
}

/// A gap between control periods longer than this is a stall (a stopped
/// or starved process), not control time, s.
const STALL_S: f64 = 0.25;

/// The limits of an arm of this configuration.
#[must_use]
pub fn safety_limits(c: &vinebank_config::ArmConfig) -> SafetyLimits {
    let controller = c.controller_params();
    let loaded = c.sequencer_params().loaded;
    SafetyLimits {
        operating_limit_pa: controller.operating_pressure_max_pa,
        buckling: c.payload_limit(),
        empty_payload_kg: c.tip.gripper_mass_kg,
        holding_payload_kg: loaded.payload_kg,
        steer_motor_range_deg: controller.steer_motor_range_deg,
        rope_speed_max_mps: controller.max_rope_speed_mps,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Current {
    apple: AppleId,
    world_m: Vector3<f64>,
    started_s: f64,
    grasp_at_arm_m: Option<[f64; 3]>,
    cancelled: bool,
    bound_s: f64,
    start_length_m: f64,
}

/// One arm's agent.
#[derive(Debug, Clone)]
pub struct Agent {
    params: AgentParams,
    controller: ArmController,
    sequencer: PickSequencer,
    current: Option<Current>,
    odometry: PlatformOdometry,
    /// The emergency-stop latch this agent knows (`None`: it has not learnt
    /// it yet, and takes no work).
    stop: Option<StopLatch>,
    /// When the stop in force began, agent time, s.
    stopped_at_s: Option<f64>,
    /// Since when a board fault has frozen a pick past its grasp.
    board_frozen_since_s: Option<f64>,
    /// The newest coordinator epoch heard: older assignments are refused.
    coordinator_epoch: u64,
    /// Commands the limits corrected, and the last breach.
    limit_faults: u64,
    last_breach: Option<LimitBreach>,
    /// Assignments refused as nonsense (not finite, older epoch).
    refused_assignments: u64,
    /// The set point of the last period (what a frozen arm keeps).
    last_setpoint: Option<vinebank_control::ArmSetpoint>,
    outbox: Vec<Message>,
    next_state_s: f64,
    next_heartbeat_s: f64,
    heartbeat_seq: u64,
    picks: u32,
    last_command: ArmCommand,
    last_phase: PickPhase,
    retargeted_at_x_m: f64,
    last_coordinator_s: Option<f64>,
    watchdog_tripped: bool,
    /// How many times the watchdog has tripped since the start.
    watchdog_trips: u32,
    /// When the last control period ran (a stall shows as a gap).
    last_step_s: Option<f64>,
    last_status: Option<ArmStatus>,
    /// What the last period read and aimed at, for the state frame.
    last_period: Option<(vinebank_model::ArmSensors, ArmPose)>,
    frame_seq: u64,
    /// The measured length of the last step, m (a new pick's bound starts there).
    length_m: f64,
}

/// An assigned apple farther than this from the row's origin on any axis
/// is nonsense (a row is at most a few hundred metres), m.
const MAX_ROW_COORDINATE_M: f64 = 1.0e4;

/// Platform travel after which a running pick's target is moved, m.
const RETARGET_STEP_M: f64 = 0.0005;

impl Agent {
    /// An idle agent.
    #[must_use]
    pub fn new(params: AgentParams) -> Self {
        Self {
            params,
            controller: ArmController::new(params.controller),
            sequencer: PickSequencer::new(params.sequencer),
            current: None,
            odometry: PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 0.0 },
            stop: None,
            stopped_at_s: None,
            board_frozen_since_s: None,
            coordinator_epoch: 0,
            limit_faults: 0,
            last_breach: None,
            refused_assignments: 0,
            last_setpoint: None,
            outbox: Vec::new(),
            next_state_s: 0.0,
            next_heartbeat_s: 0.0,
            heartbeat_seq: 0,
            picks: 0,
            last_command: ArmCommand::relaxed(params.sequencer.pressure_pa),
            last_phase: PickPhase::Idle,
            retargeted_at_x_m: f64::NAN,
            last_coordinator_s: None,
            watchdog_tripped: false,
            watchdog_trips: 0,
            last_step_s: None,
            last_status: None,
            last_period: None,
            frame_seq: 0,
            length_m: params.sequencer.home_length_m,
        }
    }

    /// Whether the coordinator watchdog holds the arm.
    #[must_use]
    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// What the agent is doing, for a status query; `timing` is the runner's.
    #[must_use]
    pub fn status_report(&self, now_s: f64, timing: LoopTiming) -> ArmStatusReport {
        let s = self.last_status.as_ref();
        let mut faults = Vec::new();
        if let Some(f) = s.and_then(|s| s.fault.clone()) {
            faults.push(f);
        }
        match self.stop {
            Some(l) if l.engaged => faults.push("emergency stop engaged".to_owned()),
            None => faults.push("emergency stop state not known yet: taking no work".to_owned()),
            Some(_) => {}
        }
        if let Some(b) = &self.last_breach {
            faults.push(format!("{} commands corrected by the limits, last: {b}", self.limit_faults));
        }
        if self.watchdog_tripped {
            faults.push("no coordinator heartbeat: holding retracted".to_owned());
        }
        ArmStatusReport {
            arm: self.params.arm,
            time_s: now_s,
            // Now, not as of the last published state (a release 20 ms ago shows).
            phase: if self.halted() || s.is_some_and(|s| s.fault.is_some()) {
                ArmPhase::Halted
            } else {
                wire_phase(self.sequencer.phase())
            },
            pose: s.map_or([0.0; 3], |s| [s.length_m, s.pitch_deg, s.rotation_deg]),
            setpoint: s.map_or([0.0; 3], |s| s.setpoint),
            target_apple: self.current_apple(),
            target_world_m: self.current.map(|c| c.world_m.into()),
            picks: self.picks,
            faults,
            watchdog_tripped: self.watchdog_tripped,
            watchdog_trips: self.watchdog_trips,
            estop_since_s: self.stopped_at_s,
            timing,
            stop: self.stop,
            limit_faults: self.limit_faults,
            refused_assignments: self.refused_assignments,
            starts: self.params.starts,
            epoch_us: self.params.epoch_us,
            wire_version: vinebank_msg::WIRE_VERSION,
            malformed_messages: 0,
            foreign_versions: std::collections::BTreeMap::new(),
            pid: 0,
            coordinator_epoch_us: self.coordinator_epoch,
            driver: None,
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
        self.last_status.as_ref()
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

    /// Whether an emergency stop holds the arm.
    #[must_use]
    pub fn halted(&self) -> bool {
        self.stop.is_some_and(|l| l.engaged)
    }

    /// The emergency-stop latch this agent knows (`None` before it learnt one).
    #[must_use]
    pub fn stop_latch(&self) -> Option<StopLatch> {
        self.stop
    }

    /// Commands the limits had to correct.
    #[must_use]
    pub fn limit_faults(&self) -> u64 {
        self.limit_faults
    }

    /// Takes the newest stop command heard (directly, or passed on by the
    /// coordinator). Engaging freezes the pick where it is: the arm holds
    /// position, pressure and gripper (a held fruit is neither vented nor
    /// dropped). Releasing resumes a pick that holds its fruit (its phase
    /// clocks do not count the stop) and aborts one that does not (the
    /// platform may have moved the apple meanwhile: the coordinator plans it again).
    fn learn_stop(&mut self, now_s: f64, heard: StopLatch) {
        let was = self.halted();
        let latch = self.stop.map_or(heard, |l| l.merge(heard));
        self.stop = Some(latch);
        if latch.engaged && !was {
            self.stopped_at_s = Some(now_s);
        } else if !latch.engaged && was {
            let paused_s = self.stopped_at_s.map_or(0.0, |t| (now_s - t).max(0.0));
            self.stopped_at_s = None;
            self.sequencer.resume_after(paused_s);
            if let Some(cur) = self.current.as_mut() {
                cur.started_s += paused_s;
            }
            if matches!(self.sequencer.phase(), PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp) {
                self.sequencer.abort(now_s);
            }
        }
    }

    /// Picks completed.
    #[must_use]
    pub fn picks(&self) -> u32 {
        self.picks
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
            Message::Cancel(c) if c.arm == self.params.arm => {
                if let Some(cur) = self.current.as_mut().filter(|cur| cur.apple == c.apple) {
                    cur.cancelled = true;
                    self.sequencer.abort(now_s);
                }
            }
            Message::EmergencyStop(e) => self.learn_stop(now_s, e.latch()),
            Message::PlatformOdometry(o) if o.time_s.is_finite() && o.x_m.is_finite() && o.speed_mps.is_finite() => {
                self.odometry = o.clone();
            }
            Message::Heartbeat(h) if h.arm.is_none() => {
                if h.epoch < self.coordinator_epoch {
                    return; // a coordinator older than one already heard: a late heartbeat of a dead process
                }
                self.coordinator_epoch = h.epoch;
                self.last_coordinator_s = Some(now_s);
                self.watchdog_tripped = false;
                if let Some(l) = h.stop {
                    self.learn_stop(now_s, l);
                }
            }
            _ => {}
        }
    }

    fn assign(&mut self, now_s: f64, a: &Assignment) {
        let world = Vector3::from(a.apple_world_m);
        let arm = self.params.arm;
        let report = |result: &str| PickReport::refused(arm, a.apple, now_s, result);
        if !a.apple_world_m.iter().all(|v| v.is_finite() && v.abs() < MAX_ROW_COORDINATE_M) {
            self.refused_assignments += 1;
            self.outbox.push(Message::PickReport(report("assignment refused: apple position not finite or out of range")));
            return;
        }
        if a.epoch < self.coordinator_epoch {
            self.refused_assignments += 1;
            let why = format!("assignment refused: from coordinator epoch {}, older than {}", a.epoch, self.coordinator_epoch);
            self.outbox.push(Message::PickReport(report(&why)));
            return;
        }
        self.coordinator_epoch = a.epoch;
        // An assignment is the coordinator's word as much as a heartbeat: a
        // pick taken before the first heartbeat arrived is watched too, and
        // one after a partition heals is taken (refused until the next
        // heartbeat, it would count against the apple).
        self.last_coordinator_s = Some(now_s);
        self.watchdog_tripped = false;
        self.learn_stop(now_s, a.stop);
        if self.halted() {
            self.outbox.push(Message::PickReport(report("emergency stop engaged")));
            return;
        }
        if self.current.is_some() || self.sequencer.phase() != PickPhase::Idle {
            self.outbox.push(Message::PickReport(report("arm busy")));
            return;
        }
        let target = ArmPose::from_cartesian(&self.world_to_arm(&world, now_s));
        match self.sequencer.start(now_s, target) {
            Ok(()) => {
                self.retargeted_at_x_m = self.platform_x_m(now_s);
                // The agent does not weigh the fruit: the bound of the lightest (none).
                let bound_s = self.params.pick_time.bound(self.length_m, &target, 0.0).total_s;
                self.current = Some(Current {
                    apple: a.apple,
                    world_m: world,
                    started_s: now_s,
                    grasp_at_arm_m: None,
                    cancelled: false,
                    bound_s,
                    start_length_m: self.length_m,
                });
            }
            Err(e) => self.outbox.push(Message::PickReport(report(&e.to_string()))),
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
        let sensors = driver.sensors();
        self.watch_board(now_s, &sensors);
        if let Some(cur) = self.current {
            // The apple moves in the arm frame only while the platform drives.
            let x = self.platform_x_m(now_s);
            if (x - self.retargeted_at_x_m).abs() > RETARGET_STEP_M {
                self.retargeted_at_x_m = x;
                let target = ArmPose::from_cartesian(&self.world_to_arm(&cur.world_m, now_s));
                self.sequencer.retarget(target);
            }
        }
        let tip = self.controller.measured_tip();
        let halted = self.halted() || self.board_frozen_since_s.is_some();
        let out = match self.last_setpoint {
            // Frozen: the sequencer does not run, so no phase moves on and no timeout counts.
            Some(setpoint) if halted => SequencerOutput { setpoint, phase: self.sequencer.phase(), outcome: None, record: None },
            _ => self.sequencer.step(now_s, &sensors, tip.as_ref()),
        };
        self.last_setpoint = Some(out.setpoint);
        let mut cmd = self.controller.update(&out.setpoint, &sensors, dt_s);
        if halted {
            // Hold where the arm is: cables at their encoder angles, rope
            // still, pressure and gripper as they were (no vent, no drop).
            cmd.steer_motor_deg = sensors.steer_motor_deg.map(|a| if a.is_finite() { a } else { 0.0 });
            cmd.rope_speed_mps = 0.0;
            cmd.pressure_setpoint_pa = self.last_command.pressure_setpoint_pa;
            cmd.gripper_closed = self.last_command.gripper_closed;
        }
        if let Some(b) = self.params.limits.enforce(&mut cmd, &sensors, self.last_command.pressure_setpoint_pa) {
            self.limit_faults += 1;
            self.last_breach = Some(b);
        }
        driver.command(&cmd);
        self.last_command = cmd;
        self.last_period = Some((sensors, out.setpoint.pose));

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
        if now_s >= self.next_state_s {
            // Fixed rate, no drift: the next slot, not `now + period`.
            self.next_state_s = next_slot(self.next_state_s, self.params.state_period_s, now_s);
            let status = self.status(now_s, &out.setpoint.pose, &sensors);
            self.last_status = Some(status.clone());
            self.outbox.push(Message::ArmStatus(status));
        }
        if now_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = next_slot(self.next_heartbeat_s, self.params.heartbeat_period_s, now_s);
            self.heartbeat_seq += 1;
            self.outbox.push(Message::Heartbeat(Heartbeat {
                arm: Some(self.params.arm),
                seq: self.heartbeat_seq,
                time_s: now_s,
                epoch: self.params.epoch_us,
                starts: self.params.starts,
                stop: self.stop,
            }));
        }
    }

    /// A real arm's board went silent or faulted. Before the grasp the
    /// sequencer ends the pick (failed: the coordinator re-plans its apple);
    /// from the grasp on (fruit in the gripper, or released into the
    /// catcher) the pick is frozen as under an emergency stop, the arm held
    /// where it is with its grip, and goes on when the board answers again.
    fn watch_board(&mut self, now_s: f64, sensors: &vinebank_model::ArmSensors) {
        let board_fault = sensors.fault.is_some_and(|f| f.is_board());
        let past_grasp = matches!(self.sequencer.phase(), PickPhase::Detach | PickPhase::Release | PickPhase::Retract);
        if board_fault && (past_grasp || self.board_frozen_since_s.is_some()) {
            self.board_frozen_since_s.get_or_insert(now_s);
        } else if let Some(since) = self.board_frozen_since_s.take() {
            self.sequencer.resume_after(now_s - since);
        }
    }

    /// The watchdog: trips once the coordinator's heartbeats stop.
    fn watch_coordinator(&mut self, now_s: f64) {
        let Some(last) = self.last_coordinator_s else { return };
        if self.watchdog_tripped || now_s - last <= self.params.coordinator_watchdog_s {
            return;
        }
        self.watchdog_tripped = true;
        self.watchdog_trips += 1;
        // Holding an apple (detach, release): finish into the catcher. Before
        // that: abort, which retracts.
        if matches!(self.sequencer.phase(), PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp) {
            self.sequencer.abort(now_s);
        }
    }

    fn finish(&mut self, now_s: f64, outcome: PickOutcome, record: PickRecord) {
        let Some(cur) = self.current.take() else { return };
        // The platform may have moved the fruit during the pick: the bound of
        // the target where the gripper closed on it, from the same start.
        let bound_s = match cur.grasp_at_arm_m {
            Some(g) => {
                let at_grasp = ArmPose::from_cartesian(&Vector3::from(g));
                self.params.pick_time.bound(cur.start_length_m, &at_grasp, 0.0).total_s
            }
            None => cur.bound_s,
        };
        let result = match outcome {
            PickOutcome::Picked => {
                self.picks += 1;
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

    /// The full-rate state of the last period (`None` before the first
    /// step); each call numbers its frame one higher.
    pub fn state_frame(&mut self, now_s: f64) -> Option<StateFrame> {
        let (sensors, set) = self.last_period.as_ref()?;
        self.frame_seq += 1;
        let mut faults = 0;
        match sensors.fault {
            Some(vinebank_model::ArmFault::Burst { .. }) => faults |= fault_bits::BURST,
            Some(vinebank_model::ArmFault::Buckled { .. }) => faults |= fault_bits::BUCKLED,
            Some(
                vinebank_model::ArmFault::BoardSilent { .. }
                | vinebank_model::ArmFault::BoardFault { .. }
                | vinebank_model::ArmFault::BoardRefused { .. },
            ) => faults |= fault_bits::BOARD,
            None => {}
        }
        if self.halted() {
            faults |= fault_bits::ESTOP;
        }
        if self.watchdog_tripped {
            faults |= fault_bits::COORDINATOR_LOST;
        }
        if !sensors.tip_sample_fresh {
            faults |= fault_bits::TIP_STALE;
        }
        let tip = self.controller.measured_tip();
        Some(StateFrame {
            arm: self.params.arm,
            seq: self.frame_seq,
            time_s: now_s,
            phase: if self.halted() || sensors.fault.is_some() { ArmPhase::Halted } else { wire_phase(self.sequencer.phase()) },
            faults,
            target_apple: self.current_apple(),
            measured: tip.map_or([f64::NAN; 3], |t| [t.length_m, t.pitch_deg, t.rotation_deg]),
            set_point: [set.length_m, set.pitch_deg, set.rotation_deg],
            motor_deg: sensors.steer_motor_deg,
            length_motor_deg: (sensors.length_m / CENTRAL_PULLEY_RADIUS_M).to_degrees(),
            pressure_pa: sensors.pressure_pa,
        })
    }

    fn status(&self, now_s: f64, setpoint: &ArmPose, sensors: &vinebank_model::ArmSensors) -> ArmStatus {
        let tip = self.controller.measured_tip().unwrap_or(ArmPose::straight(sensors.length_m));
        let phase = if self.halted() || sensors.fault.is_some() { ArmPhase::Halted } else { wire_phase(self.sequencer.phase()) };
        ArmStatus {
            arm: self.params.arm,
            time_s: now_s,
            phase,
            apple: self.current_apple(),
            tip_arm_m: tip.to_cartesian().into(),
            length_m: sensors.length_m,
            pitch_deg: tip.pitch_deg,
            rotation_deg: tip.rotation_deg,
            setpoint: [setpoint.length_m, setpoint.pitch_deg, setpoint.rotation_deg],
            motor_deg: sensors.steer_motor_deg,
            pressure_pa: sensors.pressure_pa,
            picks: self.picks,
            fault: sensors.fault.map(|f| f.to_string()),
        }
    }
}

/// The first multiple of `period_s` after `slot_s` that lies past `now_s`.
fn next_slot(slot_s: f64, period_s: f64, now_s: f64) -> f64 {
    if period_s.is_nan() || period_s <= 0.0 {
        return now_s;
    }
    let behind = ((now_s - slot_s) / period_s).floor().max(0.0);
    slot_s + (behind + 1.0) * period_s
}

/// The wire form of a pick phase.
#[must_use]
pub fn wire_phase(p: PickPhase) -> ArmPhase {
    match p {
        PickPhase::Idle => ArmPhase::Idle,
        PickPhase::Aim => ArmPhase::Aim,
        PickPhase::Extend => ArmPhase::Extend,
        PickPhase::Grasp => ArmPhase::Grasp,
        PickPhase::Detach => ArmPhase::Detach,
        PickPhase::Release => ArmPhase::Release,
        PickPhase::Retract => ArmPhase::Retract,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_config::ArmConfig;
    use vinebank_model::ArmFault;
    use vinebank_msg::{Cancel, EmergencyStop};
    use vinebank_plant::{Fruit, Plant};

    struct PlantDriver(Plant, ArmCommand);

    impl ArmDriver for PlantDriver {
        fn sensors(&mut self) -> vinebank_model::ArmSensors {
            self.0.sensors()
        }
        fn command(&mut self, cmd: &ArmCommand) {
            self.1 = *cmd;
        }
    }

    const ARM: ArmId = ArmId(3);

    fn setup() -> (Agent, PlantDriver) {
        let c = ArmConfig::embedded_default();
        let mount = ArmMount::new([0.0, 0.45, 1.5], 90.0, 0.0, 0.0);
        let agent = Agent::new(AgentParams {
            arm: ARM,
            mount,
            controller: c.controller_params(),
            sequencer: c.sequencer_params(),
            pick_time: c.pick_time_model(),
            state_period_s: 0.02,
            heartbeat_period_s: 0.5,
            coordinator_watchdog_s: 2.0,
            limits: safety_limits(&c),
            epoch_us: 0,
            starts: 1,
        });
        let plant = Plant::new(c.plant_params(&mount), 0.3, c.operating_pressure_pa(), 9);
        (agent, PlantDriver(plant, ArmCommand::relaxed(c.operating_pressure_pa())))
    }

    /// Steps agent and plant for `seconds` from `t`, collecting messages.
    fn run(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64) -> Vec<Message> {
        let mut out = Vec::new();
        let n = (seconds / 0.001).round() as usize;
        for _ in 0..n {
            *t += 0.001;
            agent.step(*t, 0.001, d);
            let cmd = d.1;
            d.0.step(0.001, &cmd);
            out.extend(agent.drain_outbox());
        }
        out
    }

    /// As [`run`], with the coordinator's heartbeat every 0.5 s (a live
    /// coordinator: the watchdog stays quiet).
    fn run_heard(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64) -> Vec<Message> {
        let mut out = Vec::new();
        let mut left = seconds;
        while left > 0.0 {
            agent.handle(*t, &coordinator_heartbeat(*t));
            out.extend(run(agent, d, t, left.min(0.5)));
            left -= 0.5;
        }
        out
    }

    fn reports(msgs: &[Message]) -> Vec<PickReport> {
        msgs.iter().filter_map(|m| if let Message::PickReport(r) = m { Some(r.clone()) } else { None }).collect()
    }

    const APPLE_WORLD: [f64; 3] = [0.1, 1.35, 1.75];

    fn assignment(apple: u32) -> Message {
        assignment_from(apple, 1, StopLatch::NEVER)
    }

    fn assignment_from(apple: u32, epoch: u64, stop: StopLatch) -> Message {
        Message::Assignment(Assignment { arm: ARM, apple: AppleId(apple), apple_world_m: APPLE_WORLD, epoch, stop })
    }

    fn estop(engaged: bool, issued_s: f64) -> Message {
        Message::EmergencyStop(EmergencyStop { engaged, reason: "test".into(), issued_s })
    }

    #[test]
    fn an_assignment_ends_in_one_report_and_state_flows_at_its_rate() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(7));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        let msgs = run_heard(&mut agent, &mut d, &mut t, 20.0);
        let r = reports(&msgs);
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].result, PickResult::Picked, "{r:?}");
        assert_eq!(r[0].apple, AppleId(7));
        assert!(r[0].grasp_at_arm_m.is_some());
        let states = msgs.iter().filter(|m| matches!(m, Message::ArmStatus(_))).count();
        assert!((990..=1010).contains(&states), "{states} states in 20 s at 50 Hz");
        assert!(msgs.iter().any(|m| matches!(m, Message::Heartbeat(h) if h.arm == Some(ARM))));
        assert_eq!(agent.picks(), 1);
        assert_eq!(agent.phase(), PickPhase::Idle);
    }

    #[test]
    fn a_second_assignment_while_busy_is_refused_at_once() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(1));
        run(&mut agent, &mut d, &mut t, 0.5);
        agent.handle(t, &assignment(2));
        let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].apple, &r[0].result), (AppleId(2), &PickResult::Failed("arm busy".into())));
        assert_eq!(agent.current_apple(), Some(AppleId(1)));
    }

    #[test]
    fn a_cancel_retracts_and_reports_cancelled() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(1));
        run(&mut agent, &mut d, &mut t, 1.5);
        agent.handle(t, &Message::Cancel(Cancel { arm: ARM, apple: AppleId(1) }));
        let r = reports(&run(&mut agent, &mut d, &mut t, 15.0));
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].result, PickResult::Failed("cancelled".into()));
        assert_eq!(agent.phase(), PickPhase::Idle);
    }

    #[test]
    fn an_emergency_stop_holds_the_arm_and_refuses_work() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(1));
        run(&mut agent, &mut d, &mut t, 1.0);
        agent.handle(t, &estop(true, 1.0));
        let msgs = run(&mut agent, &mut d, &mut t, 0.05);
        assert_eq!(agent.last_command().rope_speed_mps, 0.0);
        assert!(msgs.iter().any(|m| matches!(m, Message::ArmStatus(s) if s.phase == ArmPhase::Halted)));
        let since = agent.status_report(t, LoopTiming::default()).estop_since_s.expect("since when");
        assert!((since - 1.0).abs() < 1e-9, "held since the period it came in: {since}");
        let length = d.0.state().length_m;
        run(&mut agent, &mut d, &mut t, 1.0);
        assert!((d.0.state().length_m - length).abs() < 0.01, "the arm kept moving under e-stop");
        agent.handle(t, &assignment(2));
        let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
        assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
        // A release issued before the stop (late, or from a skewed tool) changes nothing.
        agent.handle(t, &estop(false, 0.5));
        assert!(agent.halted(), "the stop latched");
        // The release: the pick, not holding its fruit yet, is given up (the
        // apple may have moved meanwhile) and reported; the arm works again.
        agent.handle(t, &estop(false, 3.0));
        assert!(!agent.halted());
        let r = reports(&run(&mut agent, &mut d, &mut t, 15.0));
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!((r[0].apple, r[0].result.clone()), (AppleId(1), PickResult::Failed("aborted".into())), "{r:?}");
        assert_eq!(agent.phase(), PickPhase::Idle);
    }

    #[test]
    fn a_stopped_arm_holding_its_fruit_keeps_pressure_and_grip_and_finishes_the_pick_after_release() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(7));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        while agent.phase() != PickPhase::Detach && t < 20.0 {
            run_heard(&mut agent, &mut d, &mut t, 0.01);
        }
        assert_eq!(agent.phase(), PickPhase::Detach);
        let before = *agent.last_command();
        agent.handle(t, &estop(true, 100.0));
        let (length, msgs) = (d.0.state().length_m, run_heard(&mut agent, &mut d, &mut t, 30.0));
        let held = *agent.last_command();
        assert!(held.gripper_closed && before.gripper_closed, "the gripper stays closed: no drop");
        assert_eq!(held.pressure_setpoint_pa, before.pressure_setpoint_pa, "the pressure is kept: no vent");
        assert_eq!(held.rope_speed_mps, 0.0);
        assert!((d.0.state().length_m - length).abs() < 0.01, "it held position for 30 s");
        assert!(reports(&msgs).is_empty(), "no phase timed out during the stop: {:?}", reports(&msgs));
        assert_eq!(agent.phase(), PickPhase::Detach);
        agent.handle(t, &estop(false, 101.0));
        let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].result, PickResult::Picked, "the held fruit reaches the catcher after the release");
        assert!(r[0].cycle_s < 20.0, "the stop is not counted in the cycle: {}", r[0].cycle_s);
    }

    #[test]
    fn a_process_stalled_while_holding_its_fruit_finishes_the_pick_afterwards() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(7));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        while agent.phase() != PickPhase::Detach && t < 20.0 {
            run_heard(&mut agent, &mut d, &mut t, 0.01);
        }
        assert_eq!(agent.phase(), PickPhase::Detach);
        // SIGSTOP for 5 s: neither the agent nor (in the simulation) its arm ran.
        t += 5.0;
        let msgs = run(&mut agent, &mut d, &mut t, 0.01);
        assert!(agent.watchdog_tripped(), "5 s without the coordinator");
        assert!(reports(&msgs).is_empty(), "the stall is not counted against the detach phase: {:?}", reports(&msgs));
        let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].result, PickResult::Picked, "the held fruit reaches the catcher");
        assert!(r[0].cycle_s < 20.0, "the stall is not counted in the cycle: {}", r[0].cycle_s);
    }

    #[test]
    fn an_agent_learns_a_stop_in_force_from_the_coordinator_and_never_starts_under_it() {
        // Started after the stop was engaged: it never heard the stop message itself.
        let (mut agent, mut d) = setup();
        assert_eq!(agent.stop_latch(), None);
        let report = agent.status_report(0.0, LoopTiming::default());
        assert!(report.faults.iter().any(|f| f.contains("not known")), "{report:?}");
        let engaged = StopLatch { engaged: true, issued_s: 5.0 };
        agent.handle(0.0, &assignment_from(1, 1, engaged));
        let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
        assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
        assert!(agent.halted() && agent.current_apple().is_none());
        // A coordinator heartbeat carries the latch too; an older latch does not release it.
        let mut t = 0.0;
        agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::NEVER), ..heartbeat_of_epoch(t, 1) }));
        assert!(agent.halted());
        let msgs = run(&mut agent, &mut d, &mut t, 0.6);
        let beat = msgs.into_iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h) } else { None });
        assert_eq!(beat.and_then(|h| h.stop), Some(engaged), "its own heartbeats pass the latch on");
    }

    #[test]
    fn an_assignment_from_an_older_coordinator_or_with_a_nonsense_apple_is_refused_and_counted() {
        let (mut agent, _) = setup();
        agent.handle(0.0, &Message::Heartbeat(heartbeat_of_epoch(0.0, 20)));
        agent.handle(0.0, &assignment_from(1, 19, StopLatch::NEVER));
        let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
        assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("epoch 19")), "{r:?}");
        let nan = Assignment { arm: ARM, apple: AppleId(2), apple_world_m: [f64::NAN, 1.0, 1.0], epoch: 20, stop: StopLatch::NEVER };
        agent.handle(0.0, &Message::Assignment(nan));
        let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
        assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("not finite")), "{r:?}");
        assert_eq!(agent.current_apple(), None);
        assert_eq!(agent.status_report(0.0, LoopTiming::default()).refused_assignments, 2);
        agent.handle(0.0, &assignment_from(3, 20, StopLatch::NEVER));
        assert_eq!(agent.current_apple(), Some(AppleId(3)), "the current coordinator's work is taken");
    }

    #[test]
    fn a_normal_pick_needs_no_correction_from_the_limits() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(7));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
        assert_eq!(r[0].result, PickResult::Picked);
        assert_eq!(agent.limit_faults(), 0, "{:?}", agent.status_report(t, LoopTiming::default()).faults);
    }

    #[test]
    fn messages_for_other_arms_are_ignored() {
        let (mut agent, _) = setup();
        let other = Assignment { arm: ArmId(9), apple: AppleId(1), apple_world_m: APPLE_WORLD, epoch: 1, stop: StopLatch::NEVER };
        agent.handle(0.0, &Message::Assignment(other));
        assert_eq!(agent.current_apple(), None);
        assert_eq!(agent.drain_outbox().count(), 0);
    }

    fn coordinator_heartbeat(t: f64) -> Message {
        Message::Heartbeat(heartbeat_of_epoch(t, 1))
    }

    fn heartbeat_of_epoch(t: f64, epoch: u64) -> Heartbeat {
        Heartbeat { arm: None, seq: 1, time_s: t, epoch, starts: 1, stop: Some(StopLatch::NEVER) }
    }

    #[test]
    fn the_watchdog_aborts_a_pick_and_holds_the_arm_until_heartbeats_return() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &coordinator_heartbeat(t));
        agent.handle(t, &assignment(1));
        run(&mut agent, &mut d, &mut t, 1.9);
        assert!(!agent.watchdog_tripped(), "within the watchdog time");
        let msgs = run(&mut agent, &mut d, &mut t, 15.0);
        assert!(agent.watchdog_tripped());
        let r = reports(&msgs);
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(matches!(&r[0].result, PickResult::Failed(_)), "{r:?}");
        assert_eq!(agent.phase(), PickPhase::Idle, "retracted and idle");
        assert!(d.0.state().length_m < 0.35, "held retracted: {} m", d.0.state().length_m);
        let report = agent.status_report(t, LoopTiming::default());
        assert!(report.watchdog_tripped && report.faults.iter().any(|f| f.contains("coordinator")), "{report:?}");
        assert_eq!(report.watchdog_trips, 1, "tripped once, however long it held");
        agent.handle(t, &coordinator_heartbeat(t));
        assert!(!agent.watchdog_tripped());
        assert_eq!(agent.status_report(t, LoopTiming::default()).watchdog_trips, 1, "the count stays once heartbeats return");
        agent.handle(t, &assignment(3));
        assert_eq!(agent.current_apple(), Some(AppleId(3)), "work again once the coordinator is back");
    }

    /// Runs with the board's fault `fault` laid over the plant's sensors.
    fn run_board_fault(agent: &mut Agent, d: &mut PlantDriver, t: &mut f64, seconds: f64, fault: ArmFault) -> Vec<Message> {
        struct Faulty<'a>(&'a mut PlantDriver, ArmFault);
        impl ArmDriver for Faulty<'_> {
            fn sensors(&mut self) -> vinebank_model::ArmSensors {
                vinebank_model::ArmSensors { fault: Some(self.1), ..self.0.sensors() }
            }
            fn command(&mut self, cmd: &ArmCommand) {
                self.0.command(cmd);
            }
        }
        let mut out = Vec::new();
        let n = (seconds / 0.001).round() as usize;
        for i in 0..n {
            *t += 0.001;
            if i % 500 == 0 {
                agent.handle(*t, &coordinator_heartbeat(*t));
            }
            agent.step(*t, 0.001, &mut Faulty(d, fault));
            let cmd = d.1;
            d.0.step(0.001, &cmd);
            out.extend(agent.drain_outbox());
        }
        out
    }

    #[test]
    fn a_board_fault_before_the_grasp_fails_the_pick_for_re_planning() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &coordinator_heartbeat(t));
        agent.handle(t, &assignment(1));
        run_heard(&mut agent, &mut d, &mut t, 0.5);
        assert!(matches!(agent.phase(), PickPhase::Aim | PickPhase::Extend), "{:?}", agent.phase());
        let msgs = run_board_fault(&mut agent, &mut d, &mut t, 0.2, ArmFault::BoardSilent { silent_ms: 150 });
        let r = reports(&msgs);
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("board silent")), "{r:?}");
        assert_eq!(agent.current_apple(), None);
    }

    #[test]
    fn a_board_fault_while_holding_the_fruit_freezes_the_pick_which_finishes_afterwards() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &coordinator_heartbeat(t));
        agent.handle(t, &assignment(1));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        let mut waited = 0.0;
        while agent.phase() != PickPhase::Detach {
            run_heard(&mut agent, &mut d, &mut t, 0.01);
            waited += 0.01;
            assert!(waited < 20.0, "never reached detach: {:?}", agent.phase());
        }
        let grip = d.1.gripper_closed;
        let msgs = run_board_fault(&mut agent, &mut d, &mut t, 5.0, ArmFault::BoardSilent { silent_ms: 4000 });
        assert!(reports(&msgs).is_empty(), "no report while frozen: {:?}", reports(&msgs));
        assert_eq!(agent.phase(), PickPhase::Detach, "frozen, not timed out");
        assert!(grip && d.1.gripper_closed, "the grip is kept");
        assert_eq!(d.1.rope_speed_mps, 0.0, "the rope holds");
        let msgs = run_heard(&mut agent, &mut d, &mut t, 20.0);
        let r = reports(&msgs);
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].result, PickResult::Picked, "{r:?}");
    }

    #[test]
    fn an_assignment_after_the_watchdog_tripped_is_the_coordinator_back_and_is_taken() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &coordinator_heartbeat(t));
        run(&mut agent, &mut d, &mut t, 3.0);
        assert!(agent.watchdog_tripped());
        // A healed partition: the coordinator's assignment may come before its next heartbeat.
        agent.handle(t, &assignment(2));
        assert!(!agent.watchdog_tripped(), "the coordinator was heard");
        assert_eq!(agent.current_apple(), Some(AppleId(2)));
        assert!(reports(&agent.drain_outbox().collect::<Vec<_>>()).is_empty(), "no refusal to count against the apple");
        run(&mut agent, &mut d, &mut t, 2.5);
        assert!(agent.watchdog_tripped(), "and watched again from that assignment on");
    }

    #[test]
    fn a_pick_taken_before_the_first_heartbeat_is_watched_too() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &assignment(1)); // the coordinator's first heartbeat is still on its way
        assert_eq!(agent.current_apple(), Some(AppleId(1)));
        let msgs = run(&mut agent, &mut d, &mut t, 15.0);
        assert!(agent.watchdog_tripped(), "no heartbeat ever came: the arm must hold");
        let r = reports(&msgs);
        assert!(r.len() == 1 && matches!(&r[0].result, PickResult::Failed(_)), "aborted: {r:?}");
        assert!(d.0.state().length_m < 0.35, "held retracted: {} m", d.0.state().length_m);
    }

    #[test]
    fn the_watchdog_lets_a_pick_holding_an_apple_finish() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        agent.handle(t, &coordinator_heartbeat(t));
        agent.handle(t, &assignment(7));
        let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
        d.0.place_fruit(Fruit::on_tree(target, 0.2));
        let mut msgs = Vec::new();
        // Keep the coordinator alive until the gripper holds the apple.
        while agent.phase() != PickPhase::Detach && t < 20.0 {
            agent.handle(t, &coordinator_heartbeat(t));
            msgs.extend(run(&mut agent, &mut d, &mut t, 0.01));
        }
        assert_eq!(agent.phase(), PickPhase::Detach);
        msgs.extend(run(&mut agent, &mut d, &mut t, 20.0));
        assert!(agent.watchdog_tripped());
        let r = reports(&msgs);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].result, PickResult::Picked, "the held apple reaches the catcher");
    }

    #[test]
    fn an_agent_that_never_heard_a_coordinator_does_not_trip() {
        let (mut agent, mut d) = setup();
        let mut t = 0.0;
        run(&mut agent, &mut d, &mut t, 5.0);
        assert!(!agent.watchdog_tripped());
    }
}
