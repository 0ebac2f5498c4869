//! The physical lower bound of one pick: how long the arm's actuators need,
//! at the best pressure the limits allow, to grow to a fruit, close on it,
//! and reel it back to the catcher.
//!
//! The bound is computed from the same speed laws as the simulated plant
//! (eversion speed linear in pressure above a threshold, the central motor's
//! torque-speed line with rope tension proportional to pressure, the
//! buckling payload linear in pressure and inverse in length) and never from
//! the pressure or timing a policy chose, so a slow policy cannot lower its
//! own bound. Everything that is a choice (settling tolerances, how long the
//! gripper stays open, how far the sequencer pulls) is left out.

use crate::drive::{LengthDriveLaws, PayloadLimit};
use crate::pose::ArmPose;
use serde::{Deserialize, Serialize};

/// The actuator figures a pick's duration depends on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickTimeModel {
    /// The length drive's speed laws (the plant's).
    pub drive: LengthDriveLaws,
    /// The controller's rope speed limit, m/s.
    pub max_rope_speed_mps: f64,
    /// Highest pressure ever commanded, Pa.
    pub operating_limit_pa: f64,
    /// Steering motor speed limit, deg/s.
    pub steer_motor_speed_dps: f64,
    /// Arm pitch per motor degree (the cables' true gain).
    pub cable_gain_deg_per_deg: f64,
    /// The buckling payload law (the plant's).
    pub payload: PayloadLimit,
    /// Gripper mass carried at the tip, kg (counts against the payload limit).
    pub gripper_mass_kg: f64,
    /// Gripper closing time, s.
    pub gripper_close_time_s: f64,
    /// A closing gripper catches a fruit this close to the tip, m: the arm
    /// need grow only to the fruit's distance less this.
    pub grasp_radius_m: f64,
    /// Tip length over the catcher, m: the fruit must come back this far.
    pub catcher_length_m: f64,
    /// Length the arm waits at between picks, m.
    pub home_length_m: f64,
}

/// The least time to bring a fruit held at a pose, carrying a payload (kg),
/// to where it is let go, s (`None`: nowhere but the collar's catcher).
pub type ReleaseTime<'a> = dyn Fn(&ArmPose, f64) -> Option<f64> + 'a;

/// One pick's bound, split by what takes the time, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickBound {
    /// Growing from the start length to the fruit at the top extension speed.
    pub grow_s: f64,
    /// Steering motor travel to the fruit's pitch (overlaps growing).
    pub steer_s: f64,
    /// Closing the gripper.
    pub close_s: f64,
    /// Bringing the fruit over the catcher: reeling it in at the lowest
    /// pressure that still carries gripper and fruit at each length, and
    /// lowering it where a catcher's plan says so.
    pub reel_s: f64,
    /// Going from the catcher back to the home length (0 when they coincide).
    pub home_s: f64,
    /// The whole pick: `max(grow, steer) + close + reel + home`.
    pub total_s: f64,
}

impl PickTimeModel {
    /// Top extension speed at `pressure_pa`, m/s (the plant's eversion law).
    #[must_use]
    pub fn extension_speed_mps(&self, pressure_pa: f64) -> f64 {
        self.drive.extension_speed_limit_mps(pressure_pa).min(self.max_rope_speed_mps)
    }

    /// Top retraction speed at `pressure_pa`, m/s (the motor's torque-speed line).
    #[must_use]
    pub fn retraction_speed_mps(&self, pressure_pa: f64) -> f64 {
        self.drive.retraction_speed_limit_mps(pressure_pa).min(self.max_rope_speed_mps)
    }

    /// The bound of picking a fruit of `fruit_mass_kg` at `target` (arm
    /// frame) starting at `start_length_m`, the fruit reeled back to the
    /// catcher under the collar (`catcher_length_m`) and the arm then home.
    #[must_use]
    pub fn bound(&self, start_length_m: f64, target: &ArmPose, fruit_mass_kg: f64) -> PickBound {
        self.bound_with_release(start_length_m, target, fruit_mass_kg, None)
    }

    /// Like [`PickTimeModel::bound`], but when `release` says where the
    /// fruit is let go (the arm held at the reach, so that the fruit is
    /// over a catching belt, `vinebank-model::catcher::pick_bound`), the
    /// release takes its least time and the arm is free there: no reel to
    /// the collar, no way home.
    #[must_use]
    pub fn bound_with_release(
        &self,
        start_length_m: f64,
        target: &ArmPose,
        fruit_mass_kg: f64,
        release: Option<&ReleaseTime<'_>>,
    ) -> PickBound {
        let reach_m = (target.length_m - self.grasp_radius_m.max(0.0)).max(0.0);
        let grow_s = (reach_m - start_length_m).max(0.0) / self.extension_speed_mps(self.operating_limit_pa).max(1e-9);
        // A pitch needs at least pitch / gain of one motor's travel (two motors
        // between their directions share it, each turning as far).
        let steer_s = target.pitch_deg.abs() / self.cable_gain_deg_per_deg.max(1e-9) / self.steer_motor_speed_dps.max(1e-9);
        let close_s = self.gripper_close_time_s.max(0.0);
        let payload = self.gripper_mass_kg + fruit_mass_kg;
        let held = ArmPose { length_m: reach_m, ..*target };
        let (reel_s, home_s) = match release.and_then(|r| r(&held, payload)) {
            Some(least_s) => (least_s, 0.0),
            None => (
                self.reel_time_s(reach_m, self.catcher_length_m, payload),
                self.reel_time_s(self.catcher_length_m, self.home_length_m, self.gripper_mass_kg),
            ),
        };
        let total_s = grow_s.max(steer_s) + close_s + reel_s + home_s;
        PickBound { grow_s, steer_s, close_s, reel_s, home_s, total_s }
    }

