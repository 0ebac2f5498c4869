//! What the agent tells: its state at a fixed rate, its heartbeats, the
//! full-rate state frame for same-host readers, and the status report.

use super::Agent;
use crate::tuning::CENTRAL_PULLEY_RADIUS_M;
use vinebank_control::PickPhase;
use vinebank_model::{ArmPose, ArmSensors};
use vinebank_msg::{ArmPhase, ArmStatus, ArmStatusReport, Heartbeat, LoopTiming, Message, StateFrame, fault_bits};

/// When the agent next tells, and what it told last.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Telemetry {
    pub(super) next_state_s: f64,
    pub(super) next_heartbeat_s: f64,
    pub(super) heartbeat_seq: u64,
    /// The stops in force changed since the last heartbeat: the next
    /// period sends one at once (the operator's tool waits for it).
    pub(super) stop_news: bool,
    pub(super) last_status: Option<ArmStatus>,
    /// What the last period read and aimed at, for the state frame.
    pub(super) last_period: Option<(ArmSensors, ArmPose)>,
    pub(super) frame_seq: u64,
}

impl Agent {
    /// What the agent is doing, for a status query; `timing` is the runner's.
    #[must_use]
    pub fn status_report(&self, now_s: f64, timing: LoopTiming) -> ArmStatusReport {
        let s = self.telemetry.last_status.as_ref();
        let mut faults = Vec::new();
        if let Some(f) = s.and_then(|s| s.fault.clone()) {
            faults.push(f);
        }
        match &self.halt.stop {
            Some(b) if b.engaged() => faults.push("emergency stop engaged".to_owned()),
            None => faults.push("emergency stop state not known yet: holding, taking no work".to_owned()),
            Some(_) => {}
        }
        if let Some(why) = &self.counts.last_ignored_stop {
            faults.push(format!("{} stop commands ignored, last: {why}", self.counts.ignored_stops));
        }
        if let Some(b) = &self.counts.last_breach {
            faults.push(format!("{} commands corrected by the limits, last: {b}", self.counts.limit_faults));
        }
        if self.watch.tripped {
            faults.push("no coordinator heartbeat: holding retracted".to_owned());
        }
        if let Some(age) = self.odometry_stale_s(now_s) {
            faults.push(format!("odometry {age:.1} s old: taking no work, a pick without its fruit aborted"));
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
            picks: self.counts.picks,
            faults,
            watchdog_tripped: self.watch.tripped,
            watchdog_trips: self.watch.trips,
            estop_since_s: self.halt.stopped_at_s,
            timing,
            stop: self.stop_latch().cloned(),
            limit_faults: self.counts.limit_faults,
            refused_assignments: self.counts.refused_assignments,
            refused_odometry: self.counts.refused_odometry,
            starts: self.params.starts,
            epoch_us: self.params.epoch_us,
            wire_version: vinebank_msg::WIRE_VERSION,
            malformed_messages: 0,
            foreign_versions: std::collections::BTreeMap::new(),
            pid: 0,
            coordinator_epoch_us: self.watch.coordinator_epoch,
            driver: None,
        }
    }

    /// The full-rate state of the last period (`None` before the first
    /// step); each call numbers its frame one higher.
    pub fn state_frame(&mut self, now_s: f64) -> Option<StateFrame> {
        let (sensors, set) = self.telemetry.last_period.as_ref()?;
        self.telemetry.frame_seq += 1;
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
        if self.watch.tripped {
            faults |= fault_bits::COORDINATOR_LOST;
        }
        if !sensors.tip_sample_fresh {
            faults |= fault_bits::TIP_STALE;
        }
        let tip = self.controller.measured_tip();
        Some(StateFrame {
            arm: self.params.arm,
            seq: self.telemetry.frame_seq,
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

    pub(super) fn status(&self, now_s: f64, setpoint: &ArmPose, sensors: &vinebank_model::ArmSensors) -> ArmStatus {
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
            picks: self.counts.picks,
            fault: sensors.fault.map(|f| f.to_string()),
        }
    }

    /// Queues the state (at its fixed rate) and the heartbeat (at its
    /// period) when their slots have come.
    pub(super) fn publish(&mut self, now_s: f64, setpoint: &ArmPose, sensors: &ArmSensors) {
        if now_s >= self.telemetry.next_state_s {
            // Fixed rate, no drift: the next slot, not `now + period`.
            self.telemetry.next_state_s = next_slot(self.telemetry.next_state_s, self.params.state_period_s, now_s);
            let status = self.status(now_s, setpoint, sensors);
            self.telemetry.last_status = Some(status.clone());
            self.outbox.push(Message::ArmStatus(status));
        }
        if now_s >= self.telemetry.next_heartbeat_s || self.telemetry.stop_news {
            if now_s >= self.telemetry.next_heartbeat_s {
                self.telemetry.next_heartbeat_s = next_slot(self.telemetry.next_heartbeat_s, self.params.heartbeat_period_s, now_s);
            }
            self.telemetry.stop_news = false;
            self.telemetry.heartbeat_seq += 1;
            self.outbox.push(Message::Heartbeat(Heartbeat {
                arm: Some(self.params.arm),
                seq: self.telemetry.heartbeat_seq,
                time_s: now_s,
                epoch: self.params.epoch_us,
                starts: self.params.starts,
                stop: self.stop_latch().cloned(),
                assignments_sent: 0,
            }));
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
