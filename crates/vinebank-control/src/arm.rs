//! Length and steering controllers behind one `update`, for one arm.
//!
//! Rules this module pins (each has a test):
//! * no NaN or infinite value ever leaves [`ArmController::update`]: bad set
//!   points are ignored, bad measurements skip feedback, a bad `dt` holds;
//! * commands stay inside the configured ranges (pressure never above the
//!   operating limit);
//! * on an arm fault the command releases the cables and stops the rope.
//!
//! Steering feedback runs when a fresh tip sample arrives (the tracker is
//! slower than the control loop), with `dt` the time since the previous one.

use crate::length::LengthController;
use crate::pid::PidGains;
use crate::steering::{SteeringController, SteeringParams};
use crate::tuning::FEEDFORWARD_STEP_M;
use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};
use vinebank_model::{ArmCommand, ArmPose, ArmSensors, SagModel};

/// Gravity-aware feedforward beside the paper's model: the steering
/// feedforward aims the collar where the shared sag model says the tip
/// will hang on the target, instead of at the target itself, so the
/// integrators need not work the sag off (the paper's open problem).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityFeedforward {
    /// How the arm sags (the same model as the plant and the planner).
    pub sag: SagModel,
    /// Tip mass without fruit (mount and gripper), kg.
    pub tip_mass_kg: f64,
    /// Gravity in this arm's frame.
    pub gravity_arm: Unit<Vector3<f64>>,
}

impl GravityFeedforward {
    /// The collar pose (pitch, rotation, degrees) that puts the tip on `target`
    /// at `pressure_pa`.
    #[must_use]
    pub fn collar_pose(&self, target: &ArmPose, pressure_pa: f64) -> (f64, f64) {
        let tip = target.to_cartesian();
        let Some(dir) = tip.try_normalize(1e-12) else { return (target.pitch_deg, target.rotation_deg) };
        let collar = self.sag.collar_direction_for(&dir, target.length_m, pressure_pa, self.tip_mass_kg, &self.gravity_arm);
        let pose = ArmPose::from_cartesian(&(collar * target.length_m));
        if pose.is_finite() { (pose.pitch_deg, pose.rotation_deg) } else { (target.pitch_deg, target.rotation_deg) }
    }
}

/// Parameters of the whole arm controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmControllerParams {
    /// Steering controller.
    pub steering: SteeringParams,
    /// Length PID: metres of error -> m/s of rope speed.
    pub length: PidGains,
    /// Largest rope speed commanded, m/s.
    pub max_rope_speed_mps: f64,
    /// Length error within which the rope stands still, m.
    pub length_deadband_m: f64,
    /// Highest pressure ever commanded, Pa (paper: reliable below 10 psi).
    pub operating_pressure_max_pa: f64,
    /// Steering motor command range, degrees.
    pub steer_motor_range_deg: [f64; 2],
    /// Shortest and longest length set point, m.
    pub length_range_m: [f64; 2],
    /// Gravity-aware feedforward (`None`: the paper's model alone).
    pub gravity: Option<GravityFeedforward>,
}

/// What the arm should do: where the tip goes, at what pressure, gripper state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmSetpoint {
    /// Desired tip pose in the arm frame.
    pub pose: ArmPose,
    /// Desired pressure, Pa.
    pub pressure_pa: f64,
    /// Gripper closed.
    pub gripper_closed: bool,
}

impl ArmSetpoint {
    /// True if every number is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite() && self.pressure_pa.is_finite()
    }
}

/// One arm's controllers.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmController {
    params: ArmControllerParams,
    length: LengthController,
    steering: SteeringController,
    setpoint: Option<ArmSetpoint>,
    since_tip_sample_s: f64,
    command: ArmCommand,
    measured_tip: Option<ArmPose>,
    /// Length reading of the last full update.
    last_length_m: f64,
    /// The pose the gravity feedforward was solved for: the set point's, or
    /// for a retreating arm the set point at its present length, in 2 cm
    /// steps (at the pressure of that moment: a carried fruit's falling
    /// pressure does not re-solve it every period).
    feedforward_for: Option<ArmPose>,
    /// The collar pose the gravity feedforward aims at, if any.
    feedforward_pose: Option<(f64, f64)>,
}

