//! The tuning of `vinebank-control`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `steering`

/// Largest target change (|d pitch| + |d rotation|, degrees) that keeps the
/// integrals: a small retarget (the platform moved) stays bumpless, a new
/// apple starts from clean integrals instead of the last target's windup.
pub const BUMPLESS_JUMP_DEG: f64 = 10.0;

// `sequencer`

/// A retreating arm keeps its direction until it is this close to its
/// final length, then straightens, m: straightening early swings a held
/// fruit through the canopy, straightening late lands the body bent.
pub const STRAIGHTEN_WITHIN_M: f64 = 0.05;

/// Over the catching belts a fruit is let go once the measured tip is
/// over padding within the largest drop, or this close to the release
/// pose, m: the tip estimate is good to a centimetre or two, and the pose
/// itself lies a few centimetres under the largest drop.
pub const RELEASE_TIP_TOLERANCE_M: f64 = 0.03;

// `arm`

/// A retreating arm's feedforward is solved again each time it has reeled
/// in this far, m: the sag changes with length, and each solve costs an
/// inversion of the sag model (about a tenth of a control period's budget).
pub const FEEDFORWARD_STEP_M: f64 = 0.02;
