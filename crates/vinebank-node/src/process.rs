//! Who this process is: its epoch (its start time, a new one per start)
//! and how many times it has started, and where its one-line notices go.
//!
//! The start count lives in a file per process (`<dir>/<bank>-<process>.starts`,
//! `dir` from `VINEBANK_STATE_DIR`, else `$XDG_RUNTIME_DIR/vinebank`, else
//! `vinebank-state-<uid>` in the system's temporary directory, which is
//! emptied at boot): each start adds one. So the count holds whoever
//! restarts the process, `vinebank up` or systemd. The directory must be
//! private (made with mode 0700; refused if it is a symlink, is not this
//! user's, or others may write in it), and the file is never written
//! through a symlink: a predictable path in `/tmp` must not let another
//! user point the write at a file of this one's.

use std::path::{Path, PathBuf};

/// The environment variable that names the directory of start counts.
pub const STATE_DIR_ENV: &str = "VINEBANK_STATE_DIR";

/// The environment variable (`1`) that gives a `vinebank` process
/// `--insecure`: a bank off loopback may run without TLS and credentials.
/// For harnesses that start processes on a test network (the testbed's
/// network namespaces), which children inherit.
pub const INSECURE_ENV: &str = "VINEBANK_INSECURE";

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
        let dir = state_dir();
        let starts = match count_start(&dir, bank, process) {
            Ok(n) => n,
            Err(e) => {
                say_on_stderr(&format!("{process}: start count not kept in {}: {e} (counting this start as the first)", dir.display()));
                1
            }
        };
        Self { starts, ..Self::default() }
    }
}

/// Where start counts (and the stop's audit log) live by default.
#[must_use]
pub fn state_dir() -> PathBuf {
    if let Some(d) = std::env::var_os(STATE_DIR_ENV) {
        return PathBuf::from(d);
    }
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(run) if !run.is_empty() => PathBuf::from(run).join("vinebank"),
        _ => std::env::temp_dir().join(format!("vinebank-state-{}", nix::unistd::geteuid())),
    }
}

/// Makes `dir` (mode 0700) if it is missing and checks it is private:
/// a directory (not a symlink to one), this user's, and nobody else may
/// write in it.
///
/// # Errors
/// It could not be made, or is not private (the error says why).
pub fn private_dir(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    if let Err(e) = std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir)
        && e.kind() != std::io::ErrorKind::AlreadyExists
    {
        return Err(e);
    }
    let meta = std::fs::symlink_metadata(dir)?;
    let refuse = |why: &str| Err(std::io::Error::new(std::io::ErrorKind::PermissionDenied, why.to_owned()));
    if meta.file_type().is_symlink() {
        return refuse("it is a symlink");
    }
    if !meta.is_dir() {
        return refuse("it is not a directory");
    }
    if meta.uid() != nix::unistd::geteuid().as_raw() {
        return refuse("it belongs to another user");
    }
    if meta.permissions().mode() & 0o022 != 0 {
        return refuse("others may write in it (chmod go-w)");
    }
    Ok(())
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
    private_dir(dir)?;
    let name: String = format!("{bank}-{process}").chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
    let path = dir.join(format!("{name}.starts"));
    if std::fs::symlink_metadata(&path).is_ok_and(|m| !m.is_file()) {
        return Err(std::io::Error::new(std::io::ErrorKind::PermissionDenied, format!("{} is not a plain file", path.display())));
    }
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

    #[test]
    fn a_start_count_is_never_kept_through_a_symlink_or_in_a_directory_others_may_write() {
        use std::os::unix::fs::PermissionsExt;
        let base = std::env::temp_dir().join(format!("vinebank-private-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        // Another user's trap: the predictable directory is a symlink to somewhere of theirs.
        let elsewhere = base.join("elsewhere");
        std::fs::create_dir(&elsewhere).unwrap();
        let trap = base.join("state");
        std::os::unix::fs::symlink(&elsewhere, &trap).unwrap();
        let e = count_start(&trap, "b", "agent-1").unwrap_err();
        assert!(e.to_string().contains("symlink"), "{e}");
        assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0, "nothing written through it");
        // A directory others may write in.
        let open = base.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(count_start(&open, "b", "agent-1").unwrap_err().to_string().contains("others may write"));
        // The file itself a symlink, in a private directory.
        let private = base.join("private");
        assert_eq!(count_start(&private, "b", "agent-1").unwrap(), 1);
        assert_eq!(std::fs::metadata(&private).unwrap().permissions().mode() & 0o777, 0o700, "made private");
        let victim = base.join("victim");
        std::fs::write(&victim, "precious\n").unwrap();
        std::os::unix::fs::symlink(&victim, private.join("b-agent-2.starts")).unwrap();
        assert!(count_start(&private, "b", "agent-2").is_err());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious\n", "the victim untouched");
        let _ = std::fs::remove_dir_all(&base);
    }
}
