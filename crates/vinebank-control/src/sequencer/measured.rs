//! The measured tip's Cartesian form and its aim error, kept for the pose
//! they were worked out for.
//!
//! The tracker reports at its own rate (120 Hz in the paper's rig) and the
//! loop runs at 1 kHz, so the measured pose the sequencer sees is the same
//! for several steps in a row; working its trigonometry out again would give
//! the same bits. The memo is keyed on the bits of its inputs (so `-0.0` and
//! `0.0` are different keys, as they may give different results): what it
//! returns is always what a fresh computation returns.

use nalgebra::Vector3;
use vinebank_model::ArmPose;

/// The last measured pose's Cartesian form and aim error (a cache, not
/// state: two sequencers that differ only here are equal).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MeasuredTip {
    /// The pose `cartesian_m` was worked out from, as bits.
    pose_bits: Option<[u64; 3]>,
    cartesian_m: Vector3<f64>,
    /// The pose and target `aim_error_deg` was worked out from, as bits.
    aim_bits: Option<([u64; 3], [u64; 3])>,
    aim_error_deg: f64,
}

impl PartialEq for MeasuredTip {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

fn pose_bits(p: &ArmPose) -> [u64; 3] {
    [p.length_m.to_bits(), p.pitch_deg.to_bits(), p.rotation_deg.to_bits()]
}

impl MeasuredTip {
    /// `measured.to_cartesian()`.
    pub(super) fn cartesian_m(&mut self, measured: &ArmPose) -> Vector3<f64> {
        let key = pose_bits(measured);
        if self.pose_bits != Some(key) {
            self.cartesian_m = measured.to_cartesian();
            self.pose_bits = Some(key);
        }
        self.cartesian_m
    }

    /// The angle between the measured tip's direction and the target's,
    /// degrees (0 when either is at the origin).
    pub(super) fn aim_error_deg(&mut self, measured: &ArmPose, target_m: &[f64; 3]) -> f64 {
        let key = (pose_bits(measured), target_m.map(f64::to_bits));
        if self.aim_bits != Some(key) {
            self.aim_error_deg = angle_between_deg(&self.cartesian_m(measured), &Vector3::from(*target_m));
            self.aim_bits = Some(key);
        }
        self.aim_error_deg
    }
}

/// The angle between two directions, degrees; 0 when either is (nearly)
/// the zero vector.
fn angle_between_deg(m: &Vector3<f64>, t: &Vector3<f64>) -> f64 {
    vinebank_model::angles::angle_between_deg(m, t, 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn fresh_aim(m: &ArmPose, t: &[f64; 3]) -> f64 {
        angle_between_deg(&m.to_cartesian(), &Vector3::from(*t))
    }

    proptest! {
        /// Over any run of poses and targets, some repeated, some new, the
        /// memo's answers are bit for bit the fresh ones.
        #[test]
        fn the_memo_answers_what_a_fresh_computation_answers(
            steps in prop::collection::vec((0usize..3, 0usize..2), 1..40),
            poses in prop::array::uniform3((0.0f64..2.0, -95.0f64..95.0, -360.0f64..360.0)),
            targets in prop::array::uniform2(prop::array::uniform3(-2.0f64..2.0)),
        ) {
            let mut memo = MeasuredTip::default();
            for (p, t) in steps {
                let (l, pitch, rot) = poses[p];
                let pose = ArmPose { length_m: l, pitch_deg: pitch, rotation_deg: rot };
                prop_assert_eq!(memo.cartesian_m(&pose).map(f64::to_bits), pose.to_cartesian().map(f64::to_bits));
                prop_assert_eq!(memo.aim_error_deg(&pose, &targets[t]).to_bits(), fresh_aim(&pose, &targets[t]).to_bits());
            }
        }
    }

    #[test]
    fn a_signed_zero_is_a_new_pose() {
        let mut memo = MeasuredTip::default();
        let plus = ArmPose { length_m: 1.0, pitch_deg: 0.0, rotation_deg: 0.0 };
        let minus = ArmPose { pitch_deg: -0.0, ..plus };
        let _ = memo.cartesian_m(&plus);
        assert_eq!(memo.cartesian_m(&minus).map(f64::to_bits), minus.to_cartesian().map(f64::to_bits));
        // And a target moved by one bit is a new aim.
        let t = [1.0, 0.5, 0.25];
        let _ = memo.aim_error_deg(&plus, &t);
        let moved = [1.0, 0.5, f64::from_bits(0.25f64.to_bits() + 1)];
        assert_eq!(memo.aim_error_deg(&plus, &moved).to_bits(), fresh_aim(&plus, &moved).to_bits());
    }
}