    /// Time to reel in from `from_m` to `to_m` carrying `payload_kg`, at the
    /// lowest pressure that does not buckle at each length (pressure and
    /// therefore speed change along the way: integrated in small steps).
    #[must_use]
    pub fn reel_time_s(&self, from_m: f64, to_m: f64, payload_kg: f64) -> f64 {
        let span = from_m - to_m;
        if span <= 0.0 {
            return 0.0;
        }
        const STEPS: usize = 32;
        let dl = span / STEPS as f64;
        (0..STEPS)
            .map(|i| {
                let length = from_m - (i as f64 + 0.5) * dl;
                let pa = self.payload.buckling_pa(payload_kg, length).min(self.operating_limit_pa);
                dl / self.retraction_speed_mps(pa).max(1e-9)
            })
            .sum()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::units::psi_to_pa;

    pub(crate) fn model() -> PickTimeModel {
        PickTimeModel {
            drive: LengthDriveLaws {
                extension_speed_per_psi_mps: 0.27 / 7.0,
                eversion_threshold_psi: 1.0,
                extension_speed_cap_mps: 0.4,
                rope_free_speed_mps: 0.3,
                rope_stall_pressure_psi: 18.0,
            },
            max_rope_speed_mps: 0.4,
            operating_limit_pa: psi_to_pa(10.0),
            steer_motor_speed_dps: 720.0,
            cable_gain_deg_per_deg: 0.104,
            payload: PayloadLimit { kg_per_psi: 0.14, reference_length_m: 1.2 },
            gripper_mass_kg: 0.45,
            gripper_close_time_s: 0.15,
            grasp_radius_m: 0.0,
            catcher_length_m: 0.3,
            home_length_m: 0.3,
        }
    }

    #[test]
    fn speeds_follow_the_plant_laws() {
        let m = model();
        assert!((m.extension_speed_mps(psi_to_pa(8.0)) - 0.27).abs() < 1e-9, "the calibration point");
        assert_eq!(m.extension_speed_mps(psi_to_pa(0.5)), 0.0, "below the eversion threshold");
        assert!((m.retraction_speed_mps(psi_to_pa(3.0)) - 0.25).abs() < 1e-9);
        assert!(m.retraction_speed_mps(psi_to_pa(9.0)) < m.retraction_speed_mps(psi_to_pa(3.0)));
    }

    #[test]
    fn the_bound_grows_with_reach_and_with_load() {
        let m = model();
        let near = m.bound(0.3, &ArmPose { length_m: 0.6, pitch_deg: 20.0, rotation_deg: 0.0 }, 0.2);
        let far = m.bound(0.3, &ArmPose { length_m: 1.1, pitch_deg: 20.0, rotation_deg: 0.0 }, 0.2);
        let heavy = m.bound(0.3, &ArmPose { length_m: 1.1, pitch_deg: 20.0, rotation_deg: 0.0 }, 0.4);
        assert!(far.total_s > near.total_s + 2.0, "{near:?} {far:?}");
        assert!(heavy.reel_s > far.reel_s, "a heavier fruit needs more pressure, so a slower reel");
        assert!((far.total_s - (far.grow_s.max(far.steer_s) + far.close_s + far.reel_s + far.home_s)).abs() < 1e-12);
        // 0.8 m of growth at the 10 psi top speed (0.347 m/s).
        assert!((far.grow_s - 0.8 / (0.27 / 7.0 * 9.0)).abs() < 1e-9);
        assert_eq!(far.home_s, 0.0, "the catcher is at the home length");
    }

    #[test]
    fn the_reel_is_faster_than_at_any_fixed_pressure_that_carries_the_load() {
        let m = model();
        let target = ArmPose { length_m: 1.0, pitch_deg: 30.0, rotation_deg: 90.0 };
        let b = m.bound(0.3, &target, 0.3);
        let fixed_pa = m.payload.buckling_pa(0.45 + 0.3, 1.0 - m.grasp_radius_m);
        let at_fixed = 0.7 / m.retraction_speed_mps(fixed_pa);
        assert!(b.reel_s < at_fixed, "{} vs {at_fixed}", b.reel_s);
        assert!(b.reel_s > 0.7 / m.drive.rope_free_speed_mps, "never faster than the free motor");
    }
}
