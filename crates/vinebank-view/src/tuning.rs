//! The tuning of `vinebank-view`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `series`

/// Display frames without a sample after which a line series is broken
/// (a NaN between its ends) instead of drawn across the stretch.
pub const GAP_FRAMES: f64 = 3.0;

// `recorder`

/// Frames between sends of the buffered time series to a live viewer (one
/// second at 30 Hz): fewer sends cost the viewer less, the plots lag more.
pub const LIVE_SERIES_BATCH_FRAMES: u64 = 30;

/// The same for a file: fewer, larger chunks (the file is smaller; nobody
/// watches it lag).
pub const FILE_SERIES_BATCH_FRAMES: u64 = 600;

/// Tip movement below which an arm's body is not redrawn, m (above the
/// tracker's noise, so a resting arm is not redrawn every frame; well under
/// the body's drawn radius).
pub const BODY_REDRAW_M: f64 = 0.002;

// `book`

/// The longest stretch between two states of an arm that counts towards
/// its utilisation, s (a longer silence is a gap, not work): above the
/// state period by far, below any real outage.
pub const MAX_BUSY_STEP_S: f64 = 1.0;

// `book`, drawing

/// The diameter drawn for an apple heard of without one, m: a typical
/// apple, so the scene reads right until its size is known.
pub const PLACEHOLDER_DIAMETER_M: f64 = 0.08;
