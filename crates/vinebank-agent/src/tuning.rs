//! The tuning of `vinebank-agent`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `agent`

/// A gap between control periods longer than this is a stall (a stopped
/// or starved process), not control time, s. Longer would let a stalled
/// loop's catch-up integrate a stale error; shorter would call an ordinary
/// scheduling hiccup at 1 kHz a stall.
pub const STALL_S: f64 = 0.25;

// `agent::pick`

/// Platform travel after which a running pick's target is moved, m: small
/// against the grasp radius, so the tip tracks a moving platform, and large
/// against odometry noise, so the steering PIDs' target does not jitter.
pub const RETARGET_STEP_M: f64 = 0.0005;

/// How far ahead of the agent's clock a coordinator's epoch (its start
/// time) may lie, s: an epoch is a moment already past, and the bank's
/// clocks agree within tens of milliseconds (the coordinator checks). A
/// later one is refused: taken, it would make the agent ignore the real
/// coordinator (an older epoch) until the agent restarted.
pub const EPOCH_AHEAD_TOLERANCE_S: f64 = 5.0;

// `agent::odometry`

/// How far ahead of the agent's clock an odometry message may be dated,
/// s: the bank's clocks agree within the coordinator's
/// `max_clock_offset_ms` (50 ms by default). A later one is refused:
/// taken, it would be extrapolated backwards and hide the real ones.
pub const ODOMETRY_AHEAD_S: f64 = 0.05;

/// Odometry this many of its periods old is stale (the agent aborts a pick
/// that holds no fruit and takes no work): as the coordinator's motion
/// watch, fifty lost messages in a row, a second at 50 Hz.
pub const ODOMETRY_STALE_PERIODS: f64 = 50.0;

/// ... and never less than this, s.
pub const ODOMETRY_STALE_MIN_S: f64 = 1.0;

// `agent::params`

/// Radius of the central pulley that reels the tip rope, m. Assumed: the
/// paper gives no size. Only the state frame's `length_motor_deg` uses it
/// (a display figure; nothing is controlled by it).
pub const CENTRAL_PULLEY_RADIUS_M: f64 = 0.02;
