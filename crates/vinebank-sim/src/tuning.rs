//! The tuning of `vinebank-sim`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `world`

/// Steps between transport polls of the agents and steps of the scene (10
/// ms at 1 kHz): as often as the distributed processes poll, so the one
/// process sees the same message delays; more often costs simulation speed.
pub const NETWORK_PERIOD_S: f64 = 0.01;

// `scene`

/// How often apples still in view are announced again, s: a coordinator
/// that started (or restarted) after vision first saw them learns of them
/// within this long; more often is traffic the book deduplicates anyway.
pub const REANNOUNCE_PERIOD_S: f64 = 1.0;

/// Mass given to apples that others detected, kg (an outside detector
/// sends no mass): a typical apple, inside the payload limit's margin.
pub const EXTERNAL_APPLE_MASS_KG: f64 = 0.2;
