//! The pick sequencer: idle -> aim -> extend -> grasp -> detach -> release -> retract.
//!
//! A pure state machine: `step(now_s, sensors, measured_tip)` returns the set
//! point for the arm controller and, once per pick, a typed outcome. Every
//! phase has a timeout. Misses (target not reached, grasp failed, fruit
//! dropped) retract first and report when the arm is home, so a reported arm
//! is free for the next pick; arm faults report at once and hold.

use crate::arm::ArmSetpoint;
use crate::tuning::{RELEASE_TIP_TOLERANCE_M, STRAIGHTEN_WITHIN_M};
use serde::{Deserialize, Serialize};
pub use vinebank_model::LoadedPressure;
use vinebank_model::{ArmFault, ArmPose, ArmSensors, ReleasePlan, ReleasePlanner};

mod measured;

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
    /// Pressure while aiming, growing and grasping, and at rest, Pa: the
    /// highest the operating limit allows grows fastest and sags least.
    pub pressure_pa: f64,
    /// Lowest pressure while retracting with nothing held, Pa: lower pressure
    /// lets the central motor reel in faster.
    pub retract_pressure_pa: f64,
    /// How the pressure follows payload and length while a fruit is carried.
    pub loaded: LoadedPressure,
    /// The arm is aimed when its tip direction is within this angle of the
    /// target's, degrees; only then does it grow past `grow_before_aimed_m`.
    pub aim_tolerance_deg: f64,
    /// Growing starts once the aim error is below this, degrees: steering
    /// finishes while the arm grows (0 or `aim_tolerance_deg`: aim first).
    pub steer_while_growing_deg: f64,
    /// How far past the home length the arm may grow before it is aimed, m
    /// (short of the canopy, so it never grows into the fruit wall the wrong way).
    pub grow_before_aimed_m: f64,
    /// Grasp attempts per pick (1: a failed grasp is a miss at once).
    pub max_grasp_attempts: u32,
    /// How long the gripper opens between two grasp attempts, s.
    pub regrasp_open_s: f64,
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

/// A number of seconds for each phase of a pick (Idle has none): the
/// sequencer's timeouts, and the time a pick spent in each phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseSeconds {
    /// Aim: steering before growing.
    pub aim_s: f64,
    /// Extend: growing (and any steering that goes on meanwhile).
    pub extend_s: f64,
    /// Grasp: closing the gripper (every attempt).
    pub grasp_s: f64,
    /// Detach: pulling the fruit off.
    pub detach_s: f64,
    /// Release: reeling to the catcher and letting go.
    pub release_s: f64,
    /// Retract: going home.
    pub retract_s: f64,
}

/// Per-phase timeouts, s.
pub type PhaseTimeouts = PhaseSeconds;

/// Time spent in each phase of one pick, s. The phases partition the pick:
/// their sum is the time from the start to the outcome.
pub type PhaseDurations = PhaseSeconds;

impl PhaseSeconds {
    /// The sum over the phases, s.
    #[must_use]
    pub fn total_s(&self) -> f64 {
        self.to_array().iter().sum()
    }

    /// In wire order: aim, extend, grasp, detach, release, retract.
    #[must_use]
    pub fn to_array(&self) -> [f64; 6] {
        [self.aim_s, self.extend_s, self.grasp_s, self.detach_s, self.release_s, self.retract_s]
    }

    /// The seconds of `phase` (`None` for Idle).
    #[must_use]
    pub fn get(&self, phase: PickPhase) -> Option<f64> {
        let mut copy = *self;
        copy.slot(phase).map(|s| *s)
    }

    fn slot(&mut self, phase: PickPhase) -> Option<&mut f64> {
        match phase {
            PickPhase::Idle => None,
            PickPhase::Aim => Some(&mut self.aim_s),
            PickPhase::Extend => Some(&mut self.extend_s),
            PickPhase::Grasp => Some(&mut self.grasp_s),
            PickPhase::Detach => Some(&mut self.detach_s),
            PickPhase::Release => Some(&mut self.release_s),
            PickPhase::Retract => Some(&mut self.retract_s),
        }
    }

    fn add(&mut self, phase: PickPhase, seconds: f64) {
        if let Some(slot) = self.slot(phase) {
            *slot += seconds.max(0.0);
        }
    }
}

