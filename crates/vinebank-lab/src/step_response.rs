//! The paper's position-control test: from the default configuration to one
//! point, with or without the model feedforward, same gains.

use crate::rig::ArmRig;
use nalgebra::Vector3;
use serde::Serialize;
use vinebank_config::ArmConfig;
use vinebank_control::ArmSetpoint;
use vinebank_model::ArmPose;
use vinebank_model::angles::short_way_deg;

/// How to run a step response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResponseOptions {
    /// Target in the arm frame, m.
    pub target_m: Vector3<f64>,
    /// Use the model feedforward.
    pub feedforward: bool,
    /// Arm pressure, Pa.
    pub pressure_pa: f64,
    /// How long to run, s.
    pub duration_s: f64,
    /// Window at the end over which steady-state errors are averaged, s.
    pub steady_window_s: f64,
    /// Keep every this-many control steps in the trajectory.
    pub sample_every: usize,
    /// Noise seed.
    pub seed: u64,
}

/// One row of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectorySample {
    /// Time, s.
    pub t_s: f64,
    /// True tip position, arm frame, m.
    pub tip_m: [f64; 3],
    /// True tip pitch, degrees.
    pub pitch_deg: f64,
    /// True tip rotation, degrees.
    pub rotation_deg: f64,
    /// Arm length, m.
    pub length_m: f64,
    /// Steering motor angles, degrees.
    pub motor_deg: [f64; 3],
    /// Distance from the tip to the target, m.
    pub error_m: f64,
}

/// The figures of one step response (the keys `vinebank step-response --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// Time after which the tip stays within 2 % of the initial tip-to-target
    /// distance; `None` if it never does.
    pub settling_time_s: Option<f64>,
    /// Mean tip-to-target distance over the steady window, m.
    pub steady_state_error_m: f64,
    /// Mean absolute pitch error over the steady window, degrees.
    pub steady_state_error_pitch_deg: f64,
    /// Mean absolute rotation error over the steady window, degrees.
    pub steady_state_error_rotation_deg: f64,
    /// Largest travel beyond the target along the start-to-target line, m.
    pub overshoot_m: f64,
    /// Whether feedforward was on.
    pub feedforward: bool,
    /// The target, arm frame, m.
    pub target_m: [f64; 3],
    /// The sampled trajectory (not printed in the JSON summary).
    #[serde(skip)]
    pub trajectory: Vec<TrajectorySample>,
}

/// Share of the initial distance within which the tip counts as settled.
pub const SETTLE_BAND: f64 = 0.02;

/// Runs one step response.
#[must_use]
pub fn run(config: &ArmConfig, opts: &StepResponseOptions) -> StepResponse {
    let mut config = config.clone();
    config.control.feedforward = opts.feedforward;
    let mut rig = ArmRig::with_start(&config, opts.seed, config.length_drive.initial_length_m, opts.pressure_pa);
    let target = opts.target_m;
    let pose = ArmPose::from_cartesian(&target);
    let setpoint = ArmSetpoint { pose, pressure_pa: opts.pressure_pa, gripper_closed: false };
    let tip0 = rig.plant.state().tip_position_m;
    let d0 = (target - tip0).norm();
    let along = if d0 > 0.0 { (target - tip0) / d0 } else { Vector3::zeros() };
    let band = SETTLE_BAND * d0;

    let dt = rig.dt_s();
    let steps = (opts.duration_s / dt).round() as usize;
    let steady_from = opts.duration_s - opts.steady_window_s;
    let mut last_outside: Option<f64> = Some(0.0);
    let mut overshoot: f64 = 0.0;
    let (mut e_sum, mut a_sum, mut t_sum, mut n) = (0.0, 0.0, 0.0, 0usize);
    let mut trajectory = Vec::new();
    for i in 0..steps {
        let s = *rig.step_to(&setpoint);
        let err = (s.tip_position_m - target).norm();
        if err > band {
            last_outside = Some(s.time_s);
        }
        overshoot = overshoot.max((s.tip_position_m - tip0).dot(&along) - d0);
        if s.time_s >= steady_from {
            e_sum += err;
            a_sum += (s.tip_pose().pitch_deg - pose.pitch_deg).abs();
            t_sum += short_way_deg(s.tip_pose().rotation_deg, pose.rotation_deg).abs();
            n += 1;
        }
        if opts.sample_every > 0 && i % opts.sample_every == 0 {
            trajectory.push(TrajectorySample {
                t_s: s.time_s,
                tip_m: s.tip_position_m.into(),
                pitch_deg: s.tip_pose().pitch_deg,
                rotation_deg: s.tip_pose().rotation_deg,
                length_m: s.length_m,
                motor_deg: s.steer_motor_deg,
                error_m: err,
            });
        }
    }
    let end = steps as f64 * dt;
    let settling_time_s = last_outside.filter(|t| end - *t > 2.0 * dt);
    let n = n.max(1) as f64;
    StepResponse {
        settling_time_s,
        steady_state_error_m: e_sum / n,
        steady_state_error_pitch_deg: a_sum / n,
        steady_state_error_rotation_deg: t_sum / n,
        overshoot_m: overshoot.max(0.0),
        feedforward: opts.feedforward,
        target_m: target.into(),
        trajectory,
    }
}

impl StepResponseOptions {
    /// Defaults: feedforward on, operating pressure, 6 s, 0.5 s steady window.
    #[must_use]
    pub fn new(config: &ArmConfig, target_m: Vector3<f64>) -> Self {
        Self {
            target_m,
            feedforward: true,
            pressure_pa: config.operating_pressure_pa(),
            duration_s: 6.0,
            steady_window_s: 0.5,
            sample_every: 10,
            seed: 1,
        }
    }
}

/// Targets spread over the workspace for the feedforward comparison: four
/// lengths, pitches 15..45 deg, rotations round the whole circle, all held
/// by the paper's scheme at the operating pressure.
#[must_use]
pub fn comparison_targets() -> Vec<ArmPose> {
    [
        (0.7, 20.0, 45.0),
        (0.9, 30.0, 90.0),
        (1.0, 25.0, 160.0),
        (0.8, 35.0, 210.0),
        (1.1, 20.0, 290.0),
        (0.6, 40.0, 120.0),
        (1.0, 45.0, 60.0),
        (0.9, 15.0, 330.0),
        (1.1, 35.0, 270.0),
        (0.8, 25.0, 10.0),
    ]
    .into_iter()
    .map(|(length_m, pitch_deg, rotation_deg)| ArmPose { length_m, pitch_deg, rotation_deg })
    .collect()
}
