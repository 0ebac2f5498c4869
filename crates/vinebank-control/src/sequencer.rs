//! The pick sequencer: idle -> aim -> extend -> grasp -> detach -> release -> retract.
//!
//! A pure state machine: `step(now_s, sensors, measured_tip)` returns the set
//! point for the arm controller and, once per pick, a typed outcome. Every
//! phase has a timeout. Misses (target not reached, grasp failed, fruit
//! dropped) retract first and report when the arm is home, so a reported arm
//! is free for the next pick; arm faults report at once and hold.

use crate::arm::ArmSetpoint;
use serde::{Deserialize, Serialize};
use vinebank_model::angles::short_way_deg;
use vinebank_model::{ArmFault, ArmPose, ArmSensors};

/// The phases of one pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PickPhase {
    /// Home, waiting for a target.
    Idle,
    /// Steering towards the target at the short home length.
    Aim,
    /// Growing to the target.
    Extend,
    /// Closing the gripper on the fruit.
    Grasp,
    /// Pulling the fruit off its stem.
    Detach,
    /// Carrying the fruit back over the catcher and letting go.
    Release,
    /// Returning home.
    Retract,
}

/// Why a pick missed (the arm is fine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "miss", rename_all = "snake_case")]
pub enum MissReason {
    /// The tip did not get close enough to the target in time.
    #[error("target not reached during {phase:?}")]
    NotReached {
        /// The phase that timed out.
        phase: PickPhase,
    },
    /// The gripper closed on nothing.
    #[error("grasp failed")]
    GraspFailed,
    /// The fruit did not come off its stem in time.
    #[error("fruit did not detach")]
    NotDetached,
    /// The fruit fell out before the catcher.
    #[error("fruit dropped before the catcher")]
    Dropped,
}

/// Why a pick ended in a fault (the arm needs attention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "fault", rename_all = "snake_case")]
pub enum PickFault {
    /// The arm reported a fault.
    #[error("arm fault: {0}")]
    Arm(ArmFault),
    /// A phase that must always finish (release, retract) timed out.
    #[error("{phase:?} timed out")]
    Timeout {
        /// The phase.
        phase: PickPhase,
    },
    /// The pick was aborted from outside (e-stop, lost coordinator).
    #[error("aborted")]
    Aborted,
}

/// How a pick ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum PickOutcome {
    /// The fruit is in the catcher.
    Picked,
    /// No fruit, arm fine.
    Missed {
        /// Why.
        reason: MissReason,
    },
    /// The arm needs attention.
    Fault {
        /// Why.
        reason: PickFault,
    },
}

/// Timing and geometry of the pick sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SequencerParams {
    /// Arm length when idle and while aiming, m.
    pub home_length_m: f64,
    /// Arm length over the catcher, m.
    pub release_length_m: f64,
    /// Operating pressure, Pa.
    pub pressure_pa: f64,
    /// Pressure while retracting with nothing held, Pa: lower pressure lets
    /// the central motor reel in faster.
    pub retract_pressure_pa: f64,
    /// Aim is done when pitch and rotation errors are below this, degrees.
    pub aim_tolerance_deg: f64,
    /// Extend is done when the tip is this close to the target, m.
    pub reach_tolerance_m: f64,
    /// How far to pull back to detach the fruit, m.
    pub detach_pull_m: f64,
    /// Length tolerance for release and retract, m.
    pub length_tolerance_m: f64,
    /// How long the gripper stays open over the catcher, s.
    pub release_open_s: f64,
    /// Timeouts per phase, s.
    pub timeouts: PhaseTimeouts,
}

/// Per-phase timeouts, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimeouts {
    /// Aim.
    pub aim_s: f64,
    /// Extend.
    pub extend_s: f64,
    /// Grasp.
    pub grasp_s: f64,
    /// Detach.
    pub detach_s: f64,
    /// Release.
    pub release_s: f64,
    /// Retract.
    pub retract_s: f64,
}

/// The sequencer refused a request.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SequencerError {
    /// A pick is already running.
    #[error("a pick is already running (phase {0:?})")]
    Busy(PickPhase),
    /// The target has a NaN or infinite field.
    #[error("the target is not finite")]
    NotFinite,
}

/// What one step produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerOutput {
    /// Set point for the arm controller.
    pub setpoint: ArmSetpoint,
    /// Phase after this step.
    pub phase: PickPhase,
    /// The pick's outcome, once, on the step it ends.
    pub outcome: Option<PickOutcome>,
}

