//! The tuning of `vinebank-model`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `workspace`

/// Resolution of the reachable pitch band's search, degrees: finer finds a
/// band's edge more exactly at a linear cost in sag evaluations.
pub const BAND_STEP_DEG: f64 = 0.25;
