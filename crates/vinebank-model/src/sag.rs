//! Gravity sag: how far the arm's weight and tip load bend it downwards.
//!
//! The inflated fabric arm is a cantilever whose bending stiffness grows
//! linearly with pressure (the wrinkling moment of an inflated beam is
//! proportional to pressure). The cables set the *collar direction*; gravity
//! then rotates the tip direction towards gravity by a sag angle
//!
//! `sag = M / (c * p)`, with `M = g * L * (m_tip + rho * L / 2) * sin(angle(collar, gravity))`,
//!
//! capped so the arm never sags past hanging straight down. `c` was
//! calibrated so that the paper's arm (1.12 m, 3 psi, 275 g mount, 0/120/240
//! layout) cannot hold rotations in [-33, 0) deg with the paper's cable
//! scheme (see `config/arm.toml`). The same function drives the simulated
//! plant and the workspace check, so planner and arm agree.

use crate::units::{GRAVITY_MPS2, pa_to_psi};
use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

/// Parameters of the gravity sag model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SagModel {
    /// Bending stiffness of the inflated arm per psi of pressure, N*m/rad/psi.
    pub bending_stiffness_nm_per_rad_per_psi: f64,
    /// Mass of the everted fabric per metre of arm, kg/m.
    pub arm_linear_density_kg_per_m: f64,
}

impl SagModel {
    /// The sag angle (rad) for a collar direction, arm length, pressure and tip mass.
    #[must_use]
    pub fn sag_angle_rad(
        &self,
        collar_dir: &Vector3<f64>,
        length_m: f64,
        pressure_pa: f64,
        tip_mass_kg: f64,
        gravity: &Unit<Vector3<f64>>,
    ) -> f64 {
        let cos_to_g = collar_dir.dot(gravity).clamp(-1.0, 1.0);
        let lever = (1.0 - cos_to_g * cos_to_g).max(0.0).sqrt();
        let length_m = length_m.max(0.0);
        let mass = tip_mass_kg.max(0.0) + self.arm_linear_density_kg_per_m * length_m / 2.0;
        let moment_nm = GRAVITY_MPS2 * length_m * mass * lever;
        let stiffness = self.bending_stiffness_nm_per_rad_per_psi * pa_to_psi(pressure_pa).max(0.0);
        if moment_nm <= 0.0 {
            return 0.0;
        }
        if stiffness <= 0.0 {
            return cos_to_g.acos();
        }
        let sag = moment_nm / stiffness;
        // The cap (never past hanging down) only matters when the sag is
        // large or the arm already points down; skip the acos otherwise.
        if sag < 0.5 && cos_to_g < 0.5_f64.cos() { sag } else { sag.min(cos_to_g.acos()) }
    }

    /// The tip direction that gravity makes of a collar direction.
    #[must_use]
    pub fn tip_direction(
        &self,
        collar_dir: &Vector3<f64>,
        length_m: f64,
        pressure_pa: f64,
        tip_mass_kg: f64,
        gravity: &Unit<Vector3<f64>>,
    ) -> Vector3<f64> {
        let sag = self.sag_angle_rad(collar_dir, length_m, pressure_pa, tip_mass_kg, gravity);
        rotate_towards(collar_dir, gravity, sag)
    }

    /// The collar direction whose sagged tip points along `tip_dir`: the
    /// direction the cables must hold to put the tip there.
    #[must_use]
    pub fn collar_direction_for(
        &self,
        tip_dir: &Vector3<f64>,
        length_m: f64,
        pressure_pa: f64,
        tip_mass_kg: f64,
        gravity: &Unit<Vector3<f64>>,
    ) -> Vector3<f64> {
        // Solve s = sag(rotate(tip, -s)) for the scalar s: a few fixed-point
        // steps to get close, then secant steps (converges in a handful).
        let f = |s: f64| self.sag_angle_rad(&rotate_towards(tip_dir, gravity, -s), length_m, pressure_pa, tip_mass_kg, gravity);
        let (mut s0, mut g0) = (0.0, f(0.0));
        let mut s1 = g0;
        let mut g1 = f(s1) - s1;
        g0 -= s0;
        for _ in 0..40 {
            if g1.abs() < 1e-12 {
                break;
            }
            let denom = g1 - g0;
            let next = if denom.abs() > 1e-15 { s1 - g1 * (s1 - s0) / denom } else { s1 + g1 };
            let next = if next.is_finite() { next.clamp(0.0, std::f64::consts::PI) } else { s1 + g1 };
            s0 = s1;
            g0 = g1;
            s1 = next;
            g1 = f(s1) - s1;
        }
        rotate_towards(tip_dir, gravity, -s1)
    }
}

/// Rotates unit vector `d` towards `g` by `angle_rad` (away for negative
/// angles) in the plane the two span. Leaves `d` alone when it is parallel to `g`.
#[must_use]
pub fn rotate_towards(d: &Vector3<f64>, g: &Unit<Vector3<f64>>, angle_rad: f64) -> Vector3<f64> {
    let g_perp = g.into_inner() - d * d.dot(g);
    let n = g_perp.norm();
    if n < 1e-12 || angle_rad == 0.0 {
        return *d;
    }
    let (s, c) = angle_rad.sin_cos();
    d * c + g_perp * (s / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::psi_to_pa;

    fn sag() -> SagModel {
        SagModel { bending_stiffness_nm_per_rad_per_psi: 4.5, arm_linear_density_kg_per_m: 0.12 }
    }

    fn down() -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0))
    }

    #[test]
    fn sag_grows_with_length_and_mass_and_shrinks_with_pressure() {
        let s = sag();
        let d = Vector3::x();
        let base = s.sag_angle_rad(&d, 1.0, psi_to_pa(5.0), 0.3, &down());
        assert!(s.sag_angle_rad(&d, 1.2, psi_to_pa(5.0), 0.3, &down()) > base);
        assert!(s.sag_angle_rad(&d, 1.0, psi_to_pa(5.0), 0.6, &down()) > base);
        assert!(s.sag_angle_rad(&d, 1.0, psi_to_pa(8.0), 0.3, &down()) < base);
        assert!(base > 0.0);
    }

    #[test]
    fn never_sags_past_hanging_down() {
        let s = sag();
        let d = Vector3::x();
        let a = s.sag_angle_rad(&d, 1.2, 0.0, 1.0, &down());
        assert!((a - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let tip = s.tip_direction(&d, 1.2, 0.0, 1.0, &down());
        assert!((tip - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
    }

    #[test]
    fn collar_direction_inverts_the_sag() {
        let s = sag();
        let target = crate::pose::direction(30.0, 45.0);
        let collar = s.collar_direction_for(&target, 1.1, psi_to_pa(4.0), 0.3, &down());
        let tip = s.tip_direction(&collar, 1.1, psi_to_pa(4.0), 0.3, &down());
        assert!((tip - target).norm() < 1e-9);
        assert!(collar.z > target.z, "the collar must point above the tip");
    }
}
