//! The systemd units in `deploy/systemd/` as systemd reads them, and their
//! command lines as the binary parses them.

use std::path::Path;
use std::process::Command;
use vinebank_tests::vinebank_bin;

fn units() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/systemd");
    let mut v: Vec<(String, String)> = std::fs::read_dir(&dir)
        .expect("deploy/systemd")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "service"))
        .map(|p| {
            (p.file_name().expect("a unit file has a name").to_string_lossy().into_owned(), std::fs::read_to_string(&p).expect("unit"))
        })
        .collect();
    v.sort();
    v
}

fn exec_start(text: &str) -> String {
    text.lines().find_map(|l| l.strip_prefix("ExecStart=")).expect("ExecStart").to_owned()
}

#[test]
fn every_unit_keeps_iceoryx2s_shared_memory_and_logs_to_the_journal() {
    let units = units();
    assert!(units.len() >= 6, "{:?}", units.iter().map(|u| &u.0).collect::<Vec<_>>());
    for (name, text) in &units {
        assert!(text.contains("StandardError=journal"), "{name}: logs to the journal");
        if name != "vinebank-router.service" {
            // Removing IPC objects or a private /tmp would pull iceoryx2's
            // shared memory from under a running bank.
            assert!(text.contains("RemoveIPC=no") && text.contains("PrivateTmp=no"), "{name}");
            assert!(!text.contains("PrivateTmp=yes") && !text.contains("RemoveIPC=yes"), "{name}");
        }
    }
}

/// The value of `key` in a unit (its last setting), if set.
fn setting<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines().filter_map(|l| l.strip_prefix(key)?.strip_prefix('=')).next_back()
}

#[test]
fn every_unit_runs_as_a_user_of_its_own_with_no_new_privileges_and_a_read_only_system() {
    for (name, text) in units() {
        let user = setting(&text, "User").unwrap_or_else(|| panic!("{name}: no User= (it would run as root)"));
        assert!(user != "root" && !user.is_empty(), "{name}: User={user}");
        // The router holds the TLS key and the dictionary: not the bank processes' user.
        assert_eq!(user == "vinebank-router", name == "vinebank-router.service", "{name}: User={user}");
        for (key, value) in [("NoNewPrivileges", "yes"), ("ProtectSystem", "strict"), ("ProtectHome", "yes"), ("UMask", "0077")] {
            assert_eq!(setting(&text, key), Some(value), "{name}: {key}");
        }
        let caps = setting(&text, "CapabilityBoundingSet").unwrap_or_else(|| panic!("{name}: every capability kept"));
        let expected = if name == "vinebank-agent@.service" { "CAP_SYS_NICE" } else { "" };
        assert_eq!(caps, expected, "{name}: capabilities");
    }
    let sysusers = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/systemd/vinebank.sysusers.conf"))
        .expect("deploy/systemd/vinebank.sysusers.conf");
    for user in ["u vinebank ", "u vinebank-router ", "m vinebank dialout"] {
        assert!(sysusers.lines().any(|l| l.starts_with(user)), "sysusers: {user}");
    }
}

/// Whether `systemd-analyze` is here; missing, a test is skipped, but fails under CI.
fn have_systemd_analyze() -> bool {
    if Command::new("systemd-analyze").arg("--version").output().is_ok() {
        return true;
    }
    assert!(std::env::var_os("CI").is_none(), "systemd-analyze is missing (.ci/run installs systemd)");
    eprintln!("skipped: systemd-analyze is not installed");
    false
}

#[test]
fn systemd_rates_every_unit_ok_for_exposure() {
    if !have_systemd_analyze() {
        return;
    }
    // systemd-analyze security's 0 (locked down) to 10 (no protection)
    // scale; the shipped units measured 1.5 to 2.4 (9.2 to 9.6 before).
    const MOST_EXPOSED: f64 = 3.0;
    let dir = tempfile::tempdir().expect("temp dir");
    for (name, text) in units() {
        let name = name.replace("@.service", "@0.service");
        let p = dir.path().join(&name);
        std::fs::write(&p, text).expect("write unit");
        let out = Command::new("systemd-analyze").args(["security", "--offline=true", "--no-pager"]).arg(&p).output().expect("run");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let level = stdout
            .lines()
            .find_map(|l| l.split("Overall exposure level for ").nth(1)?.split(": ").nth(1)?.split_whitespace().next()?.parse::<f64>().ok())
            .unwrap_or_else(|| panic!("{name}: no exposure level in {stdout}{}", String::from_utf8_lossy(&out.stderr)));
        assert!(level <= MOST_EXPOSED, "{name}: exposure {level} (at most {MOST_EXPOSED})");
    }
}

#[test]
fn systemd_accepts_every_unit() {
    if !have_systemd_analyze() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let bin = vinebank_bin();
    let mut paths = Vec::new();
    for (name, text) in units() {
        // Templates are checked as instance 0.
        let name = name.replace("@.service", "@0.service");
        let p = dir.path().join(&name);
        std::fs::write(&p, text.replace("/usr/local/bin/vinebank", &bin.display().to_string())).expect("write unit");
        paths.push(p);
    }
    let out = Command::new("systemd-analyze").arg("verify").args(&paths).output().expect("systemd-analyze");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && stderr.trim().is_empty(), "systemd-analyze verify: {stderr}");
}

#[test]
fn every_units_command_line_is_one_the_binary_takes() {
    for (name, text) in units() {
        let line =
            exec_start(&text).replace("%i", "0").replace("${DRIVER}", "sim").replace("/etc/vinebank/bank.toml", "/nonexistent/bank.toml");
        let mut words = line.split_whitespace();
        assert_eq!(words.next(), Some("/usr/local/bin/vinebank"), "{name}");
        let out = Command::new(vinebank_bin()).args(words).output().expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        // It parses, gets as far as reading the config, and says which file.
        assert!(!out.status.success() && stderr.contains("/nonexistent/bank.toml"), "{name}: {stderr}");
        assert!(!stderr.contains("Usage:"), "{name}: clap refused the command line: {stderr}");
    }
}
