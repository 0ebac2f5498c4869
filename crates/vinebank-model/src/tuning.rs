//! The tuning of `vinebank-model`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `workspace`

/// Resolution of the reachable pitch band's search, degrees: finer finds a
/// band's edge more exactly at a linear cost in sag evaluations.
pub const BAND_STEP_DEG: f64 = 0.25;

// `catcher`

/// Steps along the retreat line at which a release is tried, m: a
/// centimetre is finer than the tip settles, and a search of 1 m of line
/// costs a hundred cheap transforms once per pick.
pub const LINE_STEP_M: f64 = 0.01;

/// A lowered fruit is brought this far under the largest drop, m: the tip
/// settles within a centimetre or two, and a fruit let go a little high
/// would bruise; more would lower every fruit further than it must.
pub const DROP_MARGIN_M: f64 = 0.03;
