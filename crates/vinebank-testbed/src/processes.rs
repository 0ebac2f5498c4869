//! The children of one run of a bank: each started with its stderr in
//! `<run dir>/<name>.log`, its iceoryx2 prefix and the run's state folder
//! (start counts stay in the run, not on the machine), and every one of
//! them stopped, with the shared memory its prefix left, when the run ends.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use crate::tuning::POLL;
use crate::wait::poll_until;

/// Why a child could not be started or signalled.
#[derive(Debug, thiserror::Error)]
pub enum TestbedError {
    /// Its log file could not be made.
    #[error("the log file {path}")]
    Log {
        /// The log's path.
        path: PathBuf,
        /// What the file system said.
        #[source]
        source: std::io::Error,
    },
    /// The process did not start.
    #[error("starting {name}")]
    Spawn {
        /// The child's name in the run.
        name: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// No child of that name runs.
    #[error("no process {0}")]
    NoProcess(String),
    /// The signal could not be sent.
    #[error("{signal} to {name}")]
    Signal {
        /// The child's name in the run.
        name: String,
        /// The signal.
        signal: nix::sys::signal::Signal,
        /// What the OS said.
        #[source]
        source: nix::Error,
    },
}

/// The children of a run, by name.
pub struct Processes {
    dir: PathBuf,
    children: BTreeMap<String, Child>,
    /// Every iceoryx2 prefix a child was given: their files go at the end.
    prefixes: Vec<String>,
}

impl Processes {
    /// Children whose logs and state go to `dir` (which must exist).
    #[must_use]
    pub fn new(dir: &Path) -> Self {
        Self { dir: dir.to_owned(), children: BTreeMap::new(), prefixes: Vec::new() }
    }

    /// The log file of child `name`.
    #[must_use]
    pub fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{}.log", name.replace(' ', "-")))
    }

    /// Starts `cmd` as child `name`, on the host whose iceoryx2 prefix is
    /// `prefix`: stderr to its log, stdout discarded.
    ///
    /// # Errors
    /// If the log cannot be made or the process does not start.
    pub fn start(&mut self, name: &str, mut cmd: Command, prefix: &str) -> Result<(), TestbedError> {
        self.clean_prefix_at_end(prefix);
        let path = self.log_path(name);
        let log = std::fs::File::create(&path).map_err(|source| TestbedError::Log { path, source })?;
        // The testbed's hosts are network namespaces on test addresses,
        // linked by plain TCP: its processes run --insecure.
        cmd.env(vinebank_iceoryx2::PREFIX_ENV, prefix)
            .env(vinebank_node::process::STATE_DIR_ENV, &self.dir)
            .env(vinebank_node::process::INSECURE_ENV, "1");
        let child =
            cmd.stdout(Stdio::null()).stderr(log).spawn().map_err(|source| TestbedError::Spawn { name: name.to_owned(), source })?;
        self.children.insert(name.to_owned(), child);
        Ok(())
    }

    /// Removes the iceoryx2 files of `prefix` when the run ends, as for a
    /// child's: for processes the caller starts itself (a `vinebank up`
    /// whose children share the prefix), which must have stopped by then.
    pub fn clean_prefix_at_end(&mut self, prefix: &str) {
        if !self.prefixes.iter().any(|p| p == prefix) {
            self.prefixes.push(prefix.to_owned());
        }
    }

    /// Whether child `name` was started and not yet stopped by the run.
    #[must_use]
    pub fn has(&self, name: &str) -> bool {
        self.children.contains_key(name)
    }

    /// The names of the running children, in order.
    #[must_use]
    pub fn names(&self) -> Vec<String> {
        self.children.keys().cloned().collect()
    }

