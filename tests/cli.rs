//! The command line as a user (or another tool) runs it.

use std::io::Write;
use vinebank_tests::{json_stdout, vinebank};

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A temporary copy of the embedded arm.toml with one text replaced.
fn arm_toml_with(replace: &str, by: &str) -> tempfile::NamedTempFile {
    let text = vinebank_config::EMBEDDED_ARM_TOML.replacen(replace, by, 1);
    let mut file = tempfile::NamedTempFile::new().expect("a temporary file");
    file.write_all(text.as_bytes()).expect("writing the temporary arm.toml");
    file
}

fn assert_one_clear_error(out: &std::process::Output, must_mention: &str) {
    assert!(!out.status.success(), "expected failure, got success: {}", String::from_utf8_lossy(&out.stdout));
    let err = stderr(out);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one error line, got: {err:?}");
    assert!(lines[0].starts_with("error"), "{err}");
    assert!(err.contains(must_mention), "error should mention {must_mention:?}: {err}");
}

#[test]
fn model_forward_prints_the_documented_keys() {
    let out = vinebank(&["model", "forward", "--phi-deg", "100,100,0"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json_stdout(&out);
    assert!((v["pitch_deg"].as_f64().unwrap() - 10.4).abs() < 1e-9, "{v}");
    assert!((v["rotation_deg"].as_f64().unwrap() - 60.0).abs() < 1e-9, "{v}");
    assert_eq!(v["sector"], 1);
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 3, "{v}");
}

#[test]
fn model_inverse_round_trips_through_forward() {
    let out = vinebank(&["model", "inverse", "--pitch-deg", "30", "--rotation-deg", "300", "--k", "0.1"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json_stdout(&out);
    assert_eq!(v["sector"], 3);
    let phi: Vec<f64> = v["phi_deg"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(phi.len(), 3);
    assert_eq!(phi[1], 0.0, "motor 2 is released in S3");
    let arg = format!("{},{},{}", phi[0], phi[1], phi[2]);
    let back = json_stdout(&vinebank(&["model", "forward", "--phi-deg", &arg, "--k", "0.1"]));
    assert!((back["pitch_deg"].as_f64().unwrap() - 30.0).abs() < 1e-9, "{back}");
    assert!((back["rotation_deg"].as_f64().unwrap() - 300.0).abs() < 1e-9, "{back}");
}

#[test]
fn three_motors_pulling_is_one_clear_error() {
    assert_one_clear_error(&vinebank(&["model", "forward", "--phi-deg", "1,2,3"]), "all three motors");
}

#[test]
fn bad_cli_input_is_one_clear_error() {
    assert_one_clear_error(&vinebank(&["model", "forward", "--phi-deg", "1,x,3"]), "--phi-deg");
    assert_one_clear_error(&vinebank(&["model", "inverse", "--pitch-deg", "120", "--rotation-deg", "0"]), "pitch");
    assert_one_clear_error(&vinebank(&["model", "inverse", "--pitch-deg", "10", "--rotation-deg", "0", "--k", "-1"]), "--k");
    assert_one_clear_error(&vinebank(&["step-response", "--target", "2.0,0,0"]), "too far");
    assert_one_clear_error(&vinebank(&["step-response", "--target", "0.8,0.1,0.1", "--pressure-psi", "15"]), "--pressure-psi");
    assert_one_clear_error(&vinebank(&["frobnicate"]), "frobnicate");
    assert_one_clear_error(&vinebank(&["sim", "--kill-arm", "1"]), "ARM@SECONDS");
    assert_one_clear_error(&vinebank(&["sim", "--kill-arm", "1@-3"]), "at or after 0");
    assert_one_clear_error(&vinebank(&["sim", "--kill-arm", "9@10"]), "no arm 9");
}

#[test]
fn bad_config_is_one_clear_error_naming_file_and_key() {
    let file = arm_toml_with("burst_psi = 18.0", "burst_psi = -4.0");
    let path = file.path().to_str().unwrap().to_owned();
    let out = vinebank(&["--arm-config", &path, "model", "forward", "--phi-deg", "1,0,0"]);
    assert_one_clear_error(&out, "pressure.burst_psi");
    assert!(stderr(&out).contains(&path), "{}", stderr(&out));

    let out = vinebank(&["--arm-config", "/no/such/arm.toml", "spec"]);
    assert_one_clear_error(&out, "/no/such/arm.toml");
}

#[test]
fn step_response_json_has_the_documented_keys_and_csv_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("traj.csv");
    let out = vinebank(&["step-response", "--target", "0.7,0.3,0.3", "--json", "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json_stdout(&out);
    for key in ["settling_time_s", "steady_state_error_m", "steady_state_error_pitch_deg", "steady_state_error_rotation_deg", "overshoot_m"]
    {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert!(v["settling_time_s"].as_f64().is_some_and(|t| t > 0.0 && t < 6.0), "{v}");
    assert!(v["steady_state_error_m"].as_f64().unwrap() < 0.02, "{v}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("t_s,x_m,y_m,z_m"));
    assert!(lines.count() > 500, "trajectory too short");
}

#[test]
fn step_response_that_never_settles_reports_null() {
    // Just below motor 1 at low pressure: the paper's scheme cannot hold it.
    let (x, y, z) = (
        1.12 * 30f64.to_radians().cos(),
        1.12 * 30f64.to_radians().sin() * 350f64.to_radians().cos(),
        1.12 * 30f64.to_radians().sin() * 350f64.to_radians().sin(),
    );
    let target = format!("{x},{y},{z}");
    let out = vinebank(&["step-response", "--target", &target, "--pressure-psi", "3", "--duration-s", "15", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v = json_stdout(&out);
    assert!(v["settling_time_s"].is_null(), "{v}");
    assert!(v["steady_state_error_rotation_deg"].as_f64().unwrap() > 10.0, "{v}");
}

#[test]
fn spec_json_is_a_list_of_rows_with_measured_figures() {
    let out = vinebank(&["spec", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rows = json_stdout(&out);
    let rows = rows.as_array().expect("a list");
    assert!(rows.len() >= 10);
    for r in rows {
        for key in ["name", "paper", "simulated", "unit"] {
            assert!(r.get(key).is_some(), "row without {key}: {r}");
        }
        assert!(!r["simulated"].is_null(), "a figure was not measured: {r}");
    }
    // Each figure says whether it is a calibrated input read back or emerges.
    let kinds: Vec<&str> = rows.iter().map(|r| r["kind"].as_str().expect("a kind")).collect();
    assert!(kinds.iter().all(|k| *k == "calibrated" || *k == "emergent"), "{kinds:?}");
    assert!(kinds.contains(&"calibrated") && kinds.contains(&"emergent"), "{kinds:?}");
    let by_name = |start: &str| rows.iter().find(|r| r["name"].as_str().unwrap().starts_with(start)).unwrap_or_else(|| panic!("{start}"));
    assert_eq!(by_name("extension speed at 8 psi")["kind"], "calibrated");
    assert_eq!(by_name("whole pick cycle")["kind"], "emergent");
    assert_eq!(by_name("whole pick cycle")["paper"], 2.0, "the paper's 2 s is a whole-pick target");
    // Emergent speeds: a lower pressure grows slower, a heavier tip does not reel in faster.
    let speed = |start: &str| by_name(start)["simulated"].as_f64().unwrap_or_else(|| panic!("{start}"));
    assert!(speed("extension speed at 5 psi") < speed("extension speed at 8 psi"));
    assert!(speed("retraction speed at 8 psi, 0.45 kg gripper") <= speed("retraction speed at 8 psi") + 1e-9);
    let band = rows.iter().find(|r| r["name"].as_str().unwrap().starts_with("rotation band")).expect("band row");
    let b = band["simulated"].as_array().expect("[low, high]");
    assert_eq!(b.len(), 2);
    let text = vinebank(&["spec"]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("extension speed at 8 psi"));
}

#[test]
fn sim_writes_a_report_with_the_documented_keys() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r.json");
    let out = vinebank(&["sim", "--arms", "2", "--duration-s", "40", "--seed", "3", "--quiet", "--report", report.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("apples per hour") && stdout.contains("reachable"), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for key in [
        "seed",
        "arms",
        "sim_duration_s",
        "wall_time_s",
        "sim_speed_x",
        "apples_total",
        "apples_reachable",
        "apples_picked",
        "apples_missed",
        "apples_failed",
        "apples_per_hour",
        "mean_cycle_s",
        "double_picks",
        "per_arm",
    ] {
        assert!(v.get(key).is_some(), "report without {key}: {v}");
    }
    assert_eq!(v["arms"], 2);
    assert_eq!(v["double_picks"], 0);
    for a in v["per_arm"].as_array().unwrap() {
        for key in ["arm", "picks", "utilisation", "mean_cycle_s"] {
            assert!(a.get(key).is_some(), "per_arm entry without {key}: {a}");
        }
    }
}

#[test]
fn sim_lays_arms_out_on_the_orchard_of_the_bank_file_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    // bank-8's file with a short, sparse row: what --arms keeps of it shows in the fruit.
    let bank8 = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/bank-8.toml")).unwrap();
    let short = bank8.replace("row_length_m = 12.0", "row_length_m = 2.0").replace("apples_per_tree = 24.0", "apples_per_tree = 3.0");
    assert_ne!(short, bank8, "the edits took");
    let file = dir.path().join("short.toml");
    std::fs::write(&file, short).unwrap();
    let run = |extra: &[&str]| -> serde_json::Value {
        let report = dir.path().join("r.json");
        let mut args = vec![
            "sim",
            "--config",
            file.to_str().unwrap(),
            "--duration-s",
            "1",
            "--seed",
            "3",
            "--quiet",
            "--report",
            report.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = vinebank(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap()
    };
    let as_filed = run(&[]);
    let three = run(&["--arms", "3"]);
    assert_eq!(as_filed["arms"], 8);
    assert_eq!(three["arms"], 3);
    assert_eq!(three["apples_total"], as_filed["apples_total"], "the same orchard: {three} against {as_filed}");
    assert!(three["apples_total"].as_u64().unwrap() < 20, "the file's short row, not the default one: {three}");
}

#[test]
fn sim_rejects_bad_options_with_one_line() {
    assert_one_clear_error(&vinebank(&["sim", "--arms", "0"]), "--arms");
    assert_one_clear_error(&vinebank(&["sim", "--duration-s", "-3"]), "--duration-s");
    assert_one_clear_error(&vinebank(&["sim", "--config", "/no/such/bank.toml"]), "/no/such/bank.toml");
}

#[test]
fn sim_takes_the_arm_file_from_arm_config() {
    let file = arm_toml_with("burst_psi = 18.0", "burst_psi = -1.0");
    let path = file.path().to_str().unwrap().to_owned();
    let out = vinebank(&["--arm-config", &path, "sim", "--quiet", "--duration-s", "5"]);
    assert_one_clear_error(&out, &path);
    assert!(stderr(&out).contains("pressure.burst_psi"), "{}", stderr(&out));
}

/// `vinebank bench replan` with a small load: quick in a debug build.
const SMALL_REPLAN: [&str; 6] = ["--apples", "40", "--arms", "2", "--rounds", "20"];

#[test]
fn every_benchmark_is_a_bench_subcommand_and_the_old_names_still_run_with_a_note() {
    let new = vinebank(&[&["bench", "replan", "--json"][..], &SMALL_REPLAN].concat());
    assert!(new.status.success(), "{}", stderr(&new));
    assert!(!stderr(&new).contains("note:"), "the new name says nothing: {}", stderr(&new));
    let old = vinebank(&[&["bench-replan", "--json"][..], &SMALL_REPLAN].concat());
    assert!(old.status.success(), "{}", stderr(&old));
    assert!(stderr(&old).contains("`vinebank bench-replan` is now `vinebank bench replan`"), "{}", stderr(&old));
    // The same figures but timing: the same apples, the same rounds.
    let (new, old) = (json_stdout(&new), json_stdout(&old));
    assert_eq!(new["apples"], 40, "{new}");
    assert_eq!(new["apples_reachable"], old["apples_reachable"], "{new} / {old}");
    assert_eq!(new["rows"][0]["replans"], old["rows"][0]["replans"], "{new} / {old}");
    // Every benchmark is listed under `bench`; the old names are hidden from the top level.
    let help = String::from_utf8_lossy(&vinebank(&["bench", "--help"]).stdout).into_owned();
    for sub in ["sim", "net", "serial", "replan", "plan"] {
        assert!(help.lines().any(|l| l.trim_start().starts_with(sub)), "`bench --help` lacks {sub}: {help}");
    }
    let top = String::from_utf8_lossy(&vinebank(&["--help"]).stdout).into_owned();
    for old in ["bench-net", "plan-bench", "bench-replan"] {
        assert!(!top.contains(old), "`--help` still lists {old}: {top}");
    }
}

#[test]
fn a_bare_bench_takes_the_simulation_benchmarks_arguments() {
    assert_one_clear_error(&vinebank(&["bench", "--arms", "0", "--sim-s", "1", "--repeats", "1"]), "--arms 0");
    assert_one_clear_error(&vinebank(&["bench", "sim", "--arms", "0", "--sim-s", "1", "--repeats", "1"]), "--arms 0");
}

#[test]
fn a_bank_off_loopback_without_tls_and_credentials_is_refused_unless_insecure() {
    let dir = tempfile::tempdir().unwrap();
    let bank = dir.path().join("far.toml");
    let text = vinebank_config::EMBEDDED_BANK_TOML.replacen("tcp/127.0.0.1:7447", "tcp/10.231.9.9:7447", 1);
    assert_ne!(text, vinebank_config::EMBEDDED_BANK_TOML, "the embedded bank names its router");
    std::fs::write(&bank, text).unwrap();
    for command in [&["status"][..], &["router"], &["estop", "--audit-log", "/dev/null"]] {
        let mut args = command.to_vec();
        args.extend(["--config", bank.to_str().unwrap()]);
        let out = vinebank(&args);
        assert_one_clear_error(&out, "tcp/10.231.9.9:7447 is not on this host");
        let err = stderr(&out);
        assert!(err.contains("far.toml") && err.contains("connect.endpoints") && err.contains("--insecure"), "{command:?}: {err}");
    }
}
