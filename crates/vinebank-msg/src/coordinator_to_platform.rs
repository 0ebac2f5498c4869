//! Coordinator -> platform.

use serde::{Deserialize, Serialize};

/// An order to the platform's drive, on `vinebank/<bank>/platform/command`.
///
/// Stop-and-go only: a platform dwelling at the stop at `leave_stop_at_x_m`
/// (row frame, within 5 mm) leaves it now instead of when its configured
/// dwell runs out (the dwell stays the longest it waits). An order for
/// another stop is ignored, so a late or repeated order is harmless.
///
/// `stop_next_at_x_m` says where to stop next when that is short of the
/// configured next stop: a reach window that falls between two stops is
/// otherwise only ever driven through. The stops after it keep the
/// configured spacing from there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlatformCommand {
    /// Coordinator time, s.
    pub time_s: f64,
    /// The stop to leave: the platform's x there, m.
    pub leave_stop_at_x_m: f64,
    /// Where to stop next (row frame, m), if short of the configured next
    /// stop; `None`, or a place not between the two, keeps the configured one.
    pub stop_next_at_x_m: Option<f64>,
}

/// How close the platform must stand to an order's stop to obey it, m.
pub const STOP_MATCH_M: f64 = 0.005;
