//! The simulated arm's parameters from an arm's configuration: the plant
//! builds its own, as every crate that runs something does (the config
//! crate knows only the model's vocabulary it is written in).

use crate::PlantParams;
use vinebank_config::ArmConfig;
use vinebank_model::ArmMount;
use vinebank_model::units::psi_to_pa;

impl PlantParams {
    /// The simulated arm of config `c` on `mount`.
    #[must_use]
    pub fn from_arm_config(c: &ArmConfig, mount: &ArmMount) -> Self {
        let (g, s, l, p, t, se) = (&c.geometry, &c.steering_motors, &c.length_drive, &c.pressure, &c.tip, &c.sensing);
        Self {
            cable_gain_deg_per_deg: c.kinematics.cable_gain_deg_per_deg,
            layout: c.layout(),
            max_pitch_deg: g.max_pitch_deg,
            steer_motor_time_constant_s: s.time_constant_s,
            steer_motor_speed_max_dps: s.speed_max_dps,
            steer_motor_range_deg: s.range_deg,
            collar_time_constant_s: s.collar_time_constant_s,
            length_range_m: [g.length_min_m, g.length_max_m],
            extension_speed_per_psi_mps: l.extension_speed_per_psi_mps,
            eversion_threshold_psi: l.eversion_threshold_psi,
            extension_speed_cap_mps: l.extension_speed_cap_mps,
            rope_free_speed_mps: l.rope_free_speed_mps,
            rope_stall_pressure_psi: l.rope_stall_pressure_psi,
            rope_motor_time_constant_s: l.motor_time_constant_s,
            pressure_time_constant_s: p.regulator_time_constant_s,
            supply_pressure_max_pa: psi_to_pa(p.supply_max_psi),
            burst_pressure_pa: psi_to_pa(p.burst_psi),
            sag: c.sag(),
            tip_mount_mass_kg: t.mount_mass_kg,
            gripper_mass_kg: t.gripper_mass_kg,
            payload_limit_kg_per_psi: t.payload_limit_kg_per_psi,
            payload_reference_length_m: t.payload_reference_length_m,
            gravity_arm: mount.gravity_in_arm_frame(),
            mocap_rate_hz: se.mocap_rate_hz,
            mocap_latency_s: se.mocap_latency_s,
            mocap_noise_m: se.mocap_noise_m,
            encoder_resolution_deg: s.encoder_resolution_deg,
            length_encoder_resolution_m: l.encoder_resolution_m,
            gripper_close_time_s: t.gripper_close_time_s,
            grasp_radius_m: t.grasp_radius_m,
            detach_distance_m: t.detach_distance_m,
        }
    }
}
