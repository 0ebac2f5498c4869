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

/// Bytes of data samples a transport's inbox holds before its runner takes
/// them: four of the largest messages. A sample past it is dropped and
/// counted ([`crate::ZenohCounters::inbox_full`]); the stop and its
/// release never are (they are small, and must arrive). The default of
/// the bank's `[transport] inbox_max_bytes`.
pub const INBOX_MAX_BYTES: usize = 64 << 20;

/// Data samples a transport's inbox holds, whatever their size: ten
/// seconds of a 16-arm bank's state and heartbeats at their rates. The
/// default of the bank's `[transport] inbox_max_samples`.
pub const INBOX_MAX_SAMPLES: usize = 65_536;

/// Presses the control thread's stop tap holds between its polls (every
/// control period). A press past it is dropped there only: the network
/// thread's path delivers every press too, and the ones the tap holds
/// halt the arm already.
pub const ESTOP_TAP_DEPTH: usize = 1024;
