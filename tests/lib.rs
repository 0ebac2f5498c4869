//! Helpers shared by vinebank's integration tests.

pub mod deployment;
pub mod hosts;
pub mod rrd;
pub mod sim;

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

/// Path of the `vinebank` binary, built once per test process with the same
/// profile as the tests.
///
/// # Panics
/// If the binary cannot be built.
#[must_use]
pub fn vinebank_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
        let run = escargot::CargoBuild::new()
            .manifest_path(manifest)
            .package("vinebank")
            .bin("vinebank")
            .current_release()
            .run()
            .unwrap_or_else(|e| panic!("cannot build the vinebank binary: {e}"));
        run.path().to_path_buf()
    })
    .clone()
}

/// Runs `vinebank` with arguments.
///
/// # Panics
/// If the process cannot be started.
#[must_use]
pub fn vinebank(args: &[&str]) -> Output {
    Command::new(vinebank_bin()).args(args).output().expect("start vinebank")
}

/// Stdout as JSON.
///
/// # Panics
/// If the output is not JSON.
#[must_use]
pub fn json_stdout(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {text}"))
}
