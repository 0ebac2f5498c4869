//! A wake-up per SIGCHLD, so that a child is reaped the moment it exits.

use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

/// Hears SIGCHLD on a thread of its own (a one-thread tokio runtime).
pub(crate) struct ChildExits {
    rx: Receiver<()>,
}

impl ChildExits {
    /// Starts watching.
    pub(crate) fn watch() -> std::io::Result<Self> {
        let (tx, rx) = channel();
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let mut sigchld = rt.block_on(async { tokio::signal::unix::signal(tokio::signal::unix::SignalKind::child()) })?;
        std::thread::Builder::new().name("sigchld".into()).spawn(move || {
            rt.block_on(async move {
                while sigchld.recv().await.is_some() {
                    if tx.send(()).is_err() {
                        return;
                    }
                }
            });
        })?;
        Ok(Self { rx })
    }

    /// Returns at the next SIGCHLD, or after `timeout`.
    pub(crate) fn wait(&self, timeout: Duration) {
        let _ = self.rx.recv_timeout(timeout);
    }
}
