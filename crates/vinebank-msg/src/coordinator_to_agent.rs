//! Coordinator -> agent.

use crate::ids::{AppleId, ArmId};
use crate::stop::StopLatch;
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
    /// The epoch of the coordinator that sent it (a new one per start): an
    /// agent that heard a newer coordinator never starts this assignment.
    pub epoch: u64,
    /// Its number within the epoch, one more with every assignment the
    /// coordinator sends: an agent takes each (epoch, seq) once, in order,
    /// so a replayed or late copy starts nothing.
    pub seq: u64,
    /// The emergency-stop latch the coordinator knows (passed on: it can
    /// only engage, and carries the operators' releases as signed): an
    /// agent that knew no latch learns one with its work, and never starts
    /// it under a stop.
    pub stop: StopLatch,
}

/// Stop working on this apple (it went to another arm or out of reach).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cancel {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
    /// The epoch of the coordinator that sent it: one from an older
    /// coordinator than the newest heard is ignored.
    pub epoch: u64,
}
