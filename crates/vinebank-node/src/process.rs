//! Who this process is: its epoch (its start time, a new one per start)
//! and how many times it has started, and where its one-line notices go.
//!
//! The start count lives in a file per process (`<dir>/<bank>-<process>.starts`,
//! `dir` from `VINEBANK_STATE_DIR`, else the system's temporary directory,
//! which is emptied at boot): each start adds one. So the count holds
//! whoever restarts the process, `vinebank up` or systemd.

use std::path::{Path, PathBuf};

/// The environment variable that names the directory of start counts.
pub const STATE_DIR_ENV: &str = "VINEBANK_STATE_DIR";

/// A process's identity on the wire.
#[derive(Debug, Clone, Copy)]
pub struct ProcessInfo {
    /// Its start, us since the Unix epoch (heartbeats and assignments carry it).
    pub epoch_us: u64,
    /// How many times it has started (1 the first time).
    pub starts: u32,
    /// Where a runner's one-line notices go (another wire version heard, ...).
    pub say: fn(&str),
}

impl Default for ProcessInfo {
    /// Started now, for the first time; notices on stderr.
    fn default() -> Self {
        Self { epoch_us: epoch_now_us(), starts: 1, say: say_on_stderr }
    }
}

impl ProcessInfo {
    /// This process, named `process` in bank `bank`: counts this start.
    /// A start count that cannot be kept (no writable directory) is 1.
    #[must_use]
    pub fn started(bank: &str, process: &str) -> Self {
        let dir = std::env::var_os(STATE_DIR_ENV).map_or_else(|| std::env::temp_dir().join("vinebank-state"), PathBuf::from);
        Self { starts: count_start(&dir, bank, process).unwrap_or(1), ..Self::default() }
    }
}

fn say_on_stderr(line: &str) {
    eprintln!("{line}");
}

/// Now, us since the Unix epoch (as the wall clock, offset included, says).
#[must_use]
pub fn epoch_now_us() -> u64 {
    let s = crate::clock::wall_now_s();
    if s.is_finite() && s > 0.0 { (s * 1e6) as u64 } else { 0 }
}

/// Adds one to the start count of `process` of `bank` in `dir`; the new count.
///
/// # Errors
/// The directory or the file could not be made or written.
pub fn count_start(dir: &Path, bank: &str, process: &str) -> std::io::Result<u32> {
    std::fs::create_dir_all(dir)?;
    let name: String = format!("{bank}-{process}").chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    let path = dir.join(format!("{name}.starts"));
    let before: u32 = std::fs::read_to_string(&path).ok().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
    let now = before.saturating_add(1);
    std::fs::write(&path, format!("{now}\n"))?;
    Ok(now)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_start_adds_one_per_process() {
        let dir = std::env::temp_dir().join(format!("vinebank-starts-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(count_start(&dir, "b", "agent-1").unwrap(), 1);
        assert_eq!(count_start(&dir, "b", "agent-1").unwrap(), 2);
        assert_eq!(count_start(&dir, "b", "coordinator").unwrap(), 1, "each process its own count");
        assert_eq!(count_start(&dir, "b/../x", "agent 1").unwrap(), 1, "a name never leaves the directory");
        assert!(std::fs::read_dir(&dir).unwrap().count() == 3);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
