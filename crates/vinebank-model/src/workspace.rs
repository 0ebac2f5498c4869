//! Cone workspace membership that says why a point is out.
//!
//! The paper's workspace is a spherical sector: 0.3 m to 1.2 m from the
//! collar, pitch at most 60 deg. Gravity narrows it: with the paper's cable
//! scheme (the two motors of the sector that holds the desired rotation) a
//! target is held only if the collar direction that sags onto it lies inside
//! that sector's wedge and within the steering limit. Where it does not, the
//! check reports the contiguous band of rotations (at that pitch, length,
//! pressure and layout) that the scheme cannot hold.

use crate::angles::{short_way_deg, wrap_360};
use crate::paper::{MotorLayout, Sector};
use crate::pose::{ArmPose, direction};
use crate::sag::SagModel;
use crate::tuning::BAND_STEP_DEG;
use crate::units::pa_to_psi;
use nalgebra::{Unit, Vector3};
use serde::Serialize;

/// The geometric workspace limits of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// Nearest reachable distance from the collar, m (paper: 0.3).
    pub min_reach_m: f64,
    /// Farthest reachable distance, m (paper: 1.2, the arm's length).
    pub max_reach_m: f64,
    /// Largest steering pitch, degrees (paper: 60).
    pub max_pitch_deg: f64,
}

impl Default for Workspace {
    fn default() -> Self {
        Self { min_reach_m: 0.3, max_reach_m: 1.2, max_pitch_deg: 60.0 }
    }
}

/// What gravity depends on at the moment of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityConditions {
    /// Arm pressure, Pa.
    pub pressure_pa: f64,
    /// Mass at the tip (mount, gripper, fruit), kg.
    pub tip_mass_kg: f64,
    /// Gravity direction in the arm frame (from the arm's mount).
    pub gravity_arm: Unit<Vector3<f64>>,
    /// The sag model.
    pub sag: SagModel,
    /// The steering motor layout.
    pub layout: MotorLayout,
}

/// Why a point is outside the workspace.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum OutOfReach {
    /// The point has a NaN or infinite coordinate.
    #[error("target is not a finite point")]
    NotFinite,
    /// Closer to the collar than the arm can work.
    #[error("too near: {distance_m:.3} m from the collar, the arm works from {min_m} m")]
    TooNear {
        /// Distance from the collar, m.
        distance_m: f64,
        /// The limit, m.
        min_m: f64,
    },
    /// Beyond the arm's length.
    #[error("too far: {distance_m:.3} m from the collar, the arm reaches {max_m} m")]
    TooFar {
        /// Distance from the collar, m.
        distance_m: f64,
        /// The limit, m.
        max_m: f64,
    },
    /// Outside the steering cone.
    #[error("pitch {pitch_deg:.1} deg is beyond the steering limit of {max_deg} deg")]
    PitchBeyondLimit {
        /// The target's pitch.
        pitch_deg: f64,
        /// The limit.
        max_deg: f64,
    },
    /// Gravity sag needs more steering than the cables give.
    #[error(
        "gravity: holding pitch {pitch_deg:.1} deg needs {collar_pitch_deg:.1} deg of steering (limit {max_deg} deg) at {pressure_psi:.1} psi and {length_m:.2} m"
    )]
    SagBeyondSteering {
        /// The target's pitch.
        pitch_deg: f64,
        /// The collar pitch that would hold it.
        collar_pitch_deg: f64,
        /// The steering limit.
        max_deg: f64,
        /// Pressure of the check.
        pressure_psi: f64,
        /// Length of the check.
        length_m: f64,
    },
    /// In a rotation band that the sector's cables cannot hold against gravity.
    #[error(
        "gravity band: rotation {rotation_deg:.1} deg lies in [{band_low_deg:.1}, {band_high_deg:.1}) deg, which sector S{sector} cannot hold against gravity at {pressure_psi:.1} psi and {length_m:.2} m"
    )]
    GravityBand {
        /// The target's rotation.
        rotation_deg: f64,
        /// Band start (may be negative: -33 means 327).
        band_low_deg: f64,
        /// Band end.
        band_high_deg: f64,
        /// The sector whose cables would be used.
        sector: u8,
        /// Pressure of the check.
        pressure_psi: f64,
        /// Length of the check.
        length_m: f64,
    },
    /// The arm's body would reach through a catching belt's padding.
    #[error("the body would pass through the catching belt at {belt_z_m:.2} m on its way to the target")]
    ThroughCatcher {
        /// Height of the belt in the way, m.
        belt_z_m: f64,
    },
}

