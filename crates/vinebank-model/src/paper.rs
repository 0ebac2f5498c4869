//! The paper's kinematic model, eq. 1 and 2, and its closed-form inverse.
//!
//! Motor i sits at `layout_offset_deg + 120 * (i - 1)` around the arm. The
//! model works in rotation relative to motor 1; [`MotorLayout`] adds the
//! offset back. This model is the *reference feedforward*: the simulated arm
//! follows the true vector sum of the cable pulls and gravity, which this
//! linear blend only approximates (as the paper's own theta errors show).

use crate::angles::wrap_360;
use serde::{Deserialize, Serialize};

/// Where the three steering motors sit around the arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorLayout {
    /// Rotation of motor 1 from the arm frame's +y axis, degrees. The paper
    /// uses 0; rotating the layout is the paper's proposed gravity fix.
    pub offset_deg: f64,
}

impl Default for MotorLayout {
    fn default() -> Self {
        Self { offset_deg: 0.0 }
    }
}

impl MotorLayout {
    /// Direction of motor `i` (0-based) in the arm frame, degrees from +y towards +z.
    #[must_use]
    pub fn motor_direction_deg(&self, motor: usize) -> f64 {
        wrap_360(self.offset_deg + 120.0 * motor as f64)
    }
}

/// One of the three 120-degree steering sectors, bounded by two motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Sector {
    /// 0 <= theta < 120, motors 1 and 2.
    S1,
    /// 120 <= theta < 240, motors 2 and 3.
    S2,
    /// 240 <= theta < 360, motors 3 and 1.
    S3,
}

impl Sector {
    /// The sector that holds a rotation measured from motor 1 (degrees, any range).
    #[must_use]
    pub fn of_relative_rotation(rotation_rel_deg: f64) -> Self {
        let t = wrap_360(rotation_rel_deg);
        if t < 120.0 {
            Self::S1
        } else if t < 240.0 {
            Self::S2
        } else {
            Self::S3
        }
    }

    /// 1, 2 or 3, as the paper numbers them.
    #[must_use]
    pub fn number(self) -> u8 {
        match self {
            Self::S1 => 1,
            Self::S2 => 2,
            Self::S3 => 3,
        }
    }

    /// Start of the sector, degrees from motor 1.
    #[must_use]
    pub fn lower_deg(self) -> f64 {
        match self {
            Self::S1 => 0.0,
            Self::S2 => 120.0,
            Self::S3 => 240.0,
        }
    }

    /// Indices (0-based) of the motor at the sector's lower and upper edge.
    /// S3's lower motor is motor 3 and its upper motor is motor 1.
    #[must_use]
    pub fn motors(self) -> (usize, usize) {
        match self {
            Self::S1 => (0, 1),
            Self::S2 => (1, 2),
            Self::S3 => (2, 0),
        }
    }

    /// The motor (0-based) that this sector leaves slack.
    #[must_use]
    pub fn released_motor(self) -> usize {
        match self {
            Self::S1 => 2,
            Self::S2 => 0,
            Self::S3 => 1,
        }
    }
}

/// Why the model refused an input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// An input was NaN or infinite.
    #[error("{what} is not a finite number")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// Motor angles are cable pulls: a negative angle has no meaning in the model.
    #[error("motor {motor} angle {value_deg} deg is negative; a cable only pulls")]
    NegativeMotorAngle {
        /// 1-based motor number.
        motor: usize,
        /// The offending angle.
        value_deg: f64,
    },
    /// The paper's scheme never pulls all three cables; the model is undefined there.
    #[error("all three motors are pulling; the model needs one motor released (at 0)")]
    AllThreeMotors,
    /// Pitch outside the model's domain [0, 90] degrees.
    #[error("pitch {pitch_deg} deg is outside the model's domain [0, 90]")]
    PitchOutOfDomain {
        /// The offending pitch.
        pitch_deg: f64,
    },
    /// k must be a positive finite number.
    #[error("model coefficient k = {k} must be positive")]
    InvalidK {
        /// The offending k.
        k: f64,
    },
}

/// Result of the forward model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteeringAngles {
    /// Arm pitch alpha, degrees from the unsteered axis.
    pub pitch_deg: f64,
    /// Arm rotation theta in the arm frame, degrees in [0, 360).
    pub rotation_deg: f64,
    /// The sector the rotation lies in (relative to the motor layout).
    pub sector: Sector,
}

