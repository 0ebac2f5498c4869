//! The table of invalid configs: every case must name its file, the key at
//! fault and the reason (the rule "bad input gets a clear error").

use crate::{ArmConfig, BankConfig, ConfigError};
use std::path::Path;

/// One broken config: `find` replaced by `with` in the embedded file.
struct Case {
    find: &'static str,
    with: &'static str,
    key: &'static str,
    reason: &'static str,
}

const fn case(find: &'static str, with: &'static str, key: &'static str, reason: &'static str) -> Case {
    Case { find, with, key, reason }
}

/// Broken bank files, from `config/bank-4.toml`.
const BANK_CASES: &[Case] = &[
    case("name = \"bank-4\"", "name = \"bank 4\"", "name", "must be letters"),
    case("name = \"bank-4\"", "name = \"\"", "name", "must be letters"),
    case("state_rate_hz = 50.0", "state_rate_hz = 5000.0", "state_rate_hz", "out of range"),
    case("heartbeat_period_s = 0.5", "heartbeat_period_s = -0.5", "heartbeat_period_s", "positive"),
    case("heartbeat_period_s = 0.5", "heartbeat_period_s = nan", "heartbeat_period_s", "positive"),
    case("heartbeat_period_s = 0.5", "heartbeat_period_s = \"often\"", "heartbeat_period_s", "invalid type"),
    case("heartbeat_period_s = 0.5", "heartbeat_perod_s = 0.5", "", "unknown field `heartbeat_perod_s`"),
    case("row_length_m = 12.0", "row_length_m = 0.0", "orchard.row_length_m", "positive"),
    case("canopy_depth_m = 0.6", "canopy_depth_m = -0.6", "orchard.canopy_depth_m", "zero or more"),
    case("apples_per_tree = 24.0", "apples_per_tree = 1e9", "orchard.apples_per_tree", "out of range"),
    case("fruit_zone_z_m = [0.5, 3.2]", "fruit_zone_z_m = [3.2, 0.5]", "orchard.fruit_zone_z_m", ""),
    case("apple_diameter_m = [0.07, 0.09]", "apple_diameter_m = [0.0, 0.09]", "orchard.apple_diameter_m", ""),
    case("apple_mass_kg = [0.15, 0.3]", "apple_mass_kg = [0.3, 0.15]", "orchard.apple_mass_kg", ""),
    case("apple_mass_kg = [0.15, 0.3]", "apple_mass_kg = [0.15]", "orchard.apple_mass_kg", "invalid length"),
    case("grasp_failure_rate = 0.03", "grasp_failure_rate = 1.5", "orchard.grasp_failure_rate", "out of range"),
    case("position_noise_m = 0.004", "position_noise_m = -1.0", "vision.position_noise_m", "zero or more"),
    case("miss_rate = 0.02", "miss_rate = 2.0", "vision.miss_rate", "out of range"),
    case("view_x_m = [-0.5, 2.5]", "view_x_m = [2.5, -0.5]", "vision.view_x_m", "[low, high]"),
    case("view_x_m = [-0.5, 2.5]", "view_x_m = [-0.5, 1.5]", "vision.view_x_m", "short of the front column's reach"),
    case(
        "[platform]",
        "[catcher]\nmax_drop_m = 0.0\nbelow_collars_m = 0.6\nclear_of_canopy_m = 0.05\n\n[platform]",
        "catcher.max_drop_m",
        "out of range",
    ),
    case(
        "[platform]",
        "[catcher]\nmax_drop_m = 0.3\nbelow_collars_m = -1.0\nclear_of_canopy_m = 0.05\n\n[platform]",
        "catcher.below_collars_m",
        "out of range",
    ),
    case("[platform]", "[catcher]\nmax_drop = 0.3\n\n[platform]", "catcher", "unknown field `max_drop`"),
    case("[platform]", "[transport]\nfragment_max_age_ms = 10\n\n[platform]", "transport.fragment_max_age_ms", "out of range"),
    case("[platform]", "[transport]\npublishers_tracked = 2\n\n[platform]", "transport.publishers_tracked", "out of range"),
    case("[platform]", "[transport]\ninbox_max_bytes = 1000\n\n[platform]", "transport.inbox_max_bytes", "so the largest message fits"),
    case("[platform]", "[transport]\ninbox_max_samples = 10\n\n[platform]", "transport.inbox_max_samples", "out of range"),
    // Five rows of arms (collar heights 0.9, 1.25, 1.6, 2.1, 2.45 m): one belt each, at most four modelled.
    case(
        "[platform]",
        "[catcher]\nmax_drop_m = 0.3\nbelow_collars_m = 0.3\nclear_of_canopy_m = 0.05\n\n\
         [[arms]]\nid = 4\nposition_m = [-0.55, 0.45, 0.9]\nyaw_deg = 90.0\nelevation_deg = 0.0\n\n\
         [[arms]]\nid = 5\nposition_m = [0.55, 0.45, 1.6]\nyaw_deg = 90.0\nelevation_deg = 0.0\n\n\
         [[arms]]\nid = 6\nposition_m = [-0.55, 0.45, 2.1]\nyaw_deg = 90.0\nelevation_deg = 0.0\n\n[platform]",
        "catcher",
        "stand in 5 rows",
    ),
    case("accel_mps2 = 0.5", "accel_mps2 = 0.0", "platform.accel_mps2", "out of range"),
    case("mode = \"stop-and-go\"", "mode = \"hover\"", "platform.mode", "unknown variant `hover`"),
    case("speed_mps = 0.25", "speed_mps = 0.0", "platform.speed_mps", "positive"),
    case("dwell_s = 36.0", "dwell_s = -1.0", "platform.dwell_s", "zero or more"),
    case("end_x_m = 13.5", "end_x_m = -3.0", "platform.end_x_m", "must be past platform.start_x_m"),
    case("odometry_rate_hz = 50.0", "odometry_rate_hz = 0.0", "platform.odometry_rate_hz", "out of range"),
    case("max_failures = 3", "max_failures = 0", "coordinator.max_failures", "at least 1"),
    case("max_failures = 3", "max_failures = -3", "coordinator.max_failures", "invalid value"),
    case("period_s = 0.01 ", "period_s = 0.0 ", "coordinator.period_s", "out of range"),
    case("policy = \"best\"", "policy = \"fastest\"", "coordinator.policy", "fastest"),
    case("interference_gap_m = 0.15", "interference_gap_m = 9.0", "coordinator.interference_gap_m", "out of range"),
    case("max_clock_offset_ms = 50", "max_clock_offset_ms = 0", "coordinator.max_clock_offset_ms", "positive"),
    case(
        "max_clock_offset_ms = 50",
        "max_clock_offset_ms = 50\nmax_apples_per_message = 0",
        "coordinator.max_apples_per_message",
        "at least 1",
    ),
    case(
        "max_clock_offset_ms = 50",
        "max_clock_offset_ms = 50\nmax_pending_detections = 10",
        "coordinator.max_pending_detections",
        "one whole message",
    ),
    case("max_clock_offset_ms = 50", "max_clock_offset_ms = 50\nmax_book_apples = 1000", "coordinator.max_book_apples", "what may wait"),
    case("coordinator_watchdog_s = 2.0", "coordinator_watchdog_s = 0.0", "deploy.coordinator_watchdog_s", "out of range"),
    case("[zenoh]\n", "[zenoh]\nfile = 3\n", "zenoh.file", "path string"),
    case("[platform]", "[[operators]]\nname = \"ana\"\npublic_key = \"abc\"\n\n[platform]", "operators[0].public_key", "64 hex digits"),
    case(
        "[platform]",
        "[[operators]]\nname = \"ana\"\npublic_key = \"0000000000000000000000000000000000000000000000000000000000000000\"\n\n\
         [[operators]]\nname = \"ana\"\npublic_key = \"0000000000000000000000000000000000000000000000000000000000000000\"\n\n[platform]",
        "operators[1].public_key",
        "named twice",
    ),
    case("[platform]", "[[operators]]\nname = \"ana\"\n\n[platform]", "operators", "missing field `public_key`"),
    case("id = 1\n", "id = 0\n", "arms.id", "unique"),
    case("id = 1\n", "id = 70000\n", "arms", "invalid value"),
    case("yaw_deg = 90.0", "yaw_deg = inf", "arms[0]", "finite"),
    case("gripper_mass_kg = 0.45", "gripper_mass_kg = -0.45", "tip.gripper_mass_kg", "zero or more"),
    case("id = 2\n", "id = 2\noverrides = { pressure = { operating_psi = 50.0 } }\n", "pressure.operating_psi", "arm 2"),
    case("[orchard]", "[orchard", "", "invalid table header"),
    case("[vision]\n", "[vision]\n\"\" = 1\n", "vision.\"\"", "unknown field"),
    case("name = \"bank-4\"", "name = \"bank-4\"\n\"\" = 1", "\"\"", "unknown field"),
];

