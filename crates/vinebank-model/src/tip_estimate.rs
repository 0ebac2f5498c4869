//! Where the tip is, from the encoders alone: the cable pulls' vector sum
//! (the paper's cable gain `k` per degree of motor angle, in the motors'
//! directions) sets the collar direction, the sag model bends it towards
//! gravity, and the tip lies the arm's length along that direction.
//!
//! A real arm's agent uses it when no tracker sample is fresh. It is only
//! as good as the configured `k`, layout and sag stiffness (calibrate
//! them); collar lag and cable stretch are not in it.

use crate::paper::MotorLayout;
use crate::sag::{SagModel, rotate_towards};
use nalgebra::{Unit, Vector3};

/// The encoder-only tip model of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderTipModel {
    /// The motors' directions.
    pub layout: MotorLayout,
    /// Collar pitch per degree of motor angle (the paper's `k`), deg/deg.
    pub cable_gain_deg_per_deg: f64,
    /// The largest collar pitch the arm can bend to, degrees.
    pub max_pitch_deg: f64,
    /// The sag model (None: no sag).
    pub sag: Option<SagModel>,
    /// Gravity in the arm frame.
    pub gravity_arm: Unit<Vector3<f64>>,
    /// Mass at the tip with the gripper empty, kg.
    pub empty_tip_mass_kg: f64,
    /// Mass at the tip holding a fruit, kg.
    pub holding_tip_mass_kg: f64,
}

impl EncoderTipModel {
    /// The tip (arm frame, m) for motor encoders, rope length and pressure;
    /// None if a reading is not finite.
    #[must_use]
    pub fn tip_m(&self, motor_deg: [f64; 3], length_m: f64, pressure_pa: f64, holding: bool) -> Option<Vector3<f64>> {
        if !(motor_deg.iter().all(|v| v.is_finite()) && length_m.is_finite() && pressure_pa.is_finite()) {
            return None;
        }
        let mut pull = [0.0f64; 2];
        for (i, &angle) in motor_deg.iter().enumerate() {
            // A slack cable (negative angle) pulls nothing.
            let tension = angle.max(0.0) * self.cable_gain_deg_per_deg;
            let (s, c) = self.layout.motor_direction_deg(i).to_radians().sin_cos();
            pull[0] += tension * c;
            pull[1] += tension * s;
        }
        let mag = pull[0].hypot(pull[1]);
        let pitch = mag.min(self.max_pitch_deg);
        let (sa, ca) = pitch.to_radians().sin_cos();
        let collar = if mag > 0.0 { Vector3::new(ca, sa * pull[0] / mag, sa * pull[1] / mag) } else { Vector3::x() };
        let dir = match self.sag {
            Some(sag) => {
                let mass = if holding { self.holding_tip_mass_kg } else { self.empty_tip_mass_kg };
                rotate_towards(&collar, &self.gravity_arm, sag.sag_angle_rad(&collar, length_m, pressure_pa, mass, &self.gravity_arm))
            }
            None => collar,
        };
        Some(dir * length_m.max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::PaperModel;
    use crate::pose::ArmPose;

    fn model(sag: Option<SagModel>) -> EncoderTipModel {
        EncoderTipModel {
            layout: MotorLayout::default(),
            cable_gain_deg_per_deg: 0.104,
            max_pitch_deg: 90.0,
            sag,
            gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
            empty_tip_mass_kg: 0.5,
            holding_tip_mass_kg: 0.7,
        }
    }

    #[test]
    fn with_one_motor_or_two_equal_ones_it_agrees_with_the_papers_model() {
        let paper = PaperModel::default();
        for phi in [[200.0, 0.0, 0.0], [150.0, 150.0, 0.0], [0.0, 0.0, 90.0]] {
            let want = paper.forward(phi).unwrap();
            let tip = model(None).tip_m(phi, 1.0, 50_000.0, false).unwrap();
            let got = ArmPose::from_cartesian(&tip);
            assert!((got.pitch_deg - want.pitch_deg).abs() < 1e-9, "{phi:?}: {got:?} vs {want:?}");
            assert!((crate::angles::short_way_deg(got.rotation_deg, want.rotation_deg)).abs() < 1e-6, "{phi:?}: {got:?} vs {want:?}");
            assert!((tip.norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn gravity_bends_the_estimate_down_more_with_a_fruit_and_a_slack_cable_pulls_nothing() {
        let sag = SagModel { bending_stiffness_nm_per_rad_per_psi: 0.5, arm_linear_density_kg_per_m: 0.05 };
        let m = model(Some(sag));
        let empty = m.tip_m([0.0; 3], 1.0, 55_000.0, false).unwrap();
        let full = m.tip_m([0.0; 3], 1.0, 55_000.0, true).unwrap();
        assert!(empty.z < 0.0 && full.z < empty.z, "{empty} {full}");
        assert_eq!(m.tip_m([-50.0, 0.0, 0.0], 1.0, 55_000.0, false), Some(empty));
        assert_eq!(m.tip_m([f64::NAN, 0.0, 0.0], 1.0, 55_000.0, false), None);
    }
}
