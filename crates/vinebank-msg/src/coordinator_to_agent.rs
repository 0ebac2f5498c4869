//! Coordinator -> agent.

use crate::ids::{AppleId, ArmId};
use serde::{Deserialize, Serialize};

/// Pick this apple. Its position is in the row (world) frame, which does not
/// move with the platform: the agent turns it into its arm frame with the
/// platform odometry and its own mount.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
    /// The apple in the row frame, m.
    pub apple_world_m: [f64; 3],
}

/// Stop working on this apple (it went to another arm or out of reach).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cancel {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
}

/// Stop every arm (or release the stop).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmergencyStop {
    /// True to stop, false to release.
    pub engaged: bool,
    /// Why, for the logs.
    pub reason: String,
}