/// Broken arm files, from `config/arm.toml`.
const ARM_CASES: &[Case] = &[
    case("length_max_m = 1.2 ", "length_max_m = -1.2 ", "geometry.length_max_m", "positive"),
    case("max_pitch_deg = 60.0", "max_pitch_deg = 120.0", "geometry.max_pitch_deg", "out of range"),
    case("model_k_deg_per_deg = 0.104", "model_k_deg_per_deg = 0.0", "kinematics.model_k_deg_per_deg", "out of range"),
    case("speed_max_dps = 720.0", "speed_max_dps = nan", "steering_motors.speed_max_dps", "positive"),
    case("initial_length_m = 0.3", "initial_length_m = 3.0", "length_drive.initial_length_m", "out of range"),
    case("operating_limit_psi = 10.0", "operating_limit_psi = 25.0", "pressure.operating_limit_psi", "out of range"),
    case("grow_psi = 10.0", "grow_psi = 0.5", "pressure.grow_psi", "out of range"),
    case("carry_margin = 1.1", "carry_margin = 0.9", "pressure.carry_margin", "out of range"),
    case("burst_psi = 18.0", "burst_psi = 18.0\nbrust_psi = 3.0", "pressure", "unknown field `brust_psi`"),
    case("kp = 10.0", "kp = \"fast\"", "control.length_pid.kp", "invalid type"),
    case("integral_band_deg = 3.0", "integral_band_deg = -1.0", "control.integral_band_deg", ""),
    case("[geometry]", "[geometry]\n[geometry]", "", "duplicate"),
];

