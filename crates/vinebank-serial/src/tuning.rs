//! The tuning of `vinebank-serial`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `host`

/// How many round-trip times the link keeps for its statistics: a few
/// seconds at the link rate, in a fixed few kilobytes.
pub const ROUND_TRIPS_KEPT: usize = 512;

/// How many sent frames the link remembers for timing their echoes: more
/// than are ever in flight on a working link; older ones count as lost.
pub const SENT_KEPT: usize = 64;
