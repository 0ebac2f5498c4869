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

/// A stop placed for an apple lies this much further inside its window
/// than the margin a pick needs, m: a margin against rounding and odometry
/// error at the stop, without giving up much of the window's time.
pub const STOP_INSIDE_WINDOW_M: f64 = 0.02;

/// How much longer than its mean Detach, Release and Retract an arm holding its
/// fruit off the tree may stay out (the interference rule keeps its body
/// where it is for that long while the platform drives on): a margin for
/// the longer reel-ins of far fruit.
pub const HOLD_ENDS_WITHIN: f64 = 1.5;

/// The shortest move on that the look-ahead policy orders while apples
/// here would be lost to a full stop's move, to bring arms without work
/// fresh fruit, m: a fifth of a typical reach window (about 1 m). Tuned on
/// bank-8, 12 m row, seeds 100-102 at 24, 48 and 72 apples per tree (0.1,
/// 0.2 and 0.3 m tried; 0.1 m shuffled the drive at 72 for less than it
/// brought); checked on seeds 300-304 and on bank-4 (docs/results/planning.md).
pub const MIN_HOP_M: f64 = 0.2;

/// The least a platform ordered on moves to its next stop, m: an apple
/// whose last chance lies closer than this is lost to the move anyway
/// (nothing could start on it here) and does not hold the next stop back.
pub const MIN_STOP_ADVANCE_M: f64 = 0.05;

/// A stay lease, s: how long one stay order holds the platform past its
/// dwell. Longer needs fewer orders; shorter lets a coordinator that fell
/// silent strand the platform for less (at most one lease).
pub const STAY_LEASE_S: f64 = 5.0;

/// A stay goes out when the stop has less than this left, s: enough for a
/// few lost or late orders (one every `STAY_RESEND_S`) before the drive
/// moves on.
pub const STAY_LEAD_S: f64 = 3.0;

/// The least time between two stay orders, s: the odometry shows the lease
/// taken within a few of its periods; until then the order is not repeated.
pub const STAY_RESEND_S: f64 = 1.0;

/// A stop is stayed at only while some pick ended (or the platform
/// arrived) within this long, s: a bank that makes no progress (every
/// apple deferred, arms dying mid-pick) lets the platform move on. Longer
/// than a slow pick with its grasp retries (about 6-15 s).
pub const STAY_STALL_S: f64 = 20.0;

// `coordinator::speed`

/// How often the continuous platform's speed is planned again, s: often
/// enough to slow down within a few centimetres at walking pace, rarely
/// enough that the plan (a pass over the apples ahead) costs little.
pub const SPEED_PLAN_PERIOD_S: f64 = 0.2;

/// A planned speed is ordered when it differs from the last order by more
/// than this share (or the last order is `SPEED_RESEND_S` old): fewer
/// orders against a speed that follows the plan more closely.
pub const SPEED_STEP_SHARE: f64 = 0.1;

/// The least time between two unchanged speed orders, s (each renews the lease).
pub const SPEED_RESEND_S: f64 = 1.0;

/// A speed lease, s: after it the drive returns to its configured speed,
/// so a coordinator that falls silent leaves the platform to its
/// configured motion within one lease.
pub const SPEED_LEASE_S: f64 = 5.0;

/// How far ahead of the bank's reach the speed plan looks, m: the apples
/// about to come into reach count against the speed before they arrive.
pub const SPEED_LOOKAHEAD_M: f64 = 0.5;

/// The planned speed never goes below this share of the configured speed:
/// an apple no arm can start (deferred behind a busy neighbour) would
/// otherwise slow the platform towards a stand for ever. Lower saves more
/// of such apples at the cost of time.
pub const SPEED_FLOOR_SHARE: f64 = 0.02;

// `coordinator/motion_watch`

/// Odometry this many periods old stops the motion plan: fifty lost
/// messages in a row (a second at 50 Hz); fewer would stop the plan on a
/// brief network hiccup, more would order a platform it cannot see.
pub const ODOMETRY_LOST_PERIODS: f64 = 50.0;

/// ... and never less than this, s (a fast odometry does not make a
/// network hiccup shorter).
pub const ODOMETRY_LOST_MIN_S: f64 = 1.0;

/// A drive that has not left a stop, or still runs over a speed cap, this
/// long after the order does not follow orders, s: the leave order is
/// repeated with every heartbeat (0.5 s), and braking to a cap takes under
/// a second at the drive's acceleration.
pub const DRIVE_FOLLOW_S: f64 = 3.0;

/// How far over a speed cap the odometry may read before it counts as not
/// followed, m/s (the odometry's own resolution and a little more).
pub const SPEED_FOLLOW_TOLERANCE_MPS: f64 = 0.005;

// `interference`

/// Steps the interference rule samples a move in (from where an arm let go
/// of its last fruit to the next, from the fruit to where it lets go): the
/// tip's direction and length change together, and at three steps of a
/// metre-long move no body between two samples strays from them by more
/// than a few centimetres, well inside the gap. More costs every start.
pub const MOVE_STEPS: usize = 3;

// `coordinator::status`

/// Apples a status report lists one by one, at most (the first by id; the
/// counts by state cover them all). A report of every apple of a full book
/// (250,000) is tens of megabytes of JSON that no status query's wait
/// covers; 20,000 is twice the largest burst the tests send.
pub const STATUS_APPLES_LISTED: usize = 20_000;
