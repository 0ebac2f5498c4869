//! `config/arm.toml`: one arm's physical and controller parameters.

use crate::error::ConfigError;
use crate::validate::Checker;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use vinebank_model::units::psi_to_pa;
use vinebank_model::{
    ArmMount, LengthDriveLaws, LoadedPressure, MotorLayout, PaperModel, PayloadLimit, PickLoads, PickTimeModel, SagModel, Workspace,
};
use vinebank_msg::ArmPhase;

/// One arm's configuration, as in `config/arm.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// Arm dimensions and workspace.
    pub geometry: Geometry,
    /// The kinematic model and the plant's cable gain.
    pub kinematics: Kinematics,
    /// Steering motors and collar.
    pub steering_motors: SteeringMotors,
    /// Central motor and eversion.
    pub length_drive: LengthDrive,
    /// Pressure regulator and limits.
    pub pressure: Pressure,
    /// Gravity sag.
    pub gravity: Gravity,
    /// End effector and payload.
    pub tip: Tip,
    /// Sensors.
    pub sensing: Sensing,
    /// Controllers.
    pub control: Control,
    /// Pick sequence.
    pub sequencer: Sequencer,
}

/// `[geometry]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Geometry {
    pub length_min_m: f64,
    pub length_max_m: f64,
    pub diameter_m: f64,
    pub workspace_min_reach_m: f64,
    pub workspace_max_reach_m: f64,
    pub max_pitch_deg: f64,
}

/// `[kinematics]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Kinematics {
    pub model_k_deg_per_deg: f64,
    pub layout_offset_deg: f64,
    pub cable_gain_deg_per_deg: f64,
}

/// `[steering_motors]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SteeringMotors {
    pub time_constant_s: f64,
    pub speed_max_dps: f64,
    pub range_deg: [f64; 2],
    pub collar_time_constant_s: f64,
    pub encoder_resolution_deg: f64,
}

/// `[length_drive]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LengthDrive {
    pub extension_speed_per_psi_mps: f64,
    pub eversion_threshold_psi: f64,
    pub extension_speed_cap_mps: f64,
    pub rope_free_speed_mps: f64,
    pub rope_stall_pressure_psi: f64,
    pub motor_time_constant_s: f64,
    pub encoder_resolution_m: f64,
    pub initial_length_m: f64,
}

/// `[pressure]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Pressure {
    pub operating_psi: f64,
    pub grow_psi: f64,
    pub retract_psi: f64,
    pub carry_min_psi: f64,
    pub carry_margin: f64,
    pub operating_limit_psi: f64,
    pub burst_psi: f64,
    pub supply_max_psi: f64,
    pub regulator_time_constant_s: f64,
}

/// `[gravity]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Gravity {
    pub bending_stiffness_nm_per_rad_per_psi: f64,
    pub arm_linear_density_kg_per_m: f64,
}

/// `[tip]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Tip {
    pub mount_mass_kg: f64,
    pub gripper_mass_kg: f64,
    pub payload_limit_kg_per_psi: f64,
    pub payload_reference_length_m: f64,
    pub gripper_close_time_s: f64,
    pub fruit_mass_max_kg: f64,
    pub grasp_radius_m: f64,
    pub detach_distance_m: f64,
}

/// `[sensing]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Sensing {
    pub mocap_rate_hz: f64,
    pub mocap_latency_s: f64,
    pub mocap_noise_m: f64,
}

/// `[control.*_pid]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Gains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

/// `[control]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Control {
    pub rate_hz: f64,
    pub feedforward: bool,
    pub gravity_feedforward: bool,
    /// Absent: the paper's eq. 2 (as before this key existed).
    #[serde(default)]
    pub vector_sum_feedforward: bool,
    /// Absent: the steering PIDs always integrate (the paper's PID).
    #[serde(default)]
    pub integral_band_deg: Option<f64>,
    pub max_rope_speed_mps: f64,
    pub length_deadband_m: f64,
    pub min_pitch_for_rotation_deg: f64,
    pub derivative_filter_s: f64,
    pub length_pid: Gains,
    pub pitch_pid: Gains,
    pub rotation_pid: Gains,
}

/// `[sequencer]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Sequencer {
    pub home_length_m: f64,
    pub release_length_m: f64,
    pub aim_tolerance_deg: f64,
    pub steer_while_growing_deg: f64,
    pub grow_before_aimed_m: f64,
    pub max_grasp_attempts: u32,
    pub regrasp_open_s: f64,
    pub reach_tolerance_m: f64,
    pub detach_pull_m: f64,
    pub length_tolerance_m: f64,
    pub release_open_s: f64,
    pub timeouts_s: Timeouts,
}

