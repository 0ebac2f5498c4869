//! The tuning of `vinebank-config`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `bank`

/// Spacing of generated arm columns along the platform, m (a bank made by
/// `--arms N`): wide enough that two neighbours' cones do not overlap at
/// the canopy, close enough that a column's arms share the camera's view.
pub const COLUMN_SPACING_M: f64 = 1.1;

/// Collar heights of the two rows of a generated bank, m: their cones
/// together cover the canopy face from the lowest apples to the top.
pub const ROW_HEIGHTS_M: [f64; 2] = [1.25, 2.45];

/// Arms whose collars are this close in height form one row over one
/// catching belt, m.
pub const ROW_TOLERANCE_M: f64 = 0.01;

/// The platform drive's acceleration when a bank file gives none, m/s^2:
/// a loaded orchard platform reaching its 0.25 m/s in half a second.
pub const DEFAULT_ACCEL_MPS2: f64 = 0.5;