impl ArmController {
    /// A controller that holds everything relaxed until it gets a set point.
    #[must_use]
    pub fn new(params: ArmControllerParams) -> Self {
        Self {
            params,
            length: LengthController::new(params.length, params.max_rope_speed_mps, params.length_deadband_m),
            steering: SteeringController::new(params.steering),
            setpoint: None,
            since_tip_sample_s: 0.0,
            command: ArmCommand::relaxed(0.0),
            measured_tip: None,
            last_length_m: f64::NAN,
            feedforward_for: None,
            feedforward_pose: None,
        }
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &ArmControllerParams {
        &self.params
    }

    /// The tip pose from the latest tracker sample.
    #[must_use]
    pub fn measured_tip(&self) -> Option<ArmPose> {
        self.measured_tip
    }

    /// The steering controller (for inspection).
    #[must_use]
    pub fn steering(&self) -> &SteeringController {
        &self.steering
    }

    /// One control period: set point and sensors in, a finite command out.
    pub fn update(&mut self, setpoint: &ArmSetpoint, sensors: &ArmSensors, dt_s: f64) -> ArmCommand {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return self.command;
        }
        // Nothing new: same set point, no tracker sample, the same length
        // reading inside the length deadband, no fault. Every controller's
        // output would be what it was, so it is.
        if self.length.resting()
            && !sensors.tip_sample_fresh
            && sensors.fault.is_none()
            && sensors.length_m == self.last_length_m
            && self.setpoint.as_ref() == Some(setpoint)
        {
            self.since_tip_sample_s += dt_s;
            return self.command;
        }
        self.last_length_m = sensors.length_m;
        if setpoint.is_finite() {
            self.setpoint = Some(*setpoint);
        }
        if (sensors.tip_sample_fresh || self.measured_tip.is_none())
            && let Some(tip) = sensors.tip_position_m.filter(|t| t.iter().all(|v| v.is_finite()))
        {
            self.measured_tip = Some(ArmPose::from_cartesian(&tip));
        }
        let Some(sp) = self.setpoint else {
            return self.command;
        };
        if sensors.fault.is_some() {
            self.steering.release();
            self.length.reset();
            // Hold the pressure the arm has; with no reading (a real arm's
            // board not heard yet), the set point's.
            let pressure = if sensors.pressure_pa.is_finite() {
                self.clamp_pressure(sensors.pressure_pa)
            } else {
                self.clamp_pressure(sp.pressure_pa)
            };
            self.command = ArmCommand::relaxed(pressure);
            return self.command;
        }

        let p = &self.params;
        let target_length = sp.pose.length_m.clamp(p.length_range_m[0], p.length_range_m[1]);
        let rope = if sensors.length_m.is_finite() {
            self.length.update(target_length, sensors.length_m, dt_s)
        } else {
            self.command.rope_speed_mps
        };

        // With gravity feedforward the collar aims above the target by the
        // sag (computed once per new set point: a solve of the sag model;
        // solving it again for the length of a growing arm was tried and
        // made no difference to the time to reach). A retreating arm (the
        // set point shorter than the arm) sags by its present length, not
        // the one it is reeling in to: solved again every
        // `FEEDFORWARD_STEP_M` of reel-in, or the collar would drop at once
        // and the tip hang below the line it came in on.
        let ff_pose = match sensors.length_m {
            l if l.is_finite() && l > sp.pose.length_m => {
                let stepped = (l / FEEDFORWARD_STEP_M).ceil() * FEEDFORWARD_STEP_M;
                ArmPose { length_m: stepped.min(p.length_range_m[1]), ..sp.pose }
            }
            _ => sp.pose,
        };
        if self.feedforward_for.as_ref() != Some(&ff_pose) {
            self.feedforward_for = Some(ff_pose);
            self.feedforward_pose = match p.gravity {
                Some(g) if ff_pose.pitch_deg >= 1.0 => Some(g.collar_pose(&ff_pose, self.clamp_pressure(sp.pressure_pa))),
                _ => None,
            };
        }
        self.steering.set_target_with_feedforward(sp.pose.pitch_deg, sp.pose.rotation_deg, self.feedforward_pose);
        self.since_tip_sample_s += dt_s;
        if sensors.tip_sample_fresh
            && let Some(tip) = self.measured_tip
        {
            self.steering.update(&tip, self.since_tip_sample_s);
            self.since_tip_sample_s = 0.0;
        }
        let [lo, hi] = p.steer_motor_range_deg;
        let steer = self.steering.command().map(|a| a.clamp(lo, hi));

        let candidate = ArmCommand {
            steer_motor_deg: steer,
            rope_speed_mps: rope.clamp(-p.max_rope_speed_mps, p.max_rope_speed_mps),
            pressure_setpoint_pa: self.clamp_pressure(sp.pressure_pa),
            gripper_closed: sp.gripper_closed,
        };
        if candidate.is_finite() {
            self.command = candidate;
        }
        self.command
    }