/// `[sequencer.timeouts_s]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Timeouts {
    pub aim: f64,
    pub extend: f64,
    pub grasp: f64,
    pub detach: f64,
    pub release: f64,
    pub retract: f64,
}

impl Timeouts {
    /// The timeout of pick phase `phase`, s (`None` for `Idle` and `Halted`, which have none).
    #[must_use]
    pub fn of(&self, phase: ArmPhase) -> Option<f64> {
        match phase {
            ArmPhase::Aim => Some(self.aim),
            ArmPhase::Extend => Some(self.extend),
            ArmPhase::Grasp => Some(self.grasp),
            ArmPhase::Detach => Some(self.detach),
            ArmPhase::Release => Some(self.release),
            ArmPhase::Retract => Some(self.retract),
            ArmPhase::Idle | ArmPhase::Halted => None,
        }
    }
}

/// The name used in errors for the compiled-in default.
pub const EMBEDDED_NAME: &str = "<embedded config/arm.toml>";

impl ArmConfig {
    /// The compiled-in `config/arm.toml`.
    ///
    /// # Panics
    /// Never in a released binary: a test parses the embedded file.
    #[must_use]
    pub fn embedded_default() -> Self {
        Self::from_toml_str(crate::EMBEDDED_ARM_TOML, Path::new(EMBEDDED_NAME))
            .unwrap_or_else(|e| panic!("the embedded config/arm.toml is invalid: {e}"))
    }

