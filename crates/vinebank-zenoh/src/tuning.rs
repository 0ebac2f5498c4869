//! The tuning of `vinebank-zenoh`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

use std::time::Duration;

// `reach`

/// The wait before the second try to reach the router; each further one
/// doubles it: soon enough that a lost handshake costs under a second.
pub const FIRST_RETRY: Duration = Duration::from_millis(500);

/// The longest wait between two tries (Zenoh's own connect retries stop at
/// 4 s too): a link that returns is joined within this long, while a
/// router that is down is not flooded with handshakes.
pub const MAX_RETRY: Duration = Duration::from_secs(4);