/// Result of the inverse model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotorAngles {
    /// Motor angles 1..3, degrees; the released motor is exactly 0.
    pub phi_deg: [f64; 3],
    /// The sector whose two motors are engaged.
    pub sector: Sector,
}

/// The paper's model with its two parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperModel {
    /// Degrees of pitch per degree of motor angle (paper: 0.104).
    pub k: f64,
    /// Motor layout around the arm.
    pub layout: MotorLayout,
}

impl Default for PaperModel {
    fn default() -> Self {
        Self { k: 0.104, layout: MotorLayout::default() }
    }
}

impl PaperModel {
    /// A model with coefficient `k` and the paper's layout, checked.
    pub fn with_k(k: f64) -> Result<Self, ModelError> {
        let m = Self { k, layout: MotorLayout::default() };
        m.check_k()?;
        Ok(m)
    }

    fn check_k(&self) -> Result<(), ModelError> {
        if !self.k.is_finite() || self.k <= 0.0 {
            return Err(ModelError::InvalidK { k: self.k });
        }
        if !self.layout.offset_deg.is_finite() {
            return Err(ModelError::NotFinite { what: "layout offset" });
        }
        Ok(())
    }

    /// Eq. 1 and 2: motor angles to (pitch, rotation). The sector is chosen
    /// from which motors are engaged (angle > 0).
    pub fn forward(&self, phi_deg: [f64; 3]) -> Result<SteeringAngles, ModelError> {
        self.check_k()?;
        for (i, &p) in phi_deg.iter().enumerate() {
            if !p.is_finite() {
                return Err(ModelError::NotFinite { what: "motor angle" });
            }
            if p < 0.0 {
                return Err(ModelError::NegativeMotorAngle { motor: i + 1, value_deg: p });
            }
        }
        let [p1, p2, p3] = phi_deg;
        let (a, b, lower_deg) = match (p1 > 0.0, p2 > 0.0, p3 > 0.0) {
            (true, true, true) => return Err(ModelError::AllThreeMotors),
            (false, false, false) => {
                return Ok(SteeringAngles { pitch_deg: 0.0, rotation_deg: 0.0, sector: Sector::S1 });
            }
            (true, _, false) => (p1, p2, 0.0),   // S1: motor 1 alone, or motors 1 and 2
            (false, true, _) => (p2, p3, 120.0), // S2: motor 2 alone, or motors 2 and 3
            (_, false, true) => (p3, p1, 240.0), // S3: motor 3 alone, or motors 3 and 1
        };
        let pitch_deg = self.k * (a * a - a * b + b * b).sqrt();
        let rotation_rel = lower_deg + 120.0 * b / (a + b);
        let rotation_rel = wrap_360(rotation_rel);
        Ok(SteeringAngles {
            pitch_deg,
            rotation_deg: wrap_360(rotation_rel + self.layout.offset_deg),
            sector: Sector::of_relative_rotation(rotation_rel),
        })
    }

    /// Closed-form inverse: (pitch, rotation) to the two motors bounding the
    /// rotation's sector, third motor 0. At pitch 0 every motor is 0.
    pub fn inverse(&self, pitch_deg: f64, rotation_deg: f64) -> Result<MotorAngles, ModelError> {
        self.check_k()?;
        if !pitch_deg.is_finite() {
            return Err(ModelError::NotFinite { what: "pitch" });
        }
        if !rotation_deg.is_finite() {
            return Err(ModelError::NotFinite { what: "rotation" });
        }
        if !(0.0..=90.0).contains(&pitch_deg) {
            return Err(ModelError::PitchOutOfDomain { pitch_deg });
        }
        let rel = wrap_360(rotation_deg - self.layout.offset_deg);
        let sector = Sector::of_relative_rotation(rel);
        let t = (rel - sector.lower_deg()) / 120.0;
        Ok(MotorAngles { phi_deg: self.inverse_in_sector(pitch_deg, sector, t), sector })
    }