    /// Reads and checks a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { file: path.to_owned(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and checks TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let config: Self = parse_toml(text, file)?;
        config.validate().map_err(|(key, reason)| ConfigError::Invalid { file: file.to_owned(), key, reason })?;
        Ok(config)
    }

    /// Runs the range checks; `Err((key, reason))` for the first violation.
    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        let mut c = Checker::default();
        let g = &self.geometry;
        c.non_negative("geometry.length_min_m", g.length_min_m);
        c.positive("geometry.length_max_m", g.length_max_m);
        c.rule("geometry.length_max_m", g.length_max_m > g.length_min_m, || {
            format!("{} must be more than geometry.length_min_m ({})", g.length_max_m, g.length_min_m)
        });
        c.positive("geometry.diameter_m", g.diameter_m);
        c.non_negative("geometry.workspace_min_reach_m", g.workspace_min_reach_m);
        c.within("geometry.workspace_max_reach_m", g.workspace_max_reach_m, g.workspace_min_reach_m, g.length_max_m);
        c.within("geometry.max_pitch_deg", g.max_pitch_deg, 0.0, 90.0);
        let k = &self.kinematics;
        c.within("kinematics.model_k_deg_per_deg", k.model_k_deg_per_deg, 1e-4, 10.0);
        c.within("kinematics.layout_offset_deg", k.layout_offset_deg, -360.0, 360.0);
        c.within("kinematics.cable_gain_deg_per_deg", k.cable_gain_deg_per_deg, 1e-4, 10.0);
        let s = &self.steering_motors;
        c.non_negative("steering_motors.time_constant_s", s.time_constant_s);
        c.positive("steering_motors.speed_max_dps", s.speed_max_dps);
        c.rule(
            "steering_motors.range_deg",
            s.range_deg[0].is_finite() && s.range_deg[1].is_finite() && s.range_deg[0] < s.range_deg[1],
            || format!("{:?} must be [low, high] with low < high", s.range_deg),
        );
        c.non_negative("steering_motors.collar_time_constant_s", s.collar_time_constant_s);
        c.non_negative("steering_motors.encoder_resolution_deg", s.encoder_resolution_deg);
        let l = &self.length_drive;
        c.positive("length_drive.extension_speed_per_psi_mps", l.extension_speed_per_psi_mps);
        c.non_negative("length_drive.eversion_threshold_psi", l.eversion_threshold_psi);
        c.positive("length_drive.extension_speed_cap_mps", l.extension_speed_cap_mps);
        c.positive("length_drive.rope_free_speed_mps", l.rope_free_speed_mps);
        c.positive("length_drive.rope_stall_pressure_psi", l.rope_stall_pressure_psi);
        c.non_negative("length_drive.motor_time_constant_s", l.motor_time_constant_s);
        c.non_negative("length_drive.encoder_resolution_m", l.encoder_resolution_m);
        c.within("length_drive.initial_length_m", l.initial_length_m, g.length_min_m, g.length_max_m);
        let p = &self.pressure;
        c.within("pressure.burst_psi", p.burst_psi, 0.1, 100.0);
        c.within("pressure.operating_limit_psi", p.operating_limit_psi, 0.0, p.burst_psi);
        c.within("pressure.operating_psi", p.operating_psi, 0.0, p.operating_limit_psi);
        c.within("pressure.grow_psi", p.grow_psi, self.length_drive.eversion_threshold_psi, p.operating_limit_psi);
        c.within("pressure.retract_psi", p.retract_psi, 0.0, p.operating_limit_psi);
        c.within("pressure.carry_min_psi", p.carry_min_psi, 0.0, p.operating_limit_psi);
        c.within("pressure.carry_margin", p.carry_margin, 1.0, 10.0);
        c.positive("pressure.supply_max_psi", p.supply_max_psi);
        c.non_negative("pressure.regulator_time_constant_s", p.regulator_time_constant_s);
        let gr = &self.gravity;
        c.non_negative("gravity.bending_stiffness_nm_per_rad_per_psi", gr.bending_stiffness_nm_per_rad_per_psi);
        c.non_negative("gravity.arm_linear_density_kg_per_m", gr.arm_linear_density_kg_per_m);
        let t = &self.tip;
        c.non_negative("tip.mount_mass_kg", t.mount_mass_kg);
        c.non_negative("tip.gripper_mass_kg", t.gripper_mass_kg);
        c.positive("tip.payload_limit_kg_per_psi", t.payload_limit_kg_per_psi);
        c.positive("tip.payload_reference_length_m", t.payload_reference_length_m);
        c.positive("tip.gripper_close_time_s", t.gripper_close_time_s);
        c.within("tip.fruit_mass_max_kg", t.fruit_mass_max_kg, 0.0, 10.0);
        c.positive("tip.grasp_radius_m", t.grasp_radius_m);
        c.positive("tip.detach_distance_m", t.detach_distance_m);
        let se = &self.sensing;
        c.within("sensing.mocap_rate_hz", se.mocap_rate_hz, 1.0, 10_000.0);
        c.within("sensing.mocap_latency_s", se.mocap_latency_s, 0.0, 1.0);
        c.non_negative("sensing.mocap_noise_m", se.mocap_noise_m);
        let co = &self.control;
        c.within("control.rate_hz", co.rate_hz, 10.0, 100_000.0);
        c.positive("control.max_rope_speed_mps", co.max_rope_speed_mps);
        c.within("control.length_deadband_m", co.length_deadband_m, 0.0, 0.05);
        c.within("control.min_pitch_for_rotation_deg", co.min_pitch_for_rotation_deg, 0.0, 30.0);
        c.non_negative("control.derivative_filter_s", co.derivative_filter_s);
        if let Some(band) = co.integral_band_deg {
            c.within("control.integral_band_deg", band, 0.1, 90.0);
        }
        for (name, gains) in [("length_pid", co.length_pid), ("pitch_pid", co.pitch_pid), ("rotation_pid", co.rotation_pid)] {
            c.non_negative(&format!("control.{name}.kp"), gains.kp);
            c.non_negative(&format!("control.{name}.ki"), gains.ki);
            c.non_negative(&format!("control.{name}.kd"), gains.kd);
        }
        let q = &self.sequencer;
        c.within("sequencer.home_length_m", q.home_length_m, g.length_min_m, g.length_max_m);
        c.within("sequencer.release_length_m", q.release_length_m, g.length_min_m, g.length_max_m);
        c.within("sequencer.aim_tolerance_deg", q.aim_tolerance_deg, 0.01, 45.0);
        c.within("sequencer.steer_while_growing_deg", q.steer_while_growing_deg, 0.0, 90.0);
        c.within("sequencer.grow_before_aimed_m", q.grow_before_aimed_m, 0.0, g.length_max_m);
        c.rule("sequencer.max_grasp_attempts", q.max_grasp_attempts >= 1, || "must be at least 1".into());
        c.non_negative("sequencer.regrasp_open_s", q.regrasp_open_s);
        c.positive("sequencer.reach_tolerance_m", q.reach_tolerance_m);
        c.positive("sequencer.detach_pull_m", q.detach_pull_m);
        c.positive("sequencer.length_tolerance_m", q.length_tolerance_m);
        c.non_negative("sequencer.release_open_s", q.release_open_s);
        let to = &q.timeouts_s;
        for phase in ArmPhase::PICK {
            if let Some(v) = to.of(phase) {
                c.positive(&format!("sequencer.timeouts_s.{}", phase.name()), v);
            }
        }
        c.finish()
    }

    /// The paper's model as the controllers use it.
    #[must_use]
    pub fn model(&self) -> PaperModel {
        PaperModel { k: self.kinematics.model_k_deg_per_deg, layout: self.layout() }
    }

    /// The motor layout.
    #[must_use]
    pub fn layout(&self) -> MotorLayout {
        MotorLayout { offset_deg: self.kinematics.layout_offset_deg }
    }

    /// The gravity sag model.
    #[must_use]
    pub fn sag(&self) -> SagModel {
        SagModel {
            bending_stiffness_nm_per_rad_per_psi: self.gravity.bending_stiffness_nm_per_rad_per_psi,
            arm_linear_density_kg_per_m: self.gravity.arm_linear_density_kg_per_m,
        }
    }

    /// The cone workspace.
    #[must_use]
    pub fn workspace(&self) -> Workspace {
        Workspace {
            min_reach_m: self.geometry.workspace_min_reach_m,
            max_reach_m: self.geometry.workspace_max_reach_m,
            max_pitch_deg: self.geometry.max_pitch_deg,
        }
    }

    /// Operating pressure, Pa.
    #[must_use]
    pub fn operating_pressure_pa(&self) -> f64 {
        psi_to_pa(self.pressure.operating_psi)
    }

    /// Control period, s.
    #[must_use]
    pub fn control_period_s(&self) -> f64 {
        1.0 / self.control.rate_hz
    }

    /// The encoder-only tip model of this arm on `mount` (a real arm's
    /// tip when no tracker sample is fresh): the cable gain, the layout,
    /// the sag model; holding, the heaviest fruit the config allows. Its `k`
    /// is the model's (`kinematics.model_k_deg_per_deg`), what calibration sets.
    #[must_use]
    pub fn encoder_tip_model(&self, mount: &ArmMount) -> vinebank_model::EncoderTipModel {
        let t = &self.tip;
        vinebank_model::EncoderTipModel {
            layout: self.layout(),
            // The agent's belief (the feedforward model's k), never the
            // simulated arm's true cable gain.
            cable_gain_deg_per_deg: self.kinematics.model_k_deg_per_deg,
            max_pitch_deg: self.geometry.max_pitch_deg,
            sag: Some(self.sag()),
            gravity_arm: mount.gravity_in_arm_frame(),
            empty_tip_mass_kg: t.mount_mass_kg + t.gripper_mass_kg,
            holding_tip_mass_kg: t.mount_mass_kg + t.gripper_mass_kg + t.fruit_mass_max_kg,
        }
    }

    /// The buckling payload law of this arm.
    #[must_use]
    pub fn payload_limit(&self) -> PayloadLimit {
        PayloadLimit { kg_per_psi: self.tip.payload_limit_kg_per_psi, reference_length_m: self.tip.payload_reference_length_m }
    }

    /// The pressure schedule while this arm carries a fruit (the
    /// sequencer's, and what the coordinator predicts the loaded body by).
    #[must_use]
    pub fn loaded_pressure(&self) -> LoadedPressure {
        LoadedPressure {
            limit: self.payload_limit(),
            payload_kg: self.tip.gripper_mass_kg + self.tip.fruit_mass_max_kg,
            margin: self.pressure.carry_margin,
            floor_pa: psi_to_pa(self.pressure.carry_min_psi),
            ceiling_pa: psi_to_pa(self.pressure.operating_limit_psi),
        }
    }

    /// What shapes this arm's body through a pick besides gravity: the
    /// pull and the heaviest fruit at its carrying pressure.
    #[must_use]
    pub fn pick_loads(&self) -> PickLoads {
        PickLoads {
            detach_pull_m: self.sequencer.detach_pull_m,
            fruit_mass_max_kg: self.tip.fruit_mass_max_kg,
            loaded: self.loaded_pressure(),
            reel_to_m: self.sequencer.release_length_m,
        }
    }

    /// The actuator figures of this arm's pick-time bound (the plant's own
    /// speed laws, the operating limit, the catcher's place).
    #[must_use]
    pub fn pick_time_model(&self) -> PickTimeModel {
        let (l, t) = (&self.length_drive, &self.tip);
        PickTimeModel {
            drive: LengthDriveLaws {
                extension_speed_per_psi_mps: l.extension_speed_per_psi_mps,
                eversion_threshold_psi: l.eversion_threshold_psi,
                extension_speed_cap_mps: l.extension_speed_cap_mps,
                rope_free_speed_mps: l.rope_free_speed_mps,
                rope_stall_pressure_psi: l.rope_stall_pressure_psi,
            },
            max_rope_speed_mps: self.control.max_rope_speed_mps,
            operating_limit_pa: psi_to_pa(self.pressure.operating_limit_psi),
            steer_motor_speed_dps: self.steering_motors.speed_max_dps,
            cable_gain_deg_per_deg: self.kinematics.cable_gain_deg_per_deg,
            payload: self.payload_limit(),
            gripper_mass_kg: t.gripper_mass_kg,
            gripper_close_time_s: t.gripper_close_time_s,
            grasp_radius_m: t.grasp_radius_m,
            catcher_length_m: self.sequencer.release_length_m,
            home_length_m: self.sequencer.home_length_m,
        }
    }
}