    /// The process id of child `name`.
    #[must_use]
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.children.get(name).map(Child::id)
    }

    /// Sends `signal` to child `name`.
    ///
    /// # Errors
    /// If there is no such child or the signal cannot be sent.
    pub fn signal(&self, name: &str, signal: nix::sys::signal::Signal) -> Result<(), TestbedError> {
        let child = self.children.get(name).ok_or_else(|| TestbedError::NoProcess(name.to_owned()))?;
        let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap_or(i32::MAX));
        nix::sys::signal::kill(pid, signal).map_err(|source| TestbedError::Signal { name: name.to_owned(), signal, source })
    }

    /// Waits up to `timeout` for child `name` to exit by itself: its
    /// status, or None (still running, or no such child).
    pub fn wait_exit(&mut self, name: &str, timeout: Duration) -> Option<ExitStatus> {
        let child = self.children.get_mut(name)?;
        poll_until(timeout, POLL, || child.try_wait().ok().flatten())
    }

    /// SIGKILLs child `name` and reaps it (a crash: no clean-up of its
    /// own). Whether there was such a child.
    pub fn kill(&mut self, name: &str) -> bool {
        let Some(mut c) = self.children.remove(name) else { return false };
        let _ = c.kill();
        let _ = c.wait();
        true
    }

    /// Reaps child `name` after something else killed it.
    pub fn reap(&mut self, name: &str) {
        if let Some(mut c) = self.children.remove(name) {
            let _ = c.wait();
        }
    }

    /// SIGCONT (a stopped child must hear it), SIGTERM, and SIGKILL after
    /// `grace`. Whether child `name` exited by itself with success; None if
    /// there is no such child.
    pub fn terminate(&mut self, name: &str, grace: Duration) -> Option<bool> {
        let mut c = self.children.remove(name)?;
        signal(&c, nix::sys::signal::Signal::SIGCONT);
        signal(&c, nix::sys::signal::Signal::SIGTERM);
        Some(stop_within(&mut c, grace))
    }

    /// Child `name`'s log so far.
    #[must_use]
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.log_path(name)).unwrap_or_default()
    }

    fn log_files(&self) -> Vec<PathBuf> {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "log"))
            .collect();
        paths.sort();
        paths
    }

    /// Every log, for failure messages.
    #[must_use]
    pub fn logs(&self) -> String {
        let mut out = String::new();
        for p in self.log_files() {
            out.push_str(&format!("--- {}\n{}\n", p.display(), std::fs::read_to_string(&p).unwrap_or_default()));
        }
        out
    }

    /// The last `lines` lines of every log, for failure messages.
    #[must_use]
    pub fn log_tails(&self, lines: usize) -> String {
        let mut out = String::new();
        for p in self.log_files() {
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            let all: Vec<&str> = text.lines().collect();
            let tail = &all[all.len().saturating_sub(lines)..];
            out.push_str(&format!("--- {} ({} lines)\n{}\n", p.display(), all.len(), tail.join("\n")));
        }
        out
    }
}

impl Drop for Processes {
    /// Whatever still runs is killed (callers stop children in their own
    /// order first), then the shared memory of every prefix is removed:
    /// killed processes leave theirs behind.
    fn drop(&mut self) {
        for c in self.children.values_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for p in &self.prefixes {
            let _ = vinebank_iceoryx2::remove_prefix_files(p);
        }
    }
}

/// Waits up to `grace` for a child to exit; kills it after that. Whether it
/// exited by itself with success.
pub fn stop_within(c: &mut Child, grace: Duration) -> bool {
    match poll_until(grace, POLL, || c.try_wait().ok().flatten()) {
        Some(status) => status.success(),
        None => {
            let _ = c.kill();
            let _ = c.wait();
            false
        }
    }
}

/// Sends a signal to a child (ignoring one that has gone).
pub fn signal(c: &Child, sig: nix::sys::signal::Signal) {
    if let Ok(pid) = i32::try_from(c.id()) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), sig);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Command {
        let mut c = Command::new("sh");
        c.args(["-c", script]);
        c
    }

    #[test]
    fn a_child_logs_to_its_file_with_the_runs_state_folder_and_its_prefix() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut p = Processes::new(dir.path());
        let script = format!("echo \"$VINEBANK_STATE_DIR ${}\" >&2", vinebank_iceoryx2::PREFIX_ENV);
        p.start("agent 1", sh(&script), "vbtest_").expect("start");
        assert!(p.wait_exit("agent 1", Duration::from_secs(20)).is_some_and(|s| s.success()));
        assert_eq!(p.log("agent 1").trim(), format!("{} vbtest_", dir.path().display()));
        assert!(p.log_path("agent 1").ends_with("agent-1.log"));
        assert!(p.logs().contains("vbtest_"));
    }

    #[test]
    fn terminate_says_whether_the_child_exited_cleanly_and_kills_one_that_does_not() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut p = Processes::new(dir.path());
        p.start("polite", sh("trap 'exit 0' TERM; echo ready >&2; while :; do sleep 0.05; done"), "vbtest_").expect("start");
        p.start("stubborn", sh("trap '' TERM; echo ready >&2; while :; do sleep 0.05; done"), "vbtest_").expect("start");
        // The traps are set once each has written its first line.
        for name in ["polite", "stubborn"] {
            assert!(poll_until(Duration::from_secs(20), POLL, || p.log(name).contains("ready").then_some(())).is_some());
        }
        assert_eq!(p.terminate("polite", Duration::from_secs(20)), Some(true));
        assert_eq!(p.terminate("stubborn", Duration::from_millis(200)), Some(false));
        assert_eq!(p.terminate("stubborn", Duration::from_millis(200)), None, "already gone");
        assert!(!p.has("polite") && p.names().is_empty());
        assert!(matches!(p.signal("polite", nix::sys::signal::Signal::SIGTERM), Err(TestbedError::NoProcess(_))));
    }
}
