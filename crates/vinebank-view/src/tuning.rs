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
/// watches it lag). A chunk per series every 100 s of a 30 Hz view: 600
/// frames gave 15 chunks per series on an eight-arm row, whose metadata
/// was 1.5 of its 22 MB; the buffer holds at most 3000 samples of each
/// series (about 5 MB for eight arms).
pub const FILE_SERIES_BATCH_FRAMES: u64 = 3000;

/// How often the SDK closes its chunks into a recording file by time:
/// never (a chunk closes at Rerun's 2 MiB of pending rows, or when the
/// recorder flushes: `record`'s `--flush-s`, the end of a run). Rerun's
/// default tick, 200 ms of wall time, is for viewers: at a simulation's
/// hundreds of times real time it closed a chunk per changing entity (an
/// apple, a target line) every few simulated seconds, and a chunk's schema
/// and column metadata were much of the file. Without a tick the file's
/// layout, and so its size, no longer depends on how fast the machine ran.
pub const FILE_CHUNK_TICK: std::time::Duration = std::time::Duration::MAX;

/// Every how many of the model's body points the view draws one (the
/// curve is the model's; fewer chords carry it): 2 draws 4 of the
/// model's 8 segments. A quadratic curve strays from its chords by a 64th
/// of its bend over 4 chords (`|chord - 2 control| / 64`): 5 mm for the
/// bank's longest arm (1.2 m) with its chord 15 degrees off the collar
/// direction, a fifth of the body's drawn radius, while a redraw costs
/// 36 % fewer bytes (bodies were a third of a recording).
pub const BODY_DRAW_STRIDE: usize = 2;

/// Tip movement below which an arm's body is not redrawn, m (along any
/// axis): far above the tracker's noise (0.3 mm), so a resting arm is not
/// redrawn every frame, and a fifth of the body's drawn radius (25 mm).
/// It was 2 mm; at 5 mm an eight-arm row redraws a fifth fewer bodies (an
/// arm aiming or closing in moves a few millimetres a frame), and its
/// recording fits 3.9 MB per simulated minute on every seed tried.
pub const BODY_REDRAW_M: f64 = 0.005;

// `book`

/// The longest stretch between two states of an arm that counts towards
/// its utilisation, s (a longer silence is a gap, not work): above the
/// state period by far, below any real outage.
pub const MAX_BUSY_STEP_S: f64 = 1.0;

// `book`, drawing

/// The diameter drawn for an apple heard of without one, m: a typical
/// apple, so the scene reads right until its size is known.
pub const PLACEHOLDER_DIAMETER_M: f64 = 0.08;