    /// The inverse with the sector fixed and `t` the fraction of the way
    /// through it (clamped to 0..1). Controllers use this so that a rotation
    /// correction never switches sectors behind their back.
    #[must_use]
    pub fn inverse_in_sector(&self, pitch_deg: f64, sector: Sector, t: f64) -> [f64; 3] {
        let t = t.clamp(0.0, 1.0);
        let mut phi = [0.0; 3];
        if pitch_deg <= 0.0 {
            return phi;
        }
        let s = pitch_deg / (self.k * (1.0 - 3.0 * t + 3.0 * t * t).sqrt());
        let (lo, hi) = sector.motors();
        phi[lo] = (1.0 - t) * s;
        phi[hi] = t * s;
        phi
    }

    /// The exact inverse of the cables' vector sum (eq. 1's pitch, with
    /// the direction of `k * (phi_lo * u_lo + phi_hi * u_hi)` instead of
    /// eq. 2's linear blend): `offset_deg` is the rotation past the
    /// sector's lower motor (clamped to 0..120). Eq. 1 is the magnitude of
    /// that sum, so both inverses agree on pitch and at the sector's edges
    /// and middle; between them eq. 2 is up to about 11 degrees off.
    #[must_use]
    pub fn vector_sum_inverse_in_sector(&self, pitch_deg: f64, sector: Sector, offset_deg: f64) -> [f64; 3] {
        let theta = offset_deg.clamp(0.0, 120.0).to_radians();
        let mut phi = [0.0; 3];
        if pitch_deg <= 0.0 {
            return phi;
        }
        // Law of sines in the triangle of the two pulls (60 deg between them head to tail).
        let s = pitch_deg / self.k / 60f64.to_radians().sin();
        let (lo, hi) = sector.motors();
        phi[lo] = s * (120f64.to_radians() - theta).sin();
        phi[hi] = s * theta.sin();
        phi
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angles::short_way_deg;
    use proptest::prelude::*;

    fn model() -> PaperModel {
        PaperModel::default()
    }

    #[test]
    fn single_motors_point_at_their_own_direction() {
        let m = model();
        let f = m.forward([100.0, 0.0, 0.0]).unwrap();
        assert!((f.pitch_deg - 10.4).abs() < 1e-12);
        assert_eq!(f.rotation_deg, 0.0);
        assert_eq!(f.sector, Sector::S1);
        let f = m.forward([0.0, 100.0, 0.0]).unwrap();
        assert!((f.rotation_deg - 120.0).abs() < 1e-12);
        assert_eq!(f.sector, Sector::S2);
        let f = m.forward([0.0, 0.0, 100.0]).unwrap();
        assert!((f.rotation_deg - 240.0).abs() < 1e-12);
        assert_eq!(f.sector, Sector::S3);
    }

    #[test]
    fn equal_pulls_sit_mid_sector() {
        let m = model();
        let f = m.forward([50.0, 0.0, 50.0]).unwrap();
        assert!((f.rotation_deg - 300.0).abs() < 1e-12);
        assert_eq!(f.sector, Sector::S3);
        assert!((f.pitch_deg - 0.104 * 50.0).abs() < 1e-12);
    }

    #[test]
    fn three_motors_pulling_is_an_error() {
        assert_eq!(model().forward([1.0, 1.0, 1.0]), Err(ModelError::AllThreeMotors));
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let m = model();
        assert!(matches!(m.forward([f64::NAN, 0.0, 0.0]), Err(ModelError::NotFinite { .. })));
        assert!(matches!(m.forward([-1.0, 0.0, 0.0]), Err(ModelError::NegativeMotorAngle { motor: 1, .. })));
        assert!(matches!(m.inverse(91.0, 0.0), Err(ModelError::PitchOutOfDomain { .. })));
        assert!(matches!(m.inverse(10.0, f64::INFINITY), Err(ModelError::NotFinite { .. })));
        assert!(matches!(PaperModel::with_k(0.0), Err(ModelError::InvalidK { .. })));
    }

    #[test]
    fn zero_pitch_means_all_motors_zero_and_rotation_zero() {
        let m = model();
        assert_eq!(m.inverse(0.0, 200.0).unwrap().phi_deg, [0.0; 3]);
        let f = m.forward([0.0; 3]).unwrap();
        assert_eq!((f.pitch_deg, f.rotation_deg), (0.0, 0.0));
    }

    #[test]
    fn layout_offset_rotates_everything() {
        let m = PaperModel { k: 0.104, layout: MotorLayout { offset_deg: 30.0 } };
        let f = m.forward([100.0, 0.0, 0.0]).unwrap();
        assert!((f.rotation_deg - 30.0).abs() < 1e-12);
        let inv = m.inverse(20.0, 30.0).unwrap();
        assert!(inv.phi_deg[0] > 0.0 && inv.phi_deg[1] == 0.0 && inv.phi_deg[2] == 0.0);
    }

    #[test]
    fn the_paper_blend_is_off_between_the_edges_and_the_middle_of_a_sector() {
        let m = model();
        // A quarter of the way through S1: eq. 2 says 30 deg, the pulls point at about 19.
        let phi = m.inverse(20.0, 30.0).unwrap().phi_deg;
        let (x, y) = (phi[0] + phi[1] * 120f64.to_radians().cos(), phi[1] * 120f64.to_radians().sin());
        let actual = y.atan2(x).to_degrees();
        assert!((actual - 19.1).abs() < 0.1, "{actual}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        #[test]
        fn the_vector_sum_inverse_points_the_pulls_where_asked(pitch in 1e-3f64..=60.0, rotation in 0.0f64..360.0, k in 0.05f64..0.2, offset in -180.0f64..180.0) {
            let m = PaperModel { k, layout: MotorLayout { offset_deg: offset } };
            let rel = wrap_360(rotation - offset);
            let sector = Sector::of_relative_rotation(rel);
            let phi = m.vector_sum_inverse_in_sector(pitch, sector, rel - sector.lower_deg());
            prop_assert!(phi.iter().all(|p| *p >= 0.0 && p.is_finite()));
            prop_assert!(phi.iter().filter(|p| **p > 0.0).count() <= 2);
            // The pulls' vector sum, as the plant's collar takes it.
            let (mut x, mut y) = (0.0, 0.0);
            for (i, p) in phi.iter().enumerate() {
                let d = m.layout.motor_direction_deg(i).to_radians();
                x += k * p * d.cos();
                y += k * p * d.sin();
            }
            prop_assert!(((x * x + y * y).sqrt() - pitch).abs() < 1e-9 * (1.0 + pitch));
            prop_assert!(short_way_deg(rotation, y.atan2(x).to_degrees()).abs() < 1e-6);
            // Eq. 1 is the magnitude of the same sum: the paper's forward model agrees on pitch.
            prop_assert!((m.forward(phi).unwrap().pitch_deg - pitch).abs() < 1e-9 * (1.0 + pitch));
        }

        #[test]
        fn forward_inverts_inverse(pitch in 1e-6f64..=60.0, rotation in 0.0f64..360.0, k in 0.05f64..0.2, offset in -180.0f64..180.0) {
            let m = PaperModel { k, layout: MotorLayout { offset_deg: offset } };
            let inv = m.inverse(pitch, rotation).unwrap();
            let engaged = inv.phi_deg.iter().filter(|p| **p > 0.0).count();
            prop_assert!(engaged <= 2);
            prop_assert!(inv.phi_deg.iter().all(|p| *p >= 0.0 && p.is_finite()));
            let f = m.forward(inv.phi_deg).unwrap();
            prop_assert!((f.pitch_deg - pitch).abs() < 1e-9, "pitch {} vs {}", f.pitch_deg, pitch);
            prop_assert!(short_way_deg(rotation, f.rotation_deg).abs() < 1e-9, "rotation {} vs {}", f.rotation_deg, rotation);
        }

        #[test]
        fn continuous_across_sector_boundaries(boundary in 0usize..3, pitch in 1.0f64..60.0) {
            let m = model();
            let b = 120.0 * boundary as f64;
            let eps = 1e-7;
            let below = m.inverse(pitch, b - eps).unwrap().phi_deg;
            let above = m.inverse(pitch, b + eps).unwrap().phi_deg;
            for i in 0..3 {
                prop_assert!((below[i] - above[i]).abs() < 1e-3, "motor {} jumps: {:?} vs {:?}", i + 1, below, above);
            }
            let fb = m.forward(below).unwrap();
            let fa = m.forward(above).unwrap();
            prop_assert!(short_way_deg(fb.rotation_deg, fa.rotation_deg).abs() < 1e-5);
            prop_assert!((fb.pitch_deg - fa.pitch_deg).abs() < 1e-5);
        }
    }
}
