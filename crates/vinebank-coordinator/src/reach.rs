//! An arm's reach along the platform path.

use nalgebra::Vector3;
use vinebank_model::{ArmMount, GravityConditions, OutOfReach, Workspace};
use vinebank_msg::ArmId;

/// What the coordinator knows of one arm's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmReach {
    /// The arm.
    pub arm: ArmId,
    /// Its mount on the platform.
    pub mount: ArmMount,
    /// Its cone.
    pub workspace: Workspace,
    /// Gravity at its operating pressure with the gripper on.
    pub gravity: GravityConditions,
}

/// A stretch of platform positions (row-frame x of the platform origin)
/// over which an arm can hold an apple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// The arm.
    pub arm: ArmId,
    /// First platform x, m.
    pub from_x_m: f64,
    /// Last platform x, m.
    pub to_x_m: f64,
}

impl Window {
    /// Whether the platform at `x_m` is inside.
    #[must_use]
    pub fn contains(&self, x_m: f64) -> bool {
        x_m >= self.from_x_m && x_m <= self.to_x_m
    }
}

/// Resolution of the window search along the path, m.
pub const WINDOW_STEP_M: f64 = 0.03;

impl ArmReach {
    /// The apple (row frame) in this arm's frame with the platform at `platform_x_m`.
    #[must_use]
    pub fn to_arm(&self, apple_world_m: &Vector3<f64>, platform_x_m: f64) -> Vector3<f64> {
        self.mount.to_arm(&(apple_world_m - Vector3::new(platform_x_m, 0.0, 0.0)))
    }

    /// Checks the apple with the platform at `platform_x_m`.
    pub fn check(&self, apple_world_m: &Vector3<f64>, platform_x_m: f64) -> Result<(), OutOfReach> {
        self.workspace.check(&self.to_arm(apple_world_m, platform_x_m), Some(&self.gravity)).map(|_| ())
    }

    /// Platform x at which the arm's collar is level with the apple along the row.
    #[must_use]
    pub fn abeam_x_m(&self, apple_world_m: &Vector3<f64>) -> f64 {
        apple_world_m.x - self.mount.arm_to_platform.translation.vector.x
    }

    /// Every window of this arm for an apple, scanning the platform positions
    /// within the arm's reach along the row.
    #[must_use]
    pub fn windows(&self, apple_world_m: &Vector3<f64>) -> Vec<Window> {
        let centre = self.abeam_x_m(apple_world_m);
        let half = self.workspace.max_reach_m + WINDOW_STEP_M;
        let n = (2.0 * half / WINDOW_STEP_M).ceil() as usize;
        let mut out = Vec::new();
        let mut open: Option<f64> = None;
        let mut last_in = 0.0;
        let cos_max_pitch = self.workspace.max_pitch_deg.to_radians().cos();
        for i in 0..=n {
            let x = centre - half + i as f64 * WINDOW_STEP_M;
            // Cheap geometric test first (no trigonometry); the gravity test only inside the cone.
            let p = self.to_arm(apple_world_m, x);
            let r = p.norm();
            let in_cone = r >= self.workspace.min_reach_m && r <= self.workspace.max_reach_m && p.x >= r * cos_max_pitch;
            let inside = in_cone && self.workspace.check(&p, Some(&self.gravity)).is_ok();
            match (inside, open) {
                (true, None) => {
                    open = Some(x);
                    last_in = x;
                }
                (true, Some(_)) => last_in = x,
                (false, Some(from)) => {
                    out.push(Window { arm: self.arm, from_x_m: from, to_x_m: last_in });
                    open = None;
                }
                (false, None) => {}
            }
        }
        if let Some(from) = open {
            out.push(Window { arm: self.arm, from_x_m: from, to_x_m: last_in });
        }
        out
    }
}
