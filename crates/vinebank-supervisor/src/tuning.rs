//! The tuning of `vinebank-supervisor`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

use std::time::Duration;

// the crate root

/// The first restart's delay; each further one doubles it, up to
/// [`RESTART_BACKOFF_MAX`]: a crash is restarted at once, a process that
/// crashes on start does not spin.
pub const RESTART_BACKOFF: Duration = Duration::from_millis(500);

/// The longest delay before a restart: a process failing for a reason that
/// passes (a router down) comes back within this long.
pub const RESTART_BACKOFF_MAX: Duration = Duration::from_secs(10);

/// How long a child may take to stop after SIGTERM before it is killed:
/// long enough to park its arm and say goodbye, short enough for Ctrl-C.
pub const STOP_GRACE: Duration = Duration::from_secs(5);
