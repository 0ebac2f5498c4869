//! Physical parameters of the simulated arm and the curves fitted to the paper.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use vinebank_model::{LengthDriveLaws, MotorLayout, PayloadLimit, SagModel};

/// Everything the plant needs. Built from `config/arm.toml` by `vinebank-config`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    /// Pitch per degree of cable pull, deg/deg (paper's k, 0.104).
    pub cable_gain_deg_per_deg: f64,
    /// Steering motor layout.
    pub layout: MotorLayout,
    /// Mechanical steering limit of the collar, degrees (paper: 60).
    pub max_pitch_deg: f64,
    /// Steering motor first-order time constant, s.
    pub steer_motor_time_constant_s: f64,
    /// Steering motor speed limit, deg/s.
    pub steer_motor_speed_max_dps: f64,
    /// Steering motor travel, degrees (negative pays out: slack cable).
    pub steer_motor_range_deg: [f64; 2],
    /// Lag of the collar and arm behind the cable pulls, s.
    pub collar_time_constant_s: f64,
    /// Shortest and longest arm, m.
    pub length_range_m: [f64; 2],
    /// Extension speed gained per psi above the eversion threshold, m/s/psi.
    pub extension_speed_per_psi_mps: f64,
    /// Pressure below which the arm does not evert, psi.
    pub eversion_threshold_psi: f64,
    /// Upper bound of the extension speed (air supply flow), m/s.
    pub extension_speed_cap_mps: f64,
    /// Rope speed of the central motor with no load, m/s.
    pub rope_free_speed_mps: f64,
    /// Pressure at which the central motor stalls when retracting, psi.
    pub rope_stall_pressure_psi: f64,
    /// Central motor speed time constant, s.
    pub rope_motor_time_constant_s: f64,
    /// Pressure regulator time constant, s.
    pub pressure_time_constant_s: f64,
    /// Highest pressure the supply can give, Pa.
    pub supply_pressure_max_pa: f64,
    /// Fabric safe limit; above it the arm bursts, Pa (paper: 18 psi).
    pub burst_pressure_pa: f64,
    /// Gravity sag model.
    pub sag: SagModel,
    /// Mass of the end-effector mount, kg (paper: 275 g).
    pub tip_mount_mass_kg: f64,
    /// Mass of the gripper; counts as payload, kg.
    pub gripper_mass_kg: f64,
    /// Buckling payload per psi at the reference length, kg/psi (paper: 1.4 kg at 10 psi).
    pub payload_limit_kg_per_psi: f64,
    /// Length at which `payload_limit_kg_per_psi` holds, m (paper: 1.2).
    pub payload_reference_length_m: f64,
    /// Gravity direction in the arm frame (from the arm's mount).
    pub gravity_arm: Unit<Vector3<f64>>,
    /// Tip tracker sample rate, Hz (paper: 120).
    pub mocap_rate_hz: f64,
    /// Tip tracker latency, s.
    pub mocap_latency_s: f64,
    /// Tip tracker noise, standard deviation per axis, m.
    pub mocap_noise_m: f64,
    /// Steering encoder resolution, degrees.
    pub encoder_resolution_deg: f64,
    /// Rope encoder resolution, m.
    pub length_encoder_resolution_m: f64,
    /// Gripper closing time, s.
    pub gripper_close_time_s: f64,
    /// Tip-to-fruit distance within which a closing gripper catches it, m.
    pub grasp_radius_m: f64,
    /// How far a held fruit must be pulled from its stem to detach, m.
    pub detach_distance_m: f64,
}

impl PlantParams {
    /// The length drive's speed laws, from these parameters.
    #[must_use]
    pub fn drive(&self) -> LengthDriveLaws {
        LengthDriveLaws {
            extension_speed_per_psi_mps: self.extension_speed_per_psi_mps,
            eversion_threshold_psi: self.eversion_threshold_psi,
            extension_speed_cap_mps: self.extension_speed_cap_mps,
            rope_free_speed_mps: self.rope_free_speed_mps,
            rope_stall_pressure_psi: self.rope_stall_pressure_psi,
        }
    }

    /// The buckling payload law, from these parameters.
    #[must_use]
    pub fn payload(&self) -> PayloadLimit {
        PayloadLimit { kg_per_psi: self.payload_limit_kg_per_psi, reference_length_m: self.payload_reference_length_m }
    }

    /// Extension speed limit at a pressure (see [`LengthDriveLaws`]), m/s.
    #[must_use]
    pub fn extension_speed_limit_mps(&self, pressure_pa: f64) -> f64 {
        self.drive().extension_speed_limit_mps(pressure_pa)
    }

    /// Retraction speed limit at a pressure (see [`LengthDriveLaws`]), m/s.
    #[must_use]
    pub fn retraction_speed_limit_mps(&self, pressure_pa: f64) -> f64 {
        self.drive().retraction_speed_limit_mps(pressure_pa)
    }

    /// Largest payload before buckling, kg (see [`PayloadLimit`]).
    #[must_use]
    pub fn payload_limit_kg(&self, pressure_pa: f64, length_m: f64) -> f64 {
        self.payload().limit_kg(pressure_pa, length_m)
    }
}

#[cfg(test)]
pub(crate) fn test_params() -> PlantParams {
    use vinebank_model::units::psi_to_pa;
    PlantParams {
        cable_gain_deg_per_deg: 0.104,
        layout: MotorLayout::default(),
        max_pitch_deg: 60.0,
        steer_motor_time_constant_s: 0.03,
        steer_motor_speed_max_dps: 720.0,
        steer_motor_range_deg: [-90.0, 720.0],
        collar_time_constant_s: 0.08,
        length_range_m: [0.0, 1.2],
        extension_speed_per_psi_mps: 0.27 / 7.0,
        eversion_threshold_psi: 1.0,
        extension_speed_cap_mps: 0.4,
        rope_free_speed_mps: 0.3,
        rope_stall_pressure_psi: 18.0,
        rope_motor_time_constant_s: 0.02,
        pressure_time_constant_s: 0.25,
        supply_pressure_max_pa: psi_to_pa(20.0),
        burst_pressure_pa: psi_to_pa(18.0),
        sag: SagModel { bending_stiffness_nm_per_rad_per_psi: 4.5, arm_linear_density_kg_per_m: 0.12 },
        tip_mount_mass_kg: 0.275,
        gripper_mass_kg: 0.0,
        payload_limit_kg_per_psi: 0.14,
        payload_reference_length_m: 1.2,
        gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
        mocap_rate_hz: 120.0,
        mocap_latency_s: 0.008,
        mocap_noise_m: 0.0003,
        encoder_resolution_deg: 0.1,
        length_encoder_resolution_m: 0.0005,
        gripper_close_time_s: 0.15,
        grasp_radius_m: 0.03,
        detach_distance_m: 0.05,
    }
}
