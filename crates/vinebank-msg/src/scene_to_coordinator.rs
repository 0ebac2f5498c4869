//! Scene (vision and odometry) -> coordinator (and agents, for odometry).

use crate::ids::AppleId;
use serde::{Deserialize, Serialize};

/// One apple seen by the vision system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectedApple {
    /// The vision system's id for it.
    pub apple: AppleId,
    /// Position in the platform frame at detection time, m.
    pub position_platform_m: [f64; 3],
    /// Diameter, m.
    pub diameter_m: f64,
}

/// A batch of detections, with the odometry they were taken at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detections {
    /// Scene time, s.
    pub time_s: f64,
    /// Platform position along the row when taken, m.
    pub platform_x_m: f64,
    /// The apples.
    pub apples: Vec<DetectedApple>,
}

/// Where the platform is on the row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlatformOdometry {
    /// Scene time, s.
    pub time_s: f64,
    /// Position along the row (row frame x of the platform origin), m.
    pub x_m: f64,
    /// Speed along the row, m/s.
    pub speed_mps: f64,
    /// When stopped: seconds until it drives on (0 while driving; infinite
    /// when it will not move again).
    pub stop_left_s: f64,
}