/// Below this collar pitch the wedge test is meaningless (rotation undefined).
const MIN_WEDGE_PITCH_DEG: f64 = 0.5;
/// Tolerance on the wedge edges, degrees.
const WEDGE_TOLERANCE_DEG: f64 = 1e-6;

impl Workspace {
    /// The cone test alone (distance and pitch), without trigonometry and
    /// without a reason: the fast pre-filter for searches. Agrees with
    /// [`Workspace::check`] without gravity.
    #[must_use]
    pub fn in_cone(&self, target_arm: &Vector3<f64>) -> bool {
        let r = target_arm.norm();
        r >= self.min_reach_m && r <= self.max_reach_m && target_arm.x >= r * self.max_pitch_deg.to_radians().cos()
    }

    /// Whether [`Workspace::check`] would accept the arm-frame point, without
    /// working out why not: a refusal's reason (the gravity band around a
    /// target costs dozens of sag solves) is for people, and a search that
    /// asks only yes or no (the reach windows of every new apple) must not
    /// pay for it. Agrees with `check(..).is_ok()` everywhere (a test).
    #[must_use]
    pub fn admits(&self, target_arm: &Vector3<f64>, gravity: Option<&GravityConditions>) -> bool {
        self.check_cone(target_arm).is_ok_and(|pose| gravity.is_none_or(|g| matches!(self.holds(&pose, g), Hold::Yes)))
    }

    /// Checks an arm-frame point. Without gravity conditions only the cone is
    /// tested; with them, whether the paper's cable scheme can hold it.
    pub fn check(&self, target_arm: &Vector3<f64>, gravity: Option<&GravityConditions>) -> Result<ArmPose, OutOfReach> {
        let pose = self.check_cone(target_arm)?;
        if let Some(g) = gravity {
            self.check_gravity(&pose, g)?;
        }
        Ok(pose)
    }

    /// The cone part of [`Workspace::check`] (finite, distance, pitch), with
    /// its reason: cheap, so [`Workspace::admits`] shares it.
    fn check_cone(&self, target_arm: &Vector3<f64>) -> Result<ArmPose, OutOfReach> {
        if !(target_arm.x.is_finite() && target_arm.y.is_finite() && target_arm.z.is_finite()) {
            return Err(OutOfReach::NotFinite);
        }
        let pose = ArmPose::from_cartesian(target_arm);
        if pose.length_m < self.min_reach_m {
            return Err(OutOfReach::TooNear { distance_m: pose.length_m, min_m: self.min_reach_m });
        }
        if pose.length_m > self.max_reach_m {
            return Err(OutOfReach::TooFar { distance_m: pose.length_m, max_m: self.max_reach_m });
        }
        if pose.pitch_deg > self.max_pitch_deg {
            return Err(OutOfReach::PitchBeyondLimit { pitch_deg: pose.pitch_deg, max_deg: self.max_pitch_deg });
        }
        Ok(pose)
    }

    /// The collar pose (pitch, rotation) that holds `pose` against gravity.
    #[must_use]
    pub fn collar_pose_for(&self, pose: &ArmPose, g: &GravityConditions) -> ArmPose {
        let tip = direction(pose.pitch_deg, pose.rotation_deg);
        let collar = g.sag.collar_direction_for(&tip, pose.length_m, g.pressure_pa, g.tip_mass_kg, &g.gravity_arm);
        let mut c = ArmPose::from_cartesian(&collar);
        c.length_m = pose.length_m;
        c
    }

    fn holds(&self, pose: &ArmPose, g: &GravityConditions) -> Hold {
        let collar = self.collar_pose_for(pose, g);
        if collar.pitch_deg > self.max_pitch_deg {
            return Hold::SagBeyondSteering(collar.pitch_deg);
        }
        if collar.pitch_deg < MIN_WEDGE_PITCH_DEG {
            return Hold::Yes;
        }
        let target_rel = wrap_360(pose.rotation_deg - g.layout.offset_deg);
        let sector = Sector::of_relative_rotation(target_rel);
        let collar_rel = wrap_360(collar.rotation_deg - g.layout.offset_deg);
        let into = short_way_deg(sector.lower_deg(), collar_rel);
        if (-WEDGE_TOLERANCE_DEG..=120.0 + WEDGE_TOLERANCE_DEG).contains(&into) { Hold::Yes } else { Hold::OutOfWedge(sector) }
    }

