//! What a supervisor tells its caller, each a line for the log.

use std::process::ExitStatus;
use std::time::Duration;

/// Something that happened to a child.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// It exited and starts again after `delay`.
    Restarting {
        /// The child.
        name: String,
        /// How it ended.
        status: ExitStatus,
        /// Which restart this is (1-based).
        restart: u32,
        /// The restart limit.
        limit: u32,
        /// The back-off before it.
        delay: Duration,
    },
    /// It was started again.
    Restarted {
        /// The child.
        name: String,
        /// Its new process id.
        pid: u32,
        /// Which restart this was (1-based).
        restart: u32,
        /// The restart limit.
        limit: u32,
    },
    /// An expendable child died past the limit and stays down; the others go on.
    LeftDown {
        /// The child.
        name: String,
        /// How it ended.
        status: ExitStatus,
        /// Its restarts.
        restarts: u32,
    },
    /// It did not stop within the grace period and was killed.
    Killed {
        /// The child.
        name: String,
        /// The grace period it had.
        grace: Duration,
    },
}

impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Restarting { name, status, restart, limit, delay } => {
                write!(f, "{name} exited ({status}); restart {restart} of {limit} in {:.1} s", delay.as_secs_f64())
            }
            Self::Restarted { name, pid, restart, limit } => write!(f, "{name} restarted (pid {pid}, restart {restart} of {limit})"),
            Self::LeftDown { name, status, restarts } => {
                write!(f, "{name} exited ({status}) after {restarts} restarts, the limit: left down; the others go on")
            }
            Self::Killed { name, grace } => write!(f, "{name} did not stop within {} s: killed", grace.as_secs()),
        }
    }
}
