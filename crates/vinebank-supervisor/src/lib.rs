//! Keeps the processes of one host running (`vinebank up`): starts each as
//! a child, reaps a child the moment it exits (an unreaped zombie keeps its
//! iceoryx2 resources locked), starts a dead one again after a back-off
//! that doubles up to [`RESTART_BACKOFF_MAX`](crate::tuning::RESTART_BACKOFF_MAX), gives it up after a limit,
//! and stops them all in order, killing whoever outlasts the grace period.
//!
//! It knows processes and signals only: which processes a bank has, how
//! they are started and what their status says belong to the caller. Time
//! is the host's monotonic clock, since it supervises real processes.

#![forbid(unsafe_code)]

mod event;
mod exits;
pub mod tuning;

pub use event::Event;

use crate::tuning::{RESTART_BACKOFF, RESTART_BACKOFF_MAX};
use exits::ChildExits;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// How long to wait before the `n`-th restart (1-based) of a process.
#[must_use]
pub fn restart_delay(n: u32) -> Duration {
    RESTART_BACKOFF.saturating_mul(1u32 << n.saturating_sub(1).min(10)).min(RESTART_BACKOFF_MAX)
}

/// One process to keep running.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChildSpec {
    /// Its name in every line said about it (`agent 2`).
    pub name: String,
    /// What the launcher is given to start it (and to start it again).
    pub args: Vec<String>,
    /// Children stop in rising rank (an arm's agent before the router it talks through).
    pub stop_rank: u8,
    /// Whether the others go on once it is given up (an arm), or stop (the coordinator).
    pub expendable: bool,
}

/// What to do when a child dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RestartPolicy {
    /// Start it again (false: stop everything at the first death).
    pub restart: bool,
    /// Restarts of one child before it is given up.
    pub limit: u32,
}

/// Starts a child from its name and arguments.
pub type Launch<'a> = dyn Fn(&str, &[String]) -> std::io::Result<Child> + 'a;

/// Why supervision ends with an error.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    /// A child could not be started.
    #[error("starting {name}")]
    Start {
        /// The child.
        name: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A child exited and the policy restarts nothing.
    #[error("{name} exited ({status}); stopping the others")]
    Exited {
        /// The child.
        name: String,
        /// How it ended.
        status: ExitStatus,
    },
    /// A child that is not expendable exited once more than the limit allows.
    #[error("{name} exited ({status}) after {restarts} restarts, the limit; stopping the others")]
    LimitReached {
        /// The child.
        name: String,
        /// How it ended.
        status: ExitStatus,
        /// Its restarts so far.
        restarts: u32,
    },
    /// The SIGCHLD watch could not be set up.
    #[error("watching for child exits (SIGCHLD)")]
    Signals(#[source] std::io::Error),
}

/// A child and what is known of it.
struct Supervised {
    spec: ChildSpec,
    child: Child,
    /// Restarts so far.
    restarts: u32,
    /// When it is due to be started again (it died; `None` while it runs).
    restart_at: Option<Instant>,
    /// Given up on: it died more often than the restart limit allows.
    given_up: bool,
}

/// The children of one host and their policy.
pub struct Supervisor<'a> {
    children: Vec<Supervised>,
    policy: RestartPolicy,
    launch: &'a Launch<'a>,
    exits: ChildExits,
}

impl<'a> Supervisor<'a> {
    /// A supervisor with no children yet, starting them with `launch`.
    ///
    /// # Errors
    /// [`SupervisorError::Signals`] if SIGCHLD cannot be watched.
    pub fn new(policy: RestartPolicy, launch: &'a Launch<'a>) -> Result<Self, SupervisorError> {
        Ok(Self { children: Vec::new(), policy, launch, exits: ChildExits::watch().map_err(SupervisorError::Signals)? })
    }

    /// Starts `spec`'s process and keeps it running from now on.
    ///
    /// # Errors
    /// [`SupervisorError::Start`] if it cannot be started.
    pub fn start(&mut self, spec: ChildSpec) -> Result<(), SupervisorError> {
        let child = self.launch_child(&spec)?;
        self.children.push(Supervised { spec, child, restarts: 0, restart_at: None, given_up: false });
        Ok(())
    }

