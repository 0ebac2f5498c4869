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

    /// Whether the arm holds the apple with the platform at `x`: the cheap
    /// cone test first (no trigonometry), the gravity test only inside it.
    fn holds_at(&self, apple_world_m: &Vector3<f64>, x: f64, cos_max_pitch: f64) -> bool {
        let p = self.to_arm(apple_world_m, x);
        let r = p.norm();
        let in_cone = r >= self.workspace.min_reach_m && r <= self.workspace.max_reach_m && p.x >= r * cos_max_pitch;
        in_cone && self.workspace.check(&p, Some(&self.gravity)).is_ok()
    }

    /// Every window of this arm for an apple: a coarse scan of the platform
    /// positions within the arm's reach along the row, each edge refined by
    /// bisection to [`WINDOW_STEP_M`].
    #[must_use]
    pub fn windows(&self, apple_world_m: &Vector3<f64>) -> Vec<Window> {
        let cos_max_pitch = self.workspace.max_pitch_deg.to_radians().cos();
        let centre = self.abeam_x_m(apple_world_m);
        let coarse = 2.0 * WINDOW_STEP_M;
        let half = self.workspace.max_reach_m + coarse;
        let n = (2.0 * half / coarse).ceil() as usize;
        let at = |i: usize| centre - half + i as f64 * coarse;
        // Bisect between an outside and an inside position; returns the inside end.
        let edge = |mut outside: f64, mut inside: f64| {
            while (outside - inside).abs() > WINDOW_STEP_M / 2.0 {
                let mid = 0.5 * (outside + inside);
                if self.holds_at(apple_world_m, mid, cos_max_pitch) {
                    inside = mid;
                } else {
                    outside = mid;
                }
            }
            inside
        };
        let mut out = Vec::new();
        let mut open: Option<f64> = None;
        let mut prev = false;
        for i in 0..=n {
            let x = at(i);
            let inside = self.holds_at(apple_world_m, x, cos_max_pitch);
            match (prev, inside) {
                (false, true) => open = Some(if i == 0 { x } else { edge(at(i - 1), x) }),
                (true, false) => {
                    if let Some(from) = open.take() {
                        out.push(Window { arm: self.arm, from_x_m: from, to_x_m: edge(x, at(i - 1)) });
                    }
                }
                _ => {}
            }
            prev = inside;
        }
        if let Some(from) = open {
            out.push(Window { arm: self.arm, from_x_m: from, to_x_m: at(n) });
        }
        out
    }
}
