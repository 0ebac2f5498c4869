//! Scene -> simulated arm drivers: where the apples really are.
//!
//! Only the simulation's drivers listen: a real arm meets the real apple.
//! Vision detections (with their noise) go to the coordinator; this ground
//! truth lets a simulated gripper catch an apple only where it really hangs.

use crate::ids::AppleId;
use serde::{Deserialize, Serialize};

/// One real apple still on the tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueApple {
    /// The id vision gives it too.
    pub apple: AppleId,
    /// Row-frame position, m.
    pub world_m: [f64; 3],
    /// Mass, kg.
    pub mass_kg: f64,
    /// Whether a grasp can hold it (the scene draws grasp failures).
    pub graspable: bool,
}

/// Every apple still on the tree, published now and then and after changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AppleTruth {
    /// Scene time, s.
    pub time_s: f64,
    /// The apples.
    pub apples: Vec<TrueApple>,
}