/// How a finished pick went: what the sequencer measured of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickRecord {
    /// Time per phase.
    pub phases: PhaseDurations,
    /// Grasp attempts made (0 when the arm never reached the fruit).
    pub grasp_attempts: u32,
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
    /// What the pick measured, on the same step as `outcome`.
    pub record: Option<PickRecord>,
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
    phases: PhaseDurations,
    grasp_attempts: u32,
    regrasp_until_s: Option<f64>,
    attempt_started_s: f64,
    /// The length measured at the last step, m.
    length_m: f64,
    /// The length at which the current retreat (detach, release or retract) began, m.
    retreat_from_m: f64,
    /// The bank's catching belts as this arm sees them, and its speed laws
    /// (to choose the quickest release): `None`, the catcher under the collar.
    catch: Option<ReleasePlanner>,
    /// This pick's release over the belts, chosen when the fruit was taken.
    release: Option<ReleasePlan>,
    /// The arm has backed out along the line as far as `release` says and
    /// now moves to its release pose.
    off_line: bool,
    /// The pick's outcome is out already (the fruit was let go over a belt
    /// and the arm is free from there): going home reports nothing more.
    reported: bool,
    /// The measured tip's Cartesian form and aim error for the last pose
    /// seen (the tracker's pose repeats for several steps).
    measured: measured::MeasuredTip,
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
            phases: PhaseDurations::default(),
            grasp_attempts: 0,
            regrasp_until_s: None,
            attempt_started_s: 0.0,
            length_m: params.home_length_m,
            retreat_from_m: params.home_length_m,
            catch: None,
            release: None,
            off_line: false,
            reported: false,
            measured: measured::MeasuredTip::default(),
        }
    }

    /// The same sequencer letting go of each fruit over the bank's
    /// catching belts (the quickest pose within the largest drop, by the
    /// planner's speed laws) instead of reeling it back to the collar; the
    /// pick is reported once the gripper has opened, and the next may
    /// start from there.
    #[must_use]
    pub fn with_catcher(mut self, planner: ReleasePlanner) -> Self {
        self.catch = Some(planner);
        self
    }

    /// True when a new pick may start: idle, or going home after a pick
    /// that is reported already.
    #[must_use]
    pub fn can_start(&self) -> bool {
        self.phase == PickPhase::Idle || (self.phase == PickPhase::Retract && self.reported && self.pending.is_none())
    }

    /// The release chosen for the fruit held now, if over the belts.
    #[must_use]
    pub fn release_plan(&self) -> Option<ReleasePlan> {
        self.release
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
        if !self.can_start() {
            return Err(SequencerError::Busy(self.phase));
        }
        if !target.is_finite() || !now_s.is_finite() {
            return Err(SequencerError::NotFinite);
        }
        self.target = Some(target);
        self.target_m = target.to_cartesian().into();
        self.pending = None;
        self.phases = PhaseDurations::default();
        self.grasp_attempts = 0;
        self.release = None;
        self.off_line = false;
        self.reported = false;
        self.phase = PickPhase::Idle;
        self.enter(PickPhase::Aim, now_s);
        Ok(())
    }

    /// Moves the target of a running pick (the platform moves under a fixed
    /// apple). Ignored when idle, when `target` is not finite, and once the
    /// gripper holds the fruit (Detach on): the fruit then leaves the tree
    /// with the arm, which backs out along the line it came in on however
    /// far the platform drives meanwhile.
    pub fn retarget(&mut self, target: ArmPose) {
        let on_the_tree = matches!(self.phase, PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp);
        if on_the_tree && self.target.is_some() && target.is_finite() {
            self.target = Some(target);
            self.target_m = target.to_cartesian().into();
        }
    }

    /// Abandons the current pick safely: retract (dropping anything held over
    /// the catcher path) and report `Fault(Aborted)` when home.
    pub fn abort(&mut self, now_s: f64) {
        if self.phase != PickPhase::Idle && self.phase != PickPhase::Retract {
            self.release = None;
            self.pending = Some(PickOutcome::Fault { reason: PickFault::Aborted });
            self.enter(PickPhase::Retract, now_s);
        }
    }

    /// Takes up again after standing still for `paused_s` (an emergency
    /// stop froze it): every phase clock moves on by the pause, so no
    /// timeout counts it and the phase times leave it out.
    pub fn resume_after(&mut self, paused_s: f64) {
        if !paused_s.is_finite() || paused_s <= 0.0 {
            return;
        }
        self.phase_started_s += paused_s;
        self.attempt_started_s += paused_s;
        if let Some(t) = self.release_opened_s.as_mut() {
            *t += paused_s;
        }
        if let Some(t) = self.regrasp_until_s.as_mut() {
            *t += paused_s;
        }
    }

    fn enter(&mut self, phase: PickPhase, now_s: f64) {
        if !self.reported {
            self.phases.add(self.phase, now_s - self.phase_started_s);
        }
        self.phase = phase;
        self.phase_started_s = now_s;
        self.release_opened_s = None;
        self.regrasp_until_s = None;
        if phase == PickPhase::Grasp {
            self.grasp_attempts += 1;
            self.attempt_started_s = now_s;
        }
        if matches!(phase, PickPhase::Detach | PickPhase::Release | PickPhase::Retract) {
            self.retreat_from_m = self.length_m;
        }
    }

    /// What the pick so far measured.
    fn record(&self) -> PickRecord {
        PickRecord { phases: self.phases, grasp_attempts: self.grasp_attempts }
    }

    fn miss(&mut self, reason: MissReason, now_s: f64) {
        self.pending = Some(PickOutcome::Missed { reason });
        self.enter(PickPhase::Retract, now_s);
    }

    fn timeout_s(&self, phase: PickPhase) -> f64 {
        self.params.timeouts.get(phase).unwrap_or(f64::INFINITY)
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
        // Only aiming and growing look at the aim (an arm at rest computes nothing).
        let aim_error_deg = measured_tip
            .filter(|_| matches!(self.phase, PickPhase::Aim | PickPhase::Extend))
            .map(|m| self.measured.aim_error_deg(m, &self.target_m));
        if sensors.length_m.is_finite() {
            self.length_m = sensors.length_m;
        }
        let elapsed = now_s - self.phase_started_s;
        // A pick with grasp retries may spend several grasp timeouts in Grasp.
        let timed_out = self.phase != PickPhase::Grasp && elapsed > self.timeout_s(self.phase);
        let target = self.target.unwrap_or_else(|| self.home());
        let aim_pose = ArmPose { length_m: p.home_length_m, ..target };

        match self.phase {
            PickPhase::Idle => {}
            PickPhase::Aim => {
                let start_growing = p.steer_while_growing_deg.max(p.aim_tolerance_deg);
                if aim_error_deg.is_some_and(|e| e <= start_growing) {
                    self.enter(PickPhase::Extend, now_s);
                } else if timed_out {
                    self.miss(MissReason::NotReached { phase: PickPhase::Aim }, now_s);
                }
            }
            PickPhase::Extend => {
                let goal = nalgebra::Vector3::from(self.target_m);
                let reached = measured_tip.is_some_and(|m| (self.measured.cartesian_m(m) - goal).norm() <= p.reach_tolerance_m);
                if reached {
                    self.enter(PickPhase::Grasp, now_s);
                } else if timed_out {
                    self.miss(MissReason::NotReached { phase: PickPhase::Extend }, now_s);
                }
            }
            PickPhase::Grasp => {
                // Each attempt has its own timeout; the reopening between
                // attempts counts as Grasp too.
                let attempt_timed_out = now_s - self.attempt_started_s > self.timeout_s(PickPhase::Grasp);
                if let Some(until) = self.regrasp_until_s {
                    if now_s >= until {
                        self.regrasp_until_s = None;
                        self.attempt_started_s = now_s;
                        self.grasp_attempts += 1;
                    }
                } else if sensors.gripper_holding {
                    self.detach_from_m = sensors.length_m;
                    // The release is planned from the end of the pull that breaks the stem.
                    self.release = self.catch.as_ref().and_then(|planner| {
                        let held = ArmPose { length_m: sensors.length_m - p.detach_pull_m, ..target };
                        planner.plan_with(&held, &planner.speeds, p.loaded.payload_kg)
                    });
                    self.enter(PickPhase::Detach, now_s);
                } else if attempt_timed_out && self.grasp_attempts < p.max_grasp_attempts {
                    self.regrasp_until_s = Some(now_s + p.regrasp_open_s);
                } else if attempt_timed_out {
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
                if let Some(plan) = &self.release
                    && sensors.length_m <= plan.on_line.length_m + p.length_tolerance_m
                {
                    self.off_line = true;
                }
                let over_catcher = match (&self.release, &self.catch) {
                    // Off the line, and the tip (as measured) safely over a
                    // belt, or settled at the release pose.
                    (Some(plan), Some(planner)) => {
                        let at_length = (sensors.length_m - plan.release.length_m).abs() <= p.length_tolerance_m;
                        let tip = measured_tip.map(|m| self.measured.cartesian_m(m));
                        // On its way there, once safely over the padding (no
                        // need to settle at the pose); or settled at the pose.
                        let on_the_way = tip.is_some_and(|t| planner.safe_to_release_at(&t));
                        let tip_there = tip.is_none_or(|t| {
                            planner.may_release_at(&t) || (t - plan.release.to_cartesian()).norm() <= RELEASE_TIP_TOLERANCE_M
                        });
                        self.off_line && (on_the_way || (at_length && tip_there))
                    }
                    _ => (sensors.length_m - p.release_length_m).abs() <= p.length_tolerance_m,
                };
                match self.release_opened_s {
                    None if !sensors.gripper_holding => self.miss(MissReason::Dropped, now_s),
                    None if over_catcher => self.release_opened_s = Some(now_s),
                    Some(opened) if now_s - opened >= p.release_open_s && self.release.is_some() => {
                        // The fruit is on the belt: the pick is over, and the arm
                        // free from where it is.
                        self.enter(PickPhase::Retract, now_s);
                        outcome = Some(PickOutcome::Picked);
                        self.reported = true;
                        // Home, if no next pick comes first, from the release pose.
                        if let Some(plan) = self.release {
                            self.target = Some(plan.release);
                            self.target_m = plan.release.to_cartesian().into();
                        }
                    }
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
                // Home is a length: the arm may still be straightening (a
                // short arm sweeps nothing), and the next pick's aim starts
                // from wherever the steering is.
                let home = (sensors.length_m - p.home_length_m).abs() <= p.length_tolerance_m;
                if home && self.reported {
                    self.target = None;
                    self.enter(PickPhase::Idle, now_s);
                } else if home {
                    outcome = self.pending.take().or(Some(PickOutcome::Fault { reason: PickFault::Aborted }));
                    self.target = None;
                    self.enter(PickPhase::Idle, now_s);
                } else if timed_out && self.reported {
                    // Reported already; a slow way home is the next pick's
                    // business (it starts from wherever the arm is).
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

        // Until aimed, grow no further than is safe short of the canopy.
        let aimed = aim_error_deg.is_some_and(|e| e <= p.aim_tolerance_deg);
        let extend_pose =
            if aimed { target } else { ArmPose { length_m: target.length_m.min(p.home_length_m + p.grow_before_aimed_m), ..target } };
        let regrasping = self.regrasp_until_s.is_some();
        // Back out along the way in: the pitch unwinds with the length, so a
        // long arm never sweeps sideways through the canopy or a neighbour.
        let retreat = |to_m: f64| {
            // Along the approach line until the last few centimetres, then straighten.
            let f = ((sensors.length_m - to_m) / STRAIGHTEN_WITHIN_M).clamp(0.0, 1.0);
            let f = if f.is_finite() && self.retreat_from_m > to_m + STRAIGHTEN_WITHIN_M { f } else { 0.0 };
            ArmPose { length_m: to_m, pitch_deg: target.pitch_deg * f, rotation_deg: target.rotation_deg }
        };
        let (pose, gripper_closed) = match self.phase {
            PickPhase::Idle => (self.home(), false),
            PickPhase::Retract => (retreat(p.home_length_m), false),
            PickPhase::Aim => (aim_pose, false),
            PickPhase::Extend => (extend_pose, false),
            PickPhase::Grasp => (target, !regrasping),
            // The pull that breaks the stem runs on into the reel-in (no stop
            // at the pull's length); Detach ends when pulled far enough.
            // Over the belts: back out along the line, then lower.
            PickPhase::Detach => match &self.release {
                Some(plan) => (plan.on_line, true),
                None => (retreat(p.release_length_m), true),
            },
            PickPhase::Release => match &self.release {
                Some(plan) if self.off_line => (plan.release, self.release_opened_s.is_none()),
                Some(plan) => (plan.on_line, true),
                None => (retreat(p.release_length_m), self.release_opened_s.is_none()),
            },
        };
        let carrying = sensors.gripper_holding && matches!(self.phase, PickPhase::Detach | PickPhase::Release);
        let pressure_pa = if carrying {
            p.loaded.at_length_pa(sensors.length_m)
        } else {
            match self.phase {
                // Empty and far out: reel in at the lowest pressure; near home
                // pressurise again, so the next pick can grow at once.
                PickPhase::Retract | PickPhase::Release if sensors.length_m > p.home_length_m + 0.05 => p.retract_pressure_pa,
                _ => p.pressure_pa,
            }
        };
        let record = outcome.map(|_| self.record());
        SequencerOutput { setpoint: ArmSetpoint { pose, pressure_pa, gripper_closed }, phase: self.phase, outcome, record }
    }
}

#[cfg(test)]
mod tests;