/// The pick sequencer of one arm.
#[derive(Debug, Clone, PartialEq)]
pub struct PickSequencer {
    params: SequencerParams,
    phase: PickPhase,
    phase_started_s: f64,
    target: Option<ArmPose>,
    /// `target` in Cartesian form, kept with it (the reach test runs every step).
    target_m: [f64; 3],
    pending: Option<PickOutcome>,
    release_opened_s: Option<f64>,
    detach_from_m: f64,
}

impl PickSequencer {
    /// An idle sequencer.
    #[must_use]
    pub fn new(params: SequencerParams) -> Self {
        Self {
            params,
            phase: PickPhase::Idle,
            phase_started_s: 0.0,
            target: None,
            target_m: [0.0; 3],
            pending: None,
            release_opened_s: None,
            detach_from_m: 0.0,
        }
    }

    /// The current phase.
    #[must_use]
    pub fn phase(&self) -> PickPhase {
        self.phase
    }

    /// The current target, if picking.
    #[must_use]
    pub fn target(&self) -> Option<ArmPose> {
        self.target
    }

    /// Starts a pick of `target` (arm frame pose) at `now_s`.
    pub fn start(&mut self, now_s: f64, target: ArmPose) -> Result<(), SequencerError> {
        if self.phase != PickPhase::Idle {
            return Err(SequencerError::Busy(self.phase));
        }
        if !target.is_finite() || !now_s.is_finite() {
            return Err(SequencerError::NotFinite);
        }
        self.target = Some(target);
        self.target_m = target.to_cartesian().into();
        self.pending = None;
        self.enter(PickPhase::Aim, now_s);
        Ok(())
    }

    /// Moves the target of a running pick (the platform moves under a fixed
    /// apple). Ignored when idle or when `target` is not finite.
    pub fn retarget(&mut self, target: ArmPose) {
        if self.phase != PickPhase::Idle && self.target.is_some() && target.is_finite() {
            self.target = Some(target);
            self.target_m = target.to_cartesian().into();
        }
    }

    /// Abandons the current pick safely: retract (dropping anything held over
    /// the catcher path) and report `Fault(Aborted)` when home.
    pub fn abort(&mut self, now_s: f64) {
        if self.phase != PickPhase::Idle && self.phase != PickPhase::Retract {
            self.pending = Some(PickOutcome::Fault { reason: PickFault::Aborted });
            self.enter(PickPhase::Retract, now_s);
        }
    }

    fn enter(&mut self, phase: PickPhase, now_s: f64) {
        self.phase = phase;
        self.phase_started_s = now_s;
        self.release_opened_s = None;
    }

    fn miss(&mut self, reason: MissReason, now_s: f64) {
        self.pending = Some(PickOutcome::Missed { reason });
        self.enter(PickPhase::Retract, now_s);
    }

    fn timeout_s(&self, phase: PickPhase) -> f64 {
        let t = &self.params.timeouts;
        match phase {
            PickPhase::Idle => f64::INFINITY,
            PickPhase::Aim => t.aim_s,
            PickPhase::Extend => t.extend_s,
            PickPhase::Grasp => t.grasp_s,
            PickPhase::Detach => t.detach_s,
            PickPhase::Release => t.release_s,
            PickPhase::Retract => t.retract_s,
        }
    }

    fn home(&self) -> ArmPose {
        ArmPose::straight(self.params.home_length_m)
    }