/// Parses one case and checks its error; `Err` says what is wrong with it.
fn check(case: &Case, original: &str, file: &str, parse: &dyn Fn(&str, &Path) -> Result<(), ConfigError>) -> Result<(), String> {
    if !original.contains(case.find) {
        return Err(format!("{:?} is not in the embedded file", case.find));
    }
    let text = original.replacen(case.find, case.with, 1);
    let Err(e) = parse(&text, Path::new(file)) else { return Err("accepted".into()) };
    let msg = e.to_string();
    let key = e.key().unwrap_or("");
    if !msg.starts_with(file) {
        return Err(format!("does not name the file: {msg}"));
    }
    if !(key.ends_with(case.key) || msg.contains(case.key)) || key.is_empty() {
        return Err(format!("key {key:?}, expected {:?}: {msg}", case.key));
    }
    if !msg.contains(case.reason) {
        return Err(format!("reason lacks {:?}: {msg}", case.reason));
    }
    if msg.contains('\n') {
        return Err(format!("not one line: {msg}"));
    }
    Ok(())
}

#[test]
fn every_invalid_bank_in_the_table_names_file_key_and_reason() {
    let parse = |t: &str, f: &Path| BankConfig::from_toml_str(t, f).map(|_| ());
    let failures: Vec<String> = BANK_CASES
        .iter()
        .filter_map(|c| {
            check(c, crate::EMBEDDED_BANK_TOML, "farm/bank.toml", &parse).err().map(|e| format!("{:?} -> {:?}: {e}", c.find, c.with))
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_invalid_arm_in_the_table_names_file_key_and_reason() {
    let parse = |t: &str, f: &Path| ArmConfig::from_toml_str(t, f).map(|_| ());
    let failures: Vec<String> = ARM_CASES
        .iter()
        .filter_map(|c| {
            check(c, crate::EMBEDDED_ARM_TOML, "farm/arm.toml", &parse).err().map(|e| format!("{:?} -> {:?}: {e}", c.find, c.with))
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
