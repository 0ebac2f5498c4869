//! One fruit in reach of the gripper: on the tree, held, or dropped.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Where the fruit is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FruitState {
    /// Hanging on its stem.
    OnTree,
    /// In the closed gripper, still on the stem.
    GraspedOnStem,
    /// In the gripper, detached from the tree.
    Held,
    /// Let go by the gripper after detaching.
    Released,
}

/// A fruit the plant knows about (the scene tells the simulated arm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fruit {
    /// Where it is, arm frame, m: where it hangs until it comes off its
    /// stem, then at the tip, then where the gripper let go of it.
    pub position_m: Vector3<f64>,
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Whether a grasp of it will hold (the scene draws grasp failures).
    pub graspable: bool,
    /// Its state.
    pub state: FruitState,
}

impl Fruit {
    /// A graspable fruit on the tree.
    #[must_use]
    pub fn on_tree(position_m: Vector3<f64>, mass_kg: f64) -> Self {
        Self { position_m, mass_kg, graspable: true, state: FruitState::OnTree }
    }
}