/// The key a serde path names, as a user would write it: a quoted empty
/// key (`"" = 1`) has an empty part, written `""` (found by the fuzzer);
/// the root stays `.`.
pub(crate) fn key_name(path: &str) -> String {
    if path == "." {
        return path.to_owned();
    }
    path.split('.').map(|k| if k.is_empty() { "\"\"" } else { k }).collect::<Vec<_>>().join(".")
}

/// Parses TOML into `T`, turning serde's errors into [`ConfigError::Parse`]
/// with the dotted key path and line.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &Path) -> Result<T, ConfigError> {
    let de = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = key_name(&e.path().to_string());
        let inner = e.into_inner();
        let line = inner.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        // TOML's syntax messages span lines ("invalid table header\nexpected ..."): one line each.
        let mut reason = inner.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ");
        if reason.is_empty() {
            // TOML says nothing of a stray carriage return (found by the fuzzer).
            reason = format!("not valid TOML here ({:?})", inner.message());
        }
        ConfigError::Parse { file: PathBuf::from(file), key, line, reason }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(replace: &str, by: &str) -> String {
        let text = crate::EMBEDDED_ARM_TOML;
        assert!(text.contains(replace), "fixture text {replace:?} not in arm.toml");
        text.replacen(replace, by, 1)
    }

    #[test]
    fn the_embedded_file_is_valid_and_has_the_papers_figures() {
        let c = ArmConfig::embedded_default();
        assert_eq!(c.kinematics.model_k_deg_per_deg, 0.104);
        assert_eq!(c.geometry.length_max_m, 1.2);
        assert_eq!(c.pressure.burst_psi, 18.0);
        assert_eq!(c.pressure.operating_limit_psi, 10.0);
    }

    #[test]
    fn an_unknown_key_names_file_key_and_line() {
        let text = with("burst_psi = 18.0", "burst_psi = 18.0\nbrust_psi = 3.0");
        let e = ArmConfig::from_toml_str(&text, Path::new("my.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("my.toml:"), "{msg}");
        assert!(msg.contains("pressure"), "{msg}");
        assert!(msg.contains("unknown field `brust_psi`"), "{msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
    }

    #[test]
    fn an_out_of_range_value_names_the_key_and_why() {
        let text = with("operating_limit_psi = 10.0", "operating_limit_psi = 25.0");
        let e = ArmConfig::from_toml_str(&text, Path::new("arm.toml")).unwrap_err();
        assert_eq!(e.key(), Some("pressure.operating_limit_psi"));
        assert!(e.to_string().contains("out of range"), "{e}");
    }

    #[test]
    fn a_negative_integral_band_names_its_key_and_an_absent_one_is_none() {
        let text = with("integral_band_deg = 3.0", "integral_band_deg = -1.0");
        let e = ArmConfig::from_toml_str(&text, Path::new("arm.toml")).unwrap_err();
        assert_eq!(e.key(), Some("control.integral_band_deg"), "{e}");
        let text = with("integral_band_deg = 3.0", "");
        let c = ArmConfig::from_toml_str(&text, Path::new("arm.toml")).unwrap();
        assert_eq!(c.control.integral_band_deg, None);
        assert_eq!(ArmConfig::embedded_default().control.integral_band_deg, Some(3.0));
    }

    #[test]
    fn a_wrong_type_names_the_key() {
        let text = with("kp = 10.0", "kp = \"fast\"");
        let e = ArmConfig::from_toml_str(&text, Path::new("arm.toml")).unwrap_err();
        assert_eq!(e.key(), Some("control.length_pid.kp"), "{e}");
    }

    #[test]
    fn a_missing_file_says_which() {
        let e = ArmConfig::load(Path::new("/nonexistent/arm.toml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/arm.toml: cannot read"), "{e}");
    }
}
