//! The tuning of `vinebank-node`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

use std::time::Duration;

// `gateway_node`

/// How long the gateway waits on the local side before it looks at the
/// remote one when the remote side cannot wake it: the bound on the latency
/// it adds to remote-to-local traffic then. (The binary's gateway is woken
/// by Zenoh's arrivals and waits up to [`GATEWAY_IDLE`].)
pub const GATEWAY_TURN: Duration = Duration::from_millis(2);

/// How long a gateway whose remote side wakes it waits when nothing comes.
pub const GATEWAY_IDLE: Duration = Duration::from_millis(100);

/// How long a remote status query waits for the local peer's answer: a
/// peer answers in milliseconds; longer holds up the gateway's other turns.
pub const LOCAL_STATUS_TIMEOUT: Duration = Duration::from_millis(300);

// `serial_driver`

/// How long opening a port waits for the board's first measurement, s:
/// a board answers within a few of its periods; longer only delays saying
/// that none is there.
pub const OPEN_WAIT_S: f64 = 2.0;

/// A tracker sample older than this on arrival is not used, s (a few
/// tracker periods): the encoders' tip model is better than a stale fix.
pub const TIP_STALE_S: f64 = 0.25;

/// A tracker sample dated further ahead of the agent's clock than this is
/// refused, s: the bank's hosts agree on time to within the coordinator's
/// `max_clock_offset_ms` (50 ms by default).
pub const TIP_AHEAD_S: f64 = 0.05;

// `scene_node`

/// The scene's step, s: the agents' network period, so platform motion is
/// as fresh as the messages that carry it; finer costs the scene's CPU.
pub const SCENE_PERIOD_S: f64 = 0.01;

// `agent_node`

/// The most periods a stalled control loop replays to catch up (0.2 s at 1
/// kHz): a longer stall skips ahead rather than spin through stale time.
pub const MAX_CATCH_UP_PERIODS: u64 = 200;

// `emulator_node`

/// The emulated board's loop period, s: a firmware's 1 kHz.
pub const BOARD_PERIOD_S: f64 = 0.001;

/// The most board periods replayed after a stall of the process: a longer
/// stall skips ahead, as a real board's time would.
pub const MAX_CATCH_UP: u32 = 50;

// `timing`

/// Buckets of a latency histogram: its resolution over its range, in a
/// fixed memory (160 kB a histogram).
pub const HISTOGRAM_BUCKETS: usize = 20_000;
