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
        let mut build = escargot::CargoBuild::new().manifest_path(manifest);
        // Cargo gives a test process the tests package's own `CARGO_PKG_*`
        // and `CARGO_MANIFEST_*` variables. A build script that declares
        // them with `rerun-if-env-changed` (ring's does) then sees them
        // change between a shell's `cargo` and this nested one, and every
        // crate above it (rustls, the Zenoh links, Rerun's network crates)
        // was rebuilt on each `cargo test`, then again by the next shell
        // build: about 80 s a run. The nested build gets a shell's view.
        for (key, _) in std::env::vars_os() {
            let key = key.to_string_lossy();
            if is_set_by_cargo_for_this_package(&key) {
                build = build.env_remove(key.as_ref());
            }
        }
        let run = build
            .package("vinebank")
            .bin("vinebank")
            .current_release()
            .run()
            .unwrap_or_else(|e| panic!("cannot build the vinebank binary: {e}"));
        run.path().to_path_buf()
    })
    .clone()
}

/// Whether `key` is one of the variables Cargo sets for the package whose
/// test is running (not one the user set for every build, such as
/// `CARGO_TARGET_DIR` or `CARGO_HOME`).
fn is_set_by_cargo_for_this_package(key: &str) -> bool {
    key.starts_with("CARGO_PKG_")
        || key.starts_with("CARGO_MANIFEST_")
        || key.starts_with("CARGO_BIN_")
        || matches!(key, "CARGO_CRATE_NAME" | "CARGO_PRIMARY_PACKAGE" | "CARGO_TARGET_TMPDIR")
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

/// An error with every cause after it, `context: cause: ...`, as the
/// binary prints one (`{e:#}`).
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Whether `python3` can import the Zenoh client (`eclipse-zenoh`), which
/// the Python interop tests and the ACL checker need (`.ci/run` installs it).
#[must_use]
pub fn python_with_zenoh() -> bool {
    std::process::Command::new("python3").args(["-c", "import zenoh"]).output().is_ok_and(|o| o.status.success())
}
