//! The tuning of `vinebank-testbed`: choices of the design, not of a
//! deployment, each documented with what it trades against what
//! (ARCHITECTURE, invariant 7). The tests and `vinebank faults` share them.

use std::time::Duration;

// The Zenoh leases of the fault runs' links (docs/guide/network-faults.md).

/// The Zenoh lease of a cut-off arm's link: the arm must be seen gone
/// within 1 s. Zenoh sends keep-alives at a quarter of the lease (150 ms
/// here), so a healthy loopback or veth link never goes quiet that long.
pub const PARTITION_LEASE_MS: u32 = 600;

/// The Zenoh lease over a lossy link: TCP at 10 % loss loses a segment
/// three or four times in a row now and then, and its doubling
/// retransmission timeout then stalls the stream for 1.4 to 3 s; a shorter
/// lease closes healthy sessions. Zenoh's own default (10 s) rides the
/// stalls out, and the coordinator's silence rule (three heartbeats) still
/// keeps an arm it does not hear from new work.
pub const LOSSY_LEASE_MS: u32 = 10_000;

// `processes`

/// How often a waiting caller looks at a child: a child's exit is seen
/// within this long, at a negligible cost.
pub const POLL: Duration = Duration::from_millis(20);
