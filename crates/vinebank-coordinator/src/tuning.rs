//! The tuning of `vinebank-coordinator`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `coordinator::outcomes`

/// Weight of a new report in the learned cycle estimate: about the last
/// five picks count; higher follows a changing canopy sooner and one odd
/// pick more.
pub const CYCLE_LEARNING_RATE: f64 = 0.2;

// `coordinator::links`

/// How long an arm's state may say idle with no apple, while the book has
/// one assigned to it, before that assignment counts as lost, s (its pick
/// report, reliable, would have come long before): shorter risks taking a
/// report still on its way for a loss, longer leaves the apple idle.
pub const LOST_ASSIGNMENT_S: f64 = 1.0;

/// Heartbeats the clock-offset estimate looks back over (it keeps the least
/// delayed): more find a tighter estimate and follow a stepped clock later.
pub const OFFSET_SAMPLES: usize = 16;

/// Arm events kept for the status report: the recent story of a bank, in
/// bounded memory.
pub const MAX_ARM_EVENTS: usize = 256;

// `coordinator::params`

/// How many queued detections the simulation takes in before each tick
/// (it has no clock to budget by; the coordinator process takes them in
/// one at a time in its spare time instead): one apple's windows take about
/// 0.2-0.3 ms for an 8- or 16-arm bank in a release build (`vinebank
/// bench replan`), so at most ~20 ms per tick, and 6,400 apples enter per
/// second at a 10 ms tick, more than a camera detects.
pub const DETECTIONS_PER_TICK: usize = 64;

// `reach`

/// Resolution of the window search along the path, m: finer finds a
/// window's ends more exactly, at a linear cost per apple (the search is
/// most of what a new detection costs).
pub const WINDOW_STEP_M: f64 = 0.03;

// `policy`

/// How long an apple may wait before it counts as not urgent at all, s:
/// longer than any stop of the platform, so urgency orders every apple
/// still ahead of it.
pub const URGENCY_HORIZON_S: f64 = 600.0;

// `coordinator::platform`

/// An added stop lies this far inside the window it is for, m (less when
/// the window is short): a margin against odometry error at the stop,
/// without giving up much of the window's time.
pub const STOP_INSIDE_WINDOW_M: f64 = 0.02;
