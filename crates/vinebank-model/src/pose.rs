//! Arm-frame spherical coordinates.
//!
//! Arm frame (docs/reference/frames-and-units.md): origin at the steering collar, +x along the
//! unsteered arm, +z up when mounted level. Pitch alpha is the angle from +x,
//! rotation theta is measured in the y-z plane from +y towards +z.
//! Tip: `P = R * (cos a, sin a * cos t, sin a * sin t)`.

use crate::angles::wrap_360;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A point in the arm frame in the arm's own coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmPose {
    /// Distance from the collar to the tip, m.
    pub length_m: f64,
    /// Angle from the unsteered axis (+x), degrees.
    pub pitch_deg: f64,
    /// Angle in the y-z plane from +y towards +z, degrees in [0, 360).
    pub rotation_deg: f64,
}

impl ArmPose {
    /// The straight arm at a given length.
    #[must_use]
    pub fn straight(length_m: f64) -> Self {
        Self { length_m, pitch_deg: 0.0, rotation_deg: 0.0 }
    }

    /// Cartesian point in the arm frame, m.
    #[must_use]
    pub fn to_cartesian(&self) -> Vector3<f64> {
        self.length_m * direction(self.pitch_deg, self.rotation_deg)
    }

    /// Spherical coordinates of an arm-frame point. At the origin the pose
    /// is the zero pose; on the +x axis the rotation is reported as 0.
    #[must_use]
    pub fn from_cartesian(p: &Vector3<f64>) -> Self {
        let length_m = p.norm();
        if length_m <= f64::MIN_POSITIVE {
            return Self::straight(0.0);
        }
        let lateral = (p.y * p.y + p.z * p.z).sqrt();
        let pitch_deg = lateral.atan2(p.x).to_degrees();
        let rotation_deg = if lateral == 0.0 { 0.0 } else { wrap_360(p.z.atan2(p.y).to_degrees()) };
        Self { length_m, pitch_deg, rotation_deg }
    }

    /// True if every field is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.length_m.is_finite() && self.pitch_deg.is_finite() && self.rotation_deg.is_finite()
    }
}

/// Unit vector of a direction with the given pitch and rotation (degrees).
#[must_use]
pub fn direction(pitch_deg: f64, rotation_deg: f64) -> Vector3<f64> {
    let (sa, ca) = pitch_deg.to_radians().sin_cos();
    let (st, ct) = rotation_deg.to_radians().sin_cos();
    Vector3::new(ca, sa * ct, sa * st)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angles::short_way_deg;
    use proptest::prelude::*;

    #[test]
    fn up_is_rotation_90() {
        let p = ArmPose { length_m: 1.0, pitch_deg: 90.0, rotation_deg: 90.0 }.to_cartesian();
        assert!((p - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
        let back = ArmPose::from_cartesian(&Vector3::new(0.5, 0.0, 0.5));
        assert!((back.rotation_deg - 90.0).abs() < 1e-12);
        assert!((back.pitch_deg - 45.0).abs() < 1e-12);
    }

    #[test]
    fn origin_and_axis_are_well_defined() {
        assert_eq!(ArmPose::from_cartesian(&Vector3::zeros()), ArmPose::straight(0.0));
        let a = ArmPose::from_cartesian(&Vector3::new(0.7, 0.0, 0.0));
        assert_eq!((a.pitch_deg, a.rotation_deg), (0.0, 0.0));
    }

    proptest! {
        #[test]
        fn round_trip(r in 0.01f64..2.0, a in 0.5f64..179.5, t in 0.0f64..360.0) {
            let p = ArmPose { length_m: r, pitch_deg: a, rotation_deg: t };
            let q = ArmPose::from_cartesian(&p.to_cartesian());
            prop_assert!((q.length_m - r).abs() < 1e-12);
            prop_assert!((q.pitch_deg - a).abs() < 1e-9);
            prop_assert!(short_way_deg(t, q.rotation_deg).abs() < 1e-9);
        }
    }
}