    fn check_gravity(&self, pose: &ArmPose, g: &GravityConditions) -> Result<(), OutOfReach> {
        match self.holds(pose, g) {
            Hold::Yes => Ok(()),
            Hold::SagBeyondSteering(collar_pitch_deg) => Err(OutOfReach::SagBeyondSteering {
                pitch_deg: pose.pitch_deg,
                collar_pitch_deg,
                max_deg: self.max_pitch_deg,
                pressure_psi: pa_to_psi(g.pressure_pa),
                length_m: pose.length_m,
            }),
            Hold::OutOfWedge(sector) => {
                let (lo, hi) = self.band_around(pose, g);
                Err(OutOfReach::GravityBand {
                    rotation_deg: pose.rotation_deg,
                    band_low_deg: lo,
                    band_high_deg: hi,
                    sector: sector.number(),
                    pressure_psi: pa_to_psi(g.pressure_pa),
                    length_m: pose.length_m,
                })
            }
        }
    }

    /// The contiguous band of rotations around `pose` (same pitch and length)
    /// that the paper's scheme cannot hold. Low end may be negative.
    fn band_around(&self, pose: &ArmPose, g: &GravityConditions) -> (f64, f64) {
        let unheld = |rot: f64| {
            let p = ArmPose { rotation_deg: wrap_360(rot), ..*pose };
            matches!(self.holds(&p, g), Hold::OutOfWedge(_))
        };
        let steps = (360.0 / BAND_STEP_DEG) as usize;
        let mut lo = pose.rotation_deg;
        for _ in 0..steps {
            if !unheld(lo - BAND_STEP_DEG) {
                break;
            }
            lo -= BAND_STEP_DEG;
        }
        let mut hi = pose.rotation_deg;
        for _ in 0..steps {
            hi += BAND_STEP_DEG;
            if !unheld(hi) {
                break;
            }
        }
        let lo = if lo > 180.0 { lo - 360.0 } else { lo };
        let hi = if lo < 0.0 && hi > 180.0 { hi - 360.0 } else { hi };
        (lo, hi)
    }

    /// Every band of rotations the paper's scheme cannot hold at this pitch
    /// and length, as `[low, high)` pairs in degrees (low may be negative).
    #[must_use]
    pub fn gravity_bands(&self, pitch_deg: f64, length_m: f64, g: &GravityConditions) -> Vec<(f64, f64)> {
        let n = (360.0 / BAND_STEP_DEG) as usize;
        let unheld: Vec<bool> = (0..n)
            .map(|i| {
                let p = ArmPose { length_m, pitch_deg, rotation_deg: i as f64 * BAND_STEP_DEG };
                matches!(self.holds(&p, g), Hold::OutOfWedge(_))
            })
            .collect();
        arcs_of(&unheld, BAND_STEP_DEG)
    }
}