    fn launch_child(&self, spec: &ChildSpec) -> Result<Child, SupervisorError> {
        (self.launch)(&spec.name, &spec.args).map_err(|source| SupervisorError::Start { name: spec.name.clone(), source })
    }

    /// How many children it keeps.
    #[must_use]
    pub fn len(&self) -> usize {
        self.children.len()
    }

    /// Whether it keeps none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.children.is_empty()
    }

    /// Restarts of every child so far.
    #[must_use]
    pub fn restarts(&self) -> u32 {
        self.children.iter().map(|c| c.restarts).sum()
    }

    /// One round: starts again the children whose back-off is over, reaps
    /// the ones that exited and schedules their restart; `stopping` says a
    /// stop is under way (then an exit is the stop's, not a death).
    /// `event` hears what happened.
    ///
    /// # Errors
    /// When a death ends supervision: [`SupervisorError::Exited`] (no
    /// restarts), [`SupervisorError::LimitReached`] (a child that is not
    /// expendable), [`SupervisorError::Start`] (a restart failed).
    pub fn turn(&mut self, stopping: &dyn Fn() -> bool, event: &mut dyn FnMut(Event)) -> Result<(), SupervisorError> {
        for i in 0..self.children.len() {
            let c = &self.children[i];
            if c.given_up {
                continue;
            }
            if let Some(at) = c.restart_at {
                if Instant::now() >= at {
                    let child = self.launch_child(&c.spec)?;
                    let c = &mut self.children[i];
                    c.child = child;
                    c.restarts += 1;
                    c.restart_at = None;
                    event(Event::Restarted { name: c.spec.name.clone(), pid: c.child.id(), restart: c.restarts, limit: self.policy.limit });
                }
                continue;
            }
            if let Ok(Some(status)) = self.children[i].child.try_wait() {
                if stopping() {
                    break; // a Ctrl-C reached the children too: they stop, not die
                }
                self.child_exited(i, status, event)?;
            }
        }
        Ok(())
    }

    /// A child exited: schedule its restart, or say why not.
    fn child_exited(&mut self, i: usize, status: ExitStatus, event: &mut dyn FnMut(Event)) -> Result<(), SupervisorError> {
        let policy = self.policy;
        let c = &mut self.children[i];
        let name = c.spec.name.clone();
        if !policy.restart {
            return Err(SupervisorError::Exited { name, status });
        }
        if c.restarts >= policy.limit {
            c.given_up = true;
            if c.spec.expendable {
                event(Event::LeftDown { name, status, restarts: c.restarts });
                return Ok(());
            }
            return Err(SupervisorError::LimitReached { name, status, restarts: c.restarts });
        }
        let delay = restart_delay(c.restarts + 1);
        event(Event::Restarting { name, status, restart: c.restarts + 1, limit: policy.limit, delay });
        c.restart_at = Some(Instant::now() + delay);
        Ok(())
    }

    /// Waits until a child exits, or `timeout` passes.
    pub fn wait(&self, timeout: Duration) {
        self.exits.wait(timeout);
    }

    /// Stops every child, rank by rank: SIGTERM to each of a rank, then
    /// up to `grace` for them to exit; whoever is still running is killed.
    pub fn stop_all(&mut self, grace: Duration, event: &mut dyn FnMut(Event)) {
        let mut ranks: Vec<u8> = self.children.iter().map(|c| c.spec.stop_rank).collect();
        ranks.sort_unstable();
        ranks.dedup();
        for rank in ranks {
            let group: Vec<&mut Supervised> = self.children.iter_mut().filter(|c| c.spec.stop_rank == rank).collect();
            stop_group(group, grace, event);
        }
    }
}

fn stop_group(mut group: Vec<&mut Supervised>, grace: Duration, event: &mut dyn FnMut(Event)) {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    for c in &mut group {
        // (Not a child already reaped: its pid may be another process's now.)
        if matches!(c.child.try_wait(), Ok(None))
            && let Ok(pid) = i32::try_from(c.child.id())
        {
            let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + grace;
    for c in &mut group {
        while matches!(c.child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if matches!(c.child.try_wait(), Ok(None)) {
            event(Event::Killed { name: c.spec.name.clone(), grace });
            let _ = c.child.kill();
            let _ = c.child.wait();
        }
    }
}

#[cfg(test)]
mod tests;
