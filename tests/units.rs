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

#[test]
fn systemd_accepts_every_unit() {
    if Command::new("systemd-analyze").arg("--version").output().is_err() {
        assert!(std::env::var_os("CI").is_none(), "systemd-analyze is missing (.ci/run installs systemd)");
        eprintln!("skipped: systemd-analyze is not installed");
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