    fn clamp_pressure(&self, pa: f64) -> f64 {
        if pa.is_finite() { pa.clamp(0.0, self.params.operating_pressure_max_pa) } else { self.command.pressure_setpoint_pa }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;
    use vinebank_model::{ArmFault, PaperModel};

    fn params() -> ArmControllerParams {
        ArmControllerParams {
            steering: SteeringParams {
                model: PaperModel::default(),
                feedforward: true,
                vector_sum_inverse: false,
                integral_band_deg: None,
                pitch: PidGains { kp: 0.6, ki: 2.5, kd: 0.01 },
                rotation: PidGains { kp: 0.6, ki: 2.5, kd: 0.01 },
                max_pitch_command_deg: 60.0,
                min_pitch_for_rotation_deg: 1.5,
                derivative_filter_s: 0.02,
            },
            length: PidGains { kp: 5.0, ki: 0.5, kd: 0.0 },
            max_rope_speed_mps: 0.4,
            length_deadband_m: 0.001,
            operating_pressure_max_pa: 68_947.0,
            steer_motor_range_deg: [-90.0, 720.0],
            length_range_m: [0.0, 1.2],
            gravity: None,
        }
    }

    fn sensors() -> ArmSensors {
        ArmSensors {
            tip_position_m: Some(Vector3::new(0.5, 0.0, 0.0)),
            tip_sample_fresh: true,
            steer_motor_deg: [0.0; 3],
            length_m: 0.5,
            pressure_pa: 50_000.0,
            gripper_holding: false,
            fault: None,
        }
    }

    fn setpoint() -> ArmSetpoint {
        ArmSetpoint { pose: ArmPose { length_m: 1.0, pitch_deg: 20.0, rotation_deg: 45.0 }, pressure_pa: 55_000.0, gripper_closed: false }
    }

    #[test]
    fn a_retreating_arm_is_held_up_against_the_sag_of_its_present_length() {
        // The arm points along x; gravity pulls along -z.
        let gravity = GravityFeedforward {
            sag: SagModel { bending_stiffness_nm_per_rad_per_psi: 0.4, arm_linear_density_kg_per_m: 0.1 },
            tip_mass_kg: 0.45,
            gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
        };
        let steer = |target_length_m: f64, arm_length_m: f64| {
            let mut c = ArmController::new(ArmControllerParams { gravity: Some(gravity), ..params() });
            let sp = ArmSetpoint {
                pose: ArmPose { length_m: target_length_m, pitch_deg: 40.0, rotation_deg: 90.0 },
                pressure_pa: 55_000.0,
                gripper_closed: true,
            };
            let s = ArmSensors { length_m: arm_length_m, tip_sample_fresh: false, ..sensors() };
            c.update(&sp, &s, 0.001).steer_motor_deg
        };
        let out_at_1m = steer(1.0, 1.0);
        let reeling_in_from_1m = steer(0.3, 1.0);
        let home = steer(0.3, 0.3);
        let differ = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(differ(out_at_1m, home) > 1.0, "the sag differs with length: {out_at_1m:?} {home:?}");
        assert!(differ(reeling_in_from_1m, out_at_1m) < 1e-9, "reeling in from 1 m: held up as at 1 m, {reeling_in_from_1m:?}");
    }

    #[test]
    fn pressure_is_capped_at_the_operating_limit() {
        let mut c = ArmController::new(params());
        let sp = ArmSetpoint { pressure_pa: 1e6, ..setpoint() };
        let cmd = c.update(&sp, &sensors(), 0.001);
        assert_eq!(cmd.pressure_setpoint_pa, 68_947.0);
    }

    #[test]
    fn a_fault_releases_the_cables_and_stops_the_rope() {
        let mut c = ArmController::new(params());
        c.update(&setpoint(), &sensors(), 0.001);
        let faulty = ArmSensors { fault: Some(ArmFault::Buckled { payload_kg: 2.0, limit_kg: 1.0 }), ..sensors() };
        let cmd = c.update(&setpoint(), &faulty, 0.001);
        assert_eq!(cmd.steer_motor_deg, [0.0; 3]);
        assert_eq!(cmd.rope_speed_mps, 0.0);
    }

    #[test]
    fn a_nan_setpoint_keeps_the_previous_one() {
        let mut c = ArmController::new(params());
        let mut twin = ArmController::new(params());
        c.update(&setpoint(), &sensors(), 0.001);
        twin.update(&setpoint(), &sensors(), 0.001);
        let bad = ArmSetpoint { pose: ArmPose { length_m: f64::NAN, ..setpoint().pose }, ..setpoint() };
        let cmd = c.update(&bad, &sensors(), 0.001);
        let expected = twin.update(&setpoint(), &sensors(), 0.001);
        assert!(cmd.is_finite());
        assert_eq!(cmd, expected, "a NaN set point must act as the previous set point");
    }

    fn hostile() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(0.0),
            Just(-0.0),
            Just(f64::MAX),
            Just(f64::MIN),
            Just(f64::MIN_POSITIVE),
            Just(1e300),
            -1e6f64..1e6,
            -2.0f64..2.0,
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        #[test]
        fn no_nan_or_infinity_ever_reaches_a_motor(
            steps in proptest::collection::vec(
                ((hostile(), hostile(), hostile(), hostile()), (hostile(), hostile(), hostile()), (hostile(), hostile(), hostile(), any::<bool>()), hostile()),
                1..40,
            ),
            feedforward in any::<bool>(),
        ) {
            let mut p = params();
            p.steering.feedforward = feedforward;
            let mut c = ArmController::new(p);
            for ((l, a, t, pr), (x, y, z), (len, pres, m, fresh), dt) in steps {
                let sp = ArmSetpoint { pose: ArmPose { length_m: l, pitch_deg: a, rotation_deg: t }, pressure_pa: pr, gripper_closed: fresh };
                let s = ArmSensors {
                    tip_position_m: Some(Vector3::new(x, y, z)),
                    tip_sample_fresh: fresh,
                    steer_motor_deg: [m, m, m],
                    length_m: len,
                    pressure_pa: pres,
                    gripper_holding: false,
                    fault: None,
                };
                let cmd = c.update(&sp, &s, dt);
                prop_assert!(cmd.is_finite(), "{cmd:?}");
                prop_assert!(cmd.steer_motor_deg.iter().all(|v| (-90.0..=720.0).contains(v)));
                prop_assert!((-0.4..=0.4).contains(&cmd.rope_speed_mps));
                prop_assert!((0.0..=68_947.0).contains(&cmd.pressure_setpoint_pa));
            }
        }
    }
}
