//! The wall clock and the stop flag.
//!
//! Every process of a deployment stamps time as seconds since the Unix
//! epoch, so agent, coordinator and scene on different hosts share one time
//! base (keep their clocks in sync, e.g. with NTP or PTP).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// The environment variable that shifts this process's clock by so many
/// seconds: how the fault tests give a process a skewed clock (as a host
/// without clock sync would have). Unset or not a number: no shift.
pub const CLOCK_OFFSET_ENV: &str = "VINEBANK_CLOCK_OFFSET_S";

/// Seconds since the Unix epoch (shifted by [`CLOCK_OFFSET_ENV`] if set).
#[must_use]
pub fn wall_now_s() -> f64 {
    static OFFSET_S: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    let offset = *OFFSET_S
        .get_or_init(|| std::env::var(CLOCK_OFFSET_ENV).ok().and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite()).unwrap_or(0.0));
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64()) + offset
}

/// Set once to stop a node (by a signal handler, a test, or `vinebank up`).
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A flag not yet set.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the node to stop.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether stopping was asked.
    #[must_use]
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}