    /// One step at time `now_s` with the arm's sensors and the measured tip pose.
    pub fn step(&mut self, now_s: f64, sensors: &ArmSensors, measured_tip: Option<&ArmPose>) -> SequencerOutput {
        let p = self.params;
        let mut outcome = None;
        if let Some(fault) = sensors.fault
            && self.phase != PickPhase::Idle
        {
            self.target = None;
            self.pending = None;
            self.enter(PickPhase::Idle, now_s);
            outcome = Some(PickOutcome::Fault { reason: PickFault::Arm(fault) });
        }
        let elapsed = now_s - self.phase_started_s;
        let timed_out = elapsed > self.timeout_s(self.phase);
        let target = self.target.unwrap_or_else(|| self.home());
        let aim_pose = ArmPose { length_m: p.home_length_m, ..target };

        match self.phase {
            PickPhase::Idle => {}
            PickPhase::Aim => {
                let aimed = measured_tip.is_some_and(|m| {
                    (m.pitch_deg - target.pitch_deg).abs() <= p.aim_tolerance_deg
                        && (target.pitch_deg < 1.0 || short_way_deg(m.rotation_deg, target.rotation_deg).abs() <= p.aim_tolerance_deg)
                });
                if aimed {
                    self.enter(PickPhase::Extend, now_s);
                } else if timed_out {
                    self.miss(MissReason::NotReached { phase: PickPhase::Aim }, now_s);
                }
            }
            PickPhase::Extend => {
                let goal = nalgebra::Vector3::from(self.target_m);
                let reached = measured_tip.is_some_and(|m| (m.to_cartesian() - goal).norm() <= p.reach_tolerance_m);
                if reached {
                    self.enter(PickPhase::Grasp, now_s);
                } else if timed_out {
                    self.miss(MissReason::NotReached { phase: PickPhase::Extend }, now_s);
                }
            }
            PickPhase::Grasp => {
                if sensors.gripper_holding {
                    self.detach_from_m = sensors.length_m;
                    self.enter(PickPhase::Detach, now_s);
                } else if timed_out {
                    self.miss(MissReason::GraspFailed, now_s);
                }
            }
            PickPhase::Detach => {
                if !sensors.gripper_holding {
                    self.miss(MissReason::Dropped, now_s);
                } else if sensors.length_m <= self.detach_from_m - p.detach_pull_m + p.length_tolerance_m {
                    self.enter(PickPhase::Release, now_s);
                } else if timed_out {
                    self.miss(MissReason::NotDetached, now_s);
                }
            }
            PickPhase::Release => {
                let over_catcher = (sensors.length_m - p.release_length_m).abs() <= p.length_tolerance_m;
                match self.release_opened_s {
                    None if !sensors.gripper_holding => self.miss(MissReason::Dropped, now_s),
                    None if over_catcher => self.release_opened_s = Some(now_s),
                    Some(opened) if now_s - opened >= p.release_open_s => {
                        self.pending = Some(PickOutcome::Picked);
                        self.enter(PickPhase::Retract, now_s);
                    }
                    _ if timed_out => {
                        self.pending = Some(PickOutcome::Fault { reason: PickFault::Timeout { phase: PickPhase::Release } });
                        self.enter(PickPhase::Retract, now_s);
                    }
                    _ => {}
                }
            }
            PickPhase::Retract => {
                let home = (sensors.length_m - p.home_length_m).abs() <= p.length_tolerance_m
                    && measured_tip.is_none_or(|m| m.pitch_deg <= p.aim_tolerance_deg * 2.0);
                if home {
                    outcome = self.pending.take().or(Some(PickOutcome::Fault { reason: PickFault::Aborted }));
                    self.target = None;
                    self.enter(PickPhase::Idle, now_s);
                } else if timed_out {
                    outcome = Some(PickOutcome::Fault { reason: PickFault::Timeout { phase: PickPhase::Retract } });
                    self.pending = None;
                    self.target = None;
                    self.enter(PickPhase::Idle, now_s);
                }
            }
        }

        let detach_pose = ArmPose { length_m: (self.detach_from_m - p.detach_pull_m).max(p.release_length_m), ..target };
        let (pose, gripper_closed) = match self.phase {
            PickPhase::Idle | PickPhase::Retract => (self.home(), false),
            PickPhase::Aim => (aim_pose, false),
            PickPhase::Extend => (target, false),
            PickPhase::Grasp => (target, true),
            PickPhase::Detach => (detach_pose, true),
            PickPhase::Release => (ArmPose::straight(p.release_length_m), self.release_opened_s.is_none()),
        };
        let pressure_pa = match self.phase {
            PickPhase::Retract | PickPhase::Idle if !sensors.gripper_holding => p.retract_pressure_pa,
            _ => p.pressure_pa,
        };
        SequencerOutput { setpoint: ArmSetpoint { pose, pressure_pa, gripper_closed }, phase: self.phase, outcome }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn params() -> SequencerParams {
        SequencerParams {
            home_length_m: 0.3,
            release_length_m: 0.3,
            pressure_pa: 55_000.0,
            retract_pressure_pa: 40_000.0,
            aim_tolerance_deg: 3.0,
            reach_tolerance_m: 0.02,
            detach_pull_m: 0.08,
            length_tolerance_m: 0.01,
            release_open_s: 0.2,
            timeouts: PhaseTimeouts { aim_s: 2.0, extend_s: 5.0, grasp_s: 0.5, detach_s: 2.0, release_s: 6.0, retract_s: 6.0 },
        }
    }

    fn sensors(length_m: f64, holding: bool) -> ArmSensors {
        ArmSensors {
            tip_position_m: Some(Vector3::new(length_m, 0.0, 0.0)),
            tip_sample_fresh: true,
            steer_motor_deg: [0.0; 3],
            length_m,
            pressure_pa: 55_000.0,
            gripper_holding: holding,
            fault: None,
        }
    }

    const TARGET: ArmPose = ArmPose { length_m: 1.0, pitch_deg: 20.0, rotation_deg: 90.0 };

    /// Drives the sequencer through a scripted arm that does what it is told at once.
    fn scripted(grasp_ok: bool) -> (Vec<PickPhase>, Option<PickOutcome>) {
        let mut s = PickSequencer::new(params());
        s.start(0.0, TARGET).unwrap();
        let mut phases = vec![s.phase()];
        let mut now = 0.0;
        let mut holding = false;
        let mut out = s.step(now, &sensors(0.3, false), None);
        for _ in 0..10_000 {
            now += 0.01;
            if out.setpoint.gripper_closed && grasp_ok {
                holding = true;
            }
            if !out.setpoint.gripper_closed {
                holding = false;
            }
            let sp = out.setpoint.pose;
            let tip = ArmPose { length_m: sp.length_m, ..sp };
            let sens = ArmSensors { tip_position_m: Some(tip.to_cartesian()), ..sensors(sp.length_m, holding) };
            out = s.step(now, &sens, Some(&tip));
            if phases.last() != Some(&out.phase) {
                phases.push(out.phase);
            }
            if out.outcome.is_some() {
                return (phases, out.outcome);
            }
        }
        (phases, None)
    }

    #[test]
    fn a_good_pick_walks_every_phase_and_reports_picked() {
        let (phases, outcome) = scripted(true);
        use PickPhase::*;
        assert_eq!(phases, vec![Aim, Extend, Grasp, Detach, Release, Retract, Idle]);
        assert_eq!(outcome, Some(PickOutcome::Picked));
    }

    #[test]
    fn a_failed_grasp_retracts_and_reports_a_miss() {
        let (phases, outcome) = scripted(false);
        use PickPhase::*;
        assert_eq!(phases, vec![Aim, Extend, Grasp, Retract, Idle]);
        assert_eq!(outcome, Some(PickOutcome::Missed { reason: MissReason::GraspFailed }));
    }

    #[test]
    fn aim_times_out_into_not_reached() {
        let mut s = PickSequencer::new(params());
        s.start(0.0, TARGET).unwrap();
        let straight = ArmPose::straight(0.3);
        let mut now = 0.0;
        let mut outcome = None;
        while now < 20.0 && outcome.is_none() {
            now += 0.01;
            outcome = s.step(now, &sensors(0.3, false), Some(&straight)).outcome;
        }
        assert_eq!(outcome, Some(PickOutcome::Missed { reason: MissReason::NotReached { phase: PickPhase::Aim } }));
        assert!(now > 2.0, "reported before the aim timeout");
    }

    #[test]
    fn an_arm_fault_ends_the_pick_at_once() {
        let mut s = PickSequencer::new(params());
        s.start(0.0, TARGET).unwrap();
        let fault = ArmFault::Burst { pressure_pa: 2e5, limit_pa: 1.24e5 };
        let out = s.step(0.1, &ArmSensors { fault: Some(fault), ..sensors(0.3, false) }, None);
        assert_eq!(out.outcome, Some(PickOutcome::Fault { reason: PickFault::Arm(fault) }));
        assert_eq!(out.phase, PickPhase::Idle);
    }

    #[test]
    fn busy_and_bad_targets_are_refused() {
        let mut s = PickSequencer::new(params());
        assert_eq!(s.start(0.0, ArmPose { length_m: f64::NAN, ..TARGET }), Err(SequencerError::NotFinite));
        s.start(0.0, TARGET).unwrap();
        assert_eq!(s.start(0.0, TARGET), Err(SequencerError::Busy(PickPhase::Aim)));
    }

    #[test]
    fn abort_retracts_then_reports() {
        let mut s = PickSequencer::new(params());
        s.start(0.0, TARGET).unwrap();
        s.abort(0.5);
        assert_eq!(s.phase(), PickPhase::Retract);
        let out = s.step(0.6, &sensors(0.3, false), Some(&ArmPose::straight(0.3)));
        assert_eq!(out.outcome, Some(PickOutcome::Fault { reason: PickFault::Aborted }));
    }
}
