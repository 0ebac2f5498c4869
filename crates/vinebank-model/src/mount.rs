//! Where an arm sits on the platform.
//!
//! Platform frame (docs/reference/frames-and-units.md): +x the driving direction, +y towards
//! the canopy, +z up, origin on the ground under the platform's centre.
//! Gravity is -z of the platform frame whatever the arm's mounting.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// An arm's base pose on the platform: arm frame -> platform frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmMount {
    /// The rigid transform taking arm-frame points to platform-frame points.
    pub arm_to_platform: Isometry3<f64>,
}

impl Default for ArmMount {
    /// Level, at the platform origin, the arm pointing along platform +x.
    fn default() -> Self {
        Self { arm_to_platform: Isometry3::identity() }
    }
}

impl ArmMount {
    /// A mount from the collar's position (platform frame, m) and the arm
    /// axis' heading: `yaw_deg` about platform +z (0 = along +x, 90 = facing
    /// the canopy at +y), then `elevation_deg` (positive tips the arm up),
    /// then `roll_deg` about the arm's own axis.
    #[must_use]
    pub fn new(position_m: [f64; 3], yaw_deg: f64, elevation_deg: f64, roll_deg: f64) -> Self {
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
        // Positive elevation lifts +x towards +z: a negative rotation about +y.
        let elevation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -elevation_deg.to_radians());
        let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians());
        let rotation = yaw * elevation * roll;
        let [x, y, z] = position_m;
        Self { arm_to_platform: Isometry3::from_parts(Translation3::new(x, y, z), rotation) }
    }

    /// An arm-frame point in the platform frame.
    #[must_use]
    pub fn to_platform(&self, p_arm: &Vector3<f64>) -> Vector3<f64> {
        (self.arm_to_platform * Point3::from(*p_arm)).coords
    }

    /// A platform-frame point in the arm frame.
    #[must_use]
    pub fn to_arm(&self, p_platform: &Vector3<f64>) -> Vector3<f64> {
        (self.arm_to_platform.inverse_transform_point(&Point3::from(*p_platform))).coords
    }

    /// A row-frame point (the orchard's frame: x along the row) in the arm
    /// frame, with the platform at `platform_x_m` along the row. The one
    /// definition every participant uses (agent, coordinator, simulated drivers).
    #[must_use]
    pub fn row_to_arm(&self, row_m: &Vector3<f64>, platform_x_m: f64) -> Vector3<f64> {
        self.to_arm(&(row_m - Vector3::new(platform_x_m, 0.0, 0.0)))
    }

    /// The direction of gravity (platform -z) seen in the arm frame.
    #[must_use]
    pub fn gravity_in_arm_frame(&self) -> Unit<Vector3<f64>> {
        Unit::new_normalize(self.arm_to_platform.rotation.inverse_transform_vector(&-Vector3::z()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_mount_sees_gravity_as_minus_z() {
        let g = ArmMount::default().gravity_in_arm_frame();
        assert!((g.into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        let g = ArmMount::new([1.0, 2.0, 0.5], 90.0, 0.0, 0.0).gravity_in_arm_frame();
        assert!((g.into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn facing_the_canopy_maps_arm_x_to_platform_y() {
        let m = ArmMount::new([1.0, 0.2, 1.5], 90.0, 0.0, 0.0);
        let p = m.to_platform(&Vector3::new(1.0, 0.0, 0.0));
        assert!((p - Vector3::new(1.0, 1.2, 1.5)).norm() < 1e-12);
        let back = m.to_arm(&p);
        assert!((back - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn elevation_tips_the_arm_up() {
        let m = ArmMount::new([0.0; 3], 0.0, 30.0, 0.0);
        let p = m.to_platform(&Vector3::new(1.0, 0.0, 0.0));
        assert!((p.z - 0.5).abs() < 1e-12 && p.z > 0.0);
        // Gravity in the arm frame now has a -x component.
        assert!(m.gravity_in_arm_frame().x < 0.0);
    }
}