/// Contiguous `true` runs of a circular sample set, as `[low, high)` in degrees.
/// A run that wraps through 0 is reported with a negative low end.
#[must_use]
pub fn arcs_of(flags: &[bool], step_deg: f64) -> Vec<(f64, f64)> {
    let n = flags.len();
    if n == 0 {
        return Vec::new();
    }
    if flags.iter().all(|f| *f) {
        return vec![(0.0, 360.0)];
    }
    // Start scanning just after a `false` so that no run is split.
    let start = flags.iter().position(|f| !*f).unwrap_or(0);
    let mut arcs = Vec::new();
    let mut run_start: Option<usize> = None;
    for j in 1..=n {
        let i = (start + j) % n;
        let idx = start + j;
        match (flags[i], run_start) {
            (true, None) => run_start = Some(idx),
            (false, Some(s)) => {
                arcs.push((s, idx));
                run_start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = run_start {
        arcs.push((s, start + n + 1));
    }
    arcs.into_iter()
        .map(|(s, e)| {
            let mut lo = s as f64 * step_deg;
            let mut hi = e as f64 * step_deg;
            while lo >= 360.0 {
                lo -= 360.0;
                hi -= 360.0;
            }
            // Runs that end at or past 360 read better just below 0 (-33..0, not 327..360).
            if hi >= 360.0 {
                lo -= 360.0;
                hi -= 360.0;
            }
            (lo, hi)
        })
        .collect()
}

enum Hold {
    Yes,
    SagBeyondSteering(f64),
    OutOfWedge(Sector),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::psi_to_pa;

    fn conditions(pressure_psi: f64) -> GravityConditions {
        GravityConditions {
            pressure_pa: psi_to_pa(pressure_psi),
            tip_mass_kg: 0.275,
            gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
            sag: SagModel { bending_stiffness_nm_per_rad_per_psi: 4.5, arm_linear_density_kg_per_m: 0.12 },
            layout: MotorLayout::default(),
        }
    }

    #[test]
    fn says_why_a_point_is_out() {
        let w = Workspace::default();
        assert!(matches!(w.check(&Vector3::new(0.1, 0.0, 0.0), None), Err(OutOfReach::TooNear { .. })));
        assert!(matches!(w.check(&Vector3::new(1.5, 0.0, 0.0), None), Err(OutOfReach::TooFar { .. })));
        let steep = ArmPose { length_m: 1.0, pitch_deg: 70.0, rotation_deg: 10.0 }.to_cartesian();
        assert!(matches!(w.check(&steep, None), Err(OutOfReach::PitchBeyondLimit { .. })));
        assert!(matches!(w.check(&Vector3::new(f64::NAN, 0.0, 0.0), None), Err(OutOfReach::NotFinite)));
        let inside = ArmPose { length_m: 1.0, pitch_deg: 30.0, rotation_deg: 90.0 }.to_cartesian();
        assert!(w.check(&inside, None).is_ok());
    }

    #[test]
    fn just_below_motor_one_is_a_gravity_band_at_low_pressure() {
        let w = Workspace::default();
        let g = conditions(3.0);
        let target = ArmPose { length_m: 1.12, pitch_deg: 30.0, rotation_deg: 350.0 }.to_cartesian();
        match w.check(&target, Some(&g)) {
            Err(OutOfReach::GravityBand { band_low_deg, band_high_deg, sector, .. }) => {
                assert_eq!(sector, 3);
                assert!(band_low_deg < -10.0 && band_high_deg <= 0.5, "{band_low_deg}..{band_high_deg}");
            }
            other => panic!("expected a gravity band, got {other:?}"),
        }
        // The same point is fine without gravity and at high pressure the band shrinks.
        assert!(w.check(&target, None).is_ok());
        let bands_hi = w.gravity_bands(30.0, 1.12, &conditions(9.0));
        let bands_lo = w.gravity_bands(30.0, 1.12, &g);
        let width = |b: &Vec<(f64, f64)>| b.iter().map(|(l, h)| h - l).fold(0.0, f64::max);
        assert!(width(&bands_hi) < width(&bands_lo));
    }

    #[test]
    fn the_fast_cone_test_agrees_with_the_check() {
        let w = Workspace::default();
        for i in 0..2000 {
            let f = f64::from(i);
            let p = ArmPose { length_m: 0.1 + (f * 0.37) % 1.3, pitch_deg: (f * 7.3) % 80.0, rotation_deg: (f * 13.1) % 360.0 };
            let c = p.to_cartesian();
            assert_eq!(w.in_cone(&c), w.check(&c, None).is_ok(), "{p:?}");
        }
    }

    proptest::proptest! {
        #[test]
        fn admits_agrees_with_the_check_with_and_without_gravity(
            length_m in 0.0f64..1.5,
            pitch_deg in 0.0f64..90.0,
            rotation_deg in 0.0f64..360.0,
            pressure_psi in 0.0f64..10.0,
        ) {
            let w = Workspace::default();
            let c = ArmPose { length_m, pitch_deg, rotation_deg }.to_cartesian();
            let g = conditions(pressure_psi);
            proptest::prop_assert_eq!(w.admits(&c, None), w.check(&c, None).is_ok());
            proptest::prop_assert_eq!(w.admits(&c, Some(&g)), w.check(&c, Some(&g)).is_ok());
        }
    }

    #[test]
    fn admits_refuses_what_the_check_refuses_in_every_way() {
        let w = Workspace::default();
        let g = conditions(3.0);
        let band = ArmPose { length_m: 1.12, pitch_deg: 30.0, rotation_deg: 350.0 }.to_cartesian();
        for p in [Vector3::new(0.1, 0.0, 0.0), Vector3::new(1.5, 0.0, 0.0), Vector3::new(f64::NAN, 0.0, 0.0), band, Vector3::zeros()] {
            assert_eq!(w.admits(&p, Some(&g)), w.check(&p, Some(&g)).is_ok(), "{p:?}");
        }
        assert!(!w.admits(&band, Some(&g)) && w.admits(&band, None));
    }

    #[test]
    fn arcs_wrap_through_zero() {
        let mut flags = vec![false; 36];
        flags[34] = true;
        flags[35] = true;
        flags[0] = true;
        flags[10] = true;
        let arcs = arcs_of(&flags, 10.0);
        assert!(arcs.contains(&(-20.0, 10.0)), "{arcs:?}");
        assert!(arcs.contains(&(100.0, 110.0)), "{arcs:?}");
        assert_eq!(arcs.len(), 2);
    }
}
