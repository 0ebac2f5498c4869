//! The tuning of the `vinebank` binary: choices of the design, not of a
//! deployment, each documented with what it trades against what
//! (ARCHITECTURE, invariant 7). What a deployer sets lives in the config.

use std::time::Duration;

// `shared::deploy`

/// How long a one-shot tool (`status`, `estop`) keeps trying to reach the
/// router: long enough for a few lost handshakes on a lossy link.
pub const TOOL_PATIENCE: Duration = Duration::from_secs(15);

// `commands::faults`

/// How long a status query waits for its answer.
pub const STATUS_TIMEOUT: Duration = Duration::from_millis(300);

/// How long a whole harvest may take before its unfinished apples count as lost.
pub const HARVEST_TIMEOUT: Duration = Duration::from_secs(600);

/// How long a SIGSTOP lasts.
pub const STOP_FOR: Duration = Duration::from_secs(5);

// `commands::bench::net`

/// How long a synthetic arm of the network benchmark takes per pick, s:
/// near a real pick's cycle, so the traffic has a harvest's mix.
pub const SYNTHETIC_PICK_S: f64 = 3.0;

/// How often `vinebank estop` sends its command again until every arm it
/// hears confirms it: a stop must not depend on one delivery (a lost TCP
/// segment costs a retransmission timeout of 200 ms or more), and the
/// latch takes a repeat as the same command.
pub const ESTOP_REPEAT: Duration = Duration::from_millis(100);
