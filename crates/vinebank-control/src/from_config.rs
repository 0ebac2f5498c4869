//! The controllers' and the pick sequence's parameters from an arm's
//! configuration: the control crate builds its own, as every crate that
//! runs something does (the config crate knows only the model's vocabulary
//! it is written in).

use crate::sequencer::PhaseTimeouts;
use crate::{ArmControllerParams, GravityFeedforward, PidGains, SequencerParams, SteeringParams};
use vinebank_config::{ArmConfig, Gains};
use vinebank_model::ArmMount;
use vinebank_model::units::psi_to_pa;

impl From<Gains> for PidGains {
    fn from(g: Gains) -> Self {
        Self { kp: g.kp, ki: g.ki, kd: g.kd }
    }
}

impl ArmControllerParams {
    /// The paper's controller of config `c`: its feedforward as configured,
    /// without the gravity and vector-sum refinements.
    #[must_use]
    pub fn from_arm_config(c: &ArmConfig) -> Self {
        let co = &c.control;
        Self {
            steering: SteeringParams {
                model: c.model(),
                feedforward: co.feedforward,
                vector_sum_inverse: false,
                integral_band_deg: None,
                pitch: co.pitch_pid.into(),
                rotation: co.rotation_pid.into(),
                max_pitch_command_deg: c.geometry.max_pitch_deg,
                min_pitch_for_rotation_deg: co.min_pitch_for_rotation_deg,
                derivative_filter_s: co.derivative_filter_s,
            },
            length: co.length_pid.into(),
            max_rope_speed_mps: co.max_rope_speed_mps,
            length_deadband_m: co.length_deadband_m,
            operating_pressure_max_pa: psi_to_pa(c.pressure.operating_limit_psi),
            steer_motor_range_deg: c.steering_motors.range_deg,
            length_range_m: [c.geometry.length_min_m, c.geometry.length_max_m],
            gravity: None,
        }
    }

    /// Controller parameters of a working arm on `mount`: with gravity-aware
    /// feedforward when `control.gravity_feedforward` is on (it needs the
    /// mount to know where down is) and the cables' exact vector-sum inverse
    /// when `control.vector_sum_feedforward` is on. ([`Self::from_arm_config`],
    /// which `spec` and the step responses run, is the paper's scheme.)
    #[must_use]
    pub fn working_arm(c: &ArmConfig, mount: &ArmMount) -> Self {
        let co = &c.control;
        let gravity = (co.feedforward && co.gravity_feedforward).then(|| GravityFeedforward {
            sag: c.sag(),
            tip_mass_kg: c.tip.mount_mass_kg + c.tip.gripper_mass_kg,
            gravity_arm: mount.gravity_in_arm_frame(),
        });
        let mut params = Self { gravity, ..Self::from_arm_config(c) };
        params.steering.vector_sum_inverse = co.feedforward && co.vector_sum_feedforward;
        params.steering.integral_band_deg = co.integral_band_deg;
        params
    }
}

impl SequencerParams {
    /// The pick sequence of config `c`.
    #[must_use]
    pub fn from_arm_config(c: &ArmConfig) -> Self {
        let q = &c.sequencer;
        let t = &q.timeouts_s;
        Self {
            home_length_m: q.home_length_m,
            release_length_m: q.release_length_m,
            pressure_pa: psi_to_pa(c.pressure.grow_psi),
            retract_pressure_pa: psi_to_pa(c.pressure.retract_psi),
            loaded: c.loaded_pressure(),
            aim_tolerance_deg: q.aim_tolerance_deg,
            steer_while_growing_deg: q.steer_while_growing_deg,
            grow_before_aimed_m: q.grow_before_aimed_m,
            max_grasp_attempts: q.max_grasp_attempts,
            regrasp_open_s: q.regrasp_open_s,
            reach_tolerance_m: q.reach_tolerance_m,
            detach_pull_m: q.detach_pull_m,
            length_tolerance_m: q.length_tolerance_m,
            release_open_s: q.release_open_s,
            timeouts: PhaseTimeouts {
                aim_s: t.aim,
                extend_s: t.extend,
                grasp_s: t.grasp,
                detach_s: t.detach,
                release_s: t.release,
                retract_s: t.retract,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_working_arm_integrates_in_the_configured_band_and_the_papers_scheme_everywhere() {
        let c = ArmConfig::embedded_default();
        assert_eq!(ArmControllerParams::working_arm(&c, &ArmMount::default()).steering.integral_band_deg, Some(3.0));
        assert_eq!(ArmControllerParams::from_arm_config(&c).steering.integral_band_deg, None);
        let mut no_band = c.clone();
        no_band.control.integral_band_deg = None;
        assert_eq!(ArmControllerParams::working_arm(&no_band, &ArmMount::default()).steering.integral_band_deg, None);
    }

    #[test]
    fn the_sequence_carries_the_configured_timeouts_and_pressures() {
        let c = ArmConfig::embedded_default();
        let q = SequencerParams::from_arm_config(&c);
        assert_eq!(q.timeouts.extend_s, c.sequencer.timeouts_s.extend);
        assert_eq!(q.pressure_pa, psi_to_pa(c.pressure.grow_psi));
        assert_eq!(q.loaded.ceiling_pa, psi_to_pa(c.pressure.operating_limit_psi));
    }
}
