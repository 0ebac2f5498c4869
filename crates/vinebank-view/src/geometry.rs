//! The shapes the view draws, as plain f32 points (Rerun's precision).
//!
//! Pure: arm-frame geometry from the model, turned into the platform frame
//! by each arm's mount. The recorder hangs everything on the platform under
//! one moving transform, so only the bodies change from frame to frame.

use crate::tuning::BODY_DRAW_STRIDE;

// The drawn points end at the tip.
const _: () = assert!(vinebank_model::body::BODY_SEGMENTS.is_multiple_of(BODY_DRAW_STRIDE));
use nalgebra::Vector3;
use vinebank_coordinator::ArmReach;
use vinebank_model::ArmBody;
use vinebank_model::pose::direction;
use vinebank_msg::ArmStatus;
use vinebank_scene::{OrchardParams, PlatformParams};

/// A point, m, in whatever frame its entity is in.
pub type P3 = [f32; 3];

fn p3(v: &Vector3<f64>) -> P3 {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// An arm's body as drawn, platform frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyShape {
    /// The body from the collar to the tip, bending under gravity.
    pub body: Vec<P3>,
    /// The collar direction the cables hold, as long as the body: the arm
    /// without gravity (the gap to the body is the sag).
    pub collar_line: [P3; 2],
    /// The measured tip.
    pub tip: P3,
}

/// Whether a state has the finite numbers a body needs (tip, length, pressure).
#[must_use]
pub fn drawable(s: &ArmStatus) -> bool {
    s.tip_arm_m.iter().all(|v| v.is_finite()) && s.length_m.is_finite() && s.pressure_pa.is_finite()
}

/// The body of an arm in the state `s`: a curve that leaves the collar along
/// the cable-held direction and ends at the measured tip. None for a state
/// with non-finite numbers (drawn as nothing rather than as garbage).
#[must_use]
pub fn body_shape(reach: &ArmReach, s: &ArmStatus) -> Option<BodyShape> {
    if !drawable(s) {
        return None;
    }
    let tip = Vector3::from(s.tip_arm_m);
    let length_m = s.length_m.max(0.0);
    let tip_dir = if tip.norm() > 1e-6 { tip.normalize() } else { Vector3::x() };
    let g = &reach.gravity;
    let collar = g.sag.collar_direction_for(&tip_dir, length_m, s.pressure_pa, g.tip_mass_kg, &g.gravity_arm);
    let collar = if collar.iter().all(|v| v.is_finite()) && collar.norm() > 1e-9 { collar.normalize() } else { tip_dir };
    // The model's body (the one the interference rule plans with), every
    // [`BODY_DRAW_STRIDE`]th point of it: the same curve on fewer chords.
    let body = ArmBody::bent(&Vector3::zeros(), &collar, &tip)
        .points_m
        .iter()
        .step_by(BODY_DRAW_STRIDE)
        .map(|p| p3(&reach.mount.to_platform(p)))
        .collect();
    Some(BodyShape {
        body,
        collar_line: [p3(&reach.mount.to_platform(&Vector3::zeros())), p3(&reach.mount.to_platform(&(collar * length_m)))],
        tip: p3(&reach.mount.to_platform(&tip)),
    })
}

fn arm_point(reach: &ArmReach, pitch_deg: f64, rotation_deg: f64, r_m: f64) -> P3 {
    p3(&reach.mount.to_platform(&(r_m * direction(pitch_deg, rotation_deg))))
}

fn arc(reach: &ArmReach, pitch_deg: f64, from_deg: f64, to_deg: f64, r_m: f64) -> Vec<P3> {
    let steps = (((to_deg - from_deg).abs() / 5.0).ceil() as usize).max(1);
    (0..=steps).map(|i| arm_point(reach, pitch_deg, from_deg + (to_deg - from_deg) * i as f64 / steps as f64, r_m)).collect()
}

/// The cone workspace as a wireframe, platform frame: the rims at the
/// nearest and farthest reach, the outer cap's meridians and the cone's
/// generators between the two rims.
#[must_use]
pub fn cone_wireframe(reach: &ArmReach) -> Vec<Vec<P3>> {
    let w = &reach.workspace;
    let mut strips = vec![arc(reach, w.max_pitch_deg, 0.0, 360.0, w.max_reach_m), arc(reach, w.max_pitch_deg, 0.0, 360.0, w.min_reach_m)];
    for k in 0..8 {
        let rot = f64::from(k) * 45.0;
        let steps = 12;
        strips.push((0..=steps).map(|i| arm_point(reach, w.max_pitch_deg * f64::from(i) / f64::from(steps), rot, w.max_reach_m)).collect());
        strips.push(vec![arm_point(reach, w.max_pitch_deg, rot, w.min_reach_m), arm_point(reach, w.max_pitch_deg, rot, w.max_reach_m)]);
    }
    strips
}

/// Pitches at which the gravity band is drawn on the outer cap, degrees.
pub const BAND_PITCHES_DEG: [f64; 4] = [15.0, 30.0, 45.0, 60.0];

/// The rotations the paper's cable scheme cannot hold against gravity, as
/// arcs on the outer cap at [`BAND_PITCHES_DEG`] (platform frame), at the
/// arm's operating pressure and full length.
#[must_use]
pub fn gravity_band_arcs(reach: &ArmReach) -> Vec<Vec<P3>> {
    let w = &reach.workspace;
    let mut strips = Vec::new();
    for pitch in BAND_PITCHES_DEG.into_iter().filter(|p| *p <= w.max_pitch_deg + 1e-9) {
        for (lo, hi) in w.gravity_bands(pitch, w.max_reach_m, &reach.gravity) {
            strips.push(arc(reach, pitch, lo, hi, w.max_reach_m));
        }
    }
    strips
}

/// The arm's base frame: collar position and the arm's x, y, z axes (0.15 m), platform frame.
#[must_use]
pub fn base_axes(reach: &ArmReach) -> (P3, [P3; 3]) {
    let origin = reach.mount.to_platform(&Vector3::zeros());
    let axis = |v: Vector3<f64>| p3(&(reach.mount.to_platform(&(0.15 * v)) - origin));
    (p3(&origin), [axis(Vector3::x()), axis(Vector3::y()), axis(Vector3::z())])
}

/// The platform deck under the arms, platform frame: centre and half sizes.
#[must_use]
pub fn deck(reaches: &[ArmReach]) -> (P3, P3) {
    let xs = reaches.iter().map(|r| r.mount.arm_to_platform.translation.vector);
    let (mut lo, mut hi) = (Vector3::new(-0.5, -0.5, 0.0), Vector3::new(0.5, 0.5, 0.0));
    for (i, v) in xs.enumerate() {
        if i == 0 {
            lo = v;
            hi = v;
        }
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    let (x0, x1) = (lo.x - 0.35, hi.x + 0.35);
    let (y0, y1) = (lo.y - 0.9, hi.y + 0.05);
    ([((x0 + x1) / 2.0) as f32, ((y0 + y1) / 2.0) as f32, 0.25], [((x1 - x0) / 2.0) as f32, ((y1 - y0) / 2.0) as f32, 0.25])
}

/// A catching belt as a box 2 cm thick whose top is the padding,
/// platform frame: centre and half sizes.
#[must_use]
pub fn belt(s: &vinebank_model::CatchSurface) -> (P3, P3) {
    let half_z = 0.01;
    (
        [((s.x_m[0] + s.x_m[1]) / 2.0) as f32, ((s.y_m[0] + s.y_m[1]) / 2.0) as f32, (s.z_m - half_z) as f32],
        [((s.x_m[1] - s.x_m[0]) / 2.0) as f32, ((s.y_m[1] - s.y_m[0]) / 2.0) as f32, half_z as f32],
    )
}

/// The mast from the deck up to each collar, platform frame.
#[must_use]
pub fn masts(reaches: &[ArmReach]) -> Vec<[P3; 2]> {
    reaches
        .iter()
        .map(|r| {
            let c = r.mount.arm_to_platform.translation.vector;
            [[c.x as f32, (c.y - 0.08) as f32, 0.5], [c.x as f32, (c.y - 0.08) as f32, c.z as f32]]
        })
        .collect()
}

/// The fruiting wall, row frame: centre and half sizes of its box.
#[must_use]
pub fn canopy_wall(o: &OrchardParams) -> (P3, P3) {
    let (len, depth, h) = (o.row_length_m, o.canopy_depth_m, o.canopy_height_m);
    (
        [(len / 2.0) as f32, (o.canopy_near_y_m + depth / 2.0) as f32, (h / 2.0) as f32],
        [(len / 2.0) as f32, (depth / 2.0) as f32, (h / 2.0) as f32],
    )
}

/// The trunks, row frame: one vertical segment each, in the middle of the wall.
#[must_use]
pub fn trunks(o: &OrchardParams) -> Vec<[P3; 2]> {
    let y = (o.canopy_near_y_m + o.canopy_depth_m / 2.0) as f32;
    o.trunks_x_m().into_iter().map(|x| [[x as f32, y, 0.0], [x as f32, y, o.canopy_height_m as f32]]).collect()
}

/// The platform's path, row frame: the line its origin follows, and the
/// stops of a stop-and-go run.
#[must_use]
pub fn path(p: &PlatformParams) -> (Vec<P3>, Vec<P3>) {
    let line = vec![[p.start_x_m as f32, 0.0, 0.0], [p.end_x_m as f32, 0.0, 0.0]];
    let mut stops = Vec::new();
    if p.mode == vinebank_scene::PlatformMode::StopAndGo && p.stop_spacing_m > 0.0 {
        let mut x = p.start_x_m;
        while x <= p.end_x_m + 1e-9 && stops.len() < 10_000 {
            stops.push([x as f32, 0.0, 0.0]);
            x += p.stop_spacing_m;
        }
    }
    (line, stops)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_config::BankConfig;
    use vinebank_msg::{ArmId, ArmPhase};

    fn reach() -> ArmReach {
        let bank = BankConfig::embedded_default();
        ArmReach::for_bank_arm(&bank.arms[0])
    }

    fn dist(a: P3, b: P3) -> f32 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    #[test]
    fn the_body_runs_from_the_collar_to_the_measured_tip_and_sags_below_the_collar_line() {
        let r = reach();
        let mut s = ArmStatus::synthetic(ArmId(0), 0.0, ArmPhase::Extend, None);
        s.length_m = 1.0;
        s.pressure_pa = r.gravity.pressure_pa;
        // A level arm (pitch 0, straight at the canopy): gravity pulls the tip down.
        let tip_dir = Vector3::new(1.0, 0.0, 0.0);
        let collar = r.gravity.sag.collar_direction_for(&tip_dir, 1.0, s.pressure_pa, r.gravity.tip_mass_kg, &r.gravity.gravity_arm);
        s.tip_arm_m = tip_dir.into();
        let b = body_shape(&r, &s).unwrap();
        let collar_pos = r.mount.arm_to_platform.translation.vector;
        assert!(dist(b.body[0], p3(&collar_pos)) < 1e-5);
        assert!(dist(*b.body.last().unwrap(), b.tip) < 1e-5);
        assert_eq!(b.body.len(), vinebank_model::body::BODY_SEGMENTS / BODY_DRAW_STRIDE + 1);
        // The cables hold the collar above the tip direction, so the collar line ends higher than the tip.
        assert!(collar.z.abs() > 1e-4 || collar.y.abs() > 1e-4, "gravity must move the collar direction: {collar:?}");
        assert!(b.collar_line[1][2] > b.tip[2], "collar line {:?} vs tip {:?}", b.collar_line, b.tip);
    }

    #[test]
    fn the_drawn_body_keeps_to_the_models_curve_within_a_few_millimetres() {
        // The model's points the drawing leaves out, against the drawn
        // chords, at the bank's longest arm (1.2 m) with its chord 15
        // degrees off the collar direction.
        let r = reach();
        let length_m = r.workspace.max_reach_m;
        let collar_dir = Vector3::x();
        let tip = length_m * Vector3::new(15f64.to_radians().cos(), 0.0, -15f64.to_radians().sin());
        let model = ArmBody::bent(&Vector3::zeros(), &collar_dir, &tip).points_m;
        let drawn: Vec<Vector3<f64>> = model.iter().step_by(BODY_DRAW_STRIDE).copied().collect();
        let mut worst_m: f64 = 0.0;
        for (i, p) in model.iter().enumerate() {
            let (a, b) = (drawn[i / BODY_DRAW_STRIDE], drawn[(i / BODY_DRAW_STRIDE + 1).min(drawn.len() - 1)]);
            let ab = b - a;
            let t = if ab.norm() > 0.0 { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
            worst_m = worst_m.max((p - (a + t * ab)).norm());
        }
        assert!(worst_m < 0.006, "a left-out point {:.1} mm off the drawn body (its radius: 25 mm)", worst_m * 1e3);
        assert!(worst_m > 0.0, "the premise: the body bends");
    }

    #[test]
    fn a_state_with_nan_draws_no_body() {
        let mut s = ArmStatus::synthetic(ArmId(0), 0.0, ArmPhase::Idle, None);
        s.tip_arm_m[1] = f64::NAN;
        assert!(body_shape(&reach(), &s).is_none());
    }

    #[test]
    fn the_wireframe_lies_on_the_cone_and_the_bands_on_its_cap() {
        let r = reach();
        let origin = p3(&r.mount.arm_to_platform.translation.vector);
        let w = r.workspace;
        for strip in cone_wireframe(&r) {
            for p in strip {
                let d = f64::from(dist(p, origin));
                assert!(d > w.min_reach_m - 1e-4 && d < w.max_reach_m + 1e-4, "{d}");
            }
        }
        let bands = gravity_band_arcs(&r);
        assert!(!bands.is_empty(), "the paper's arm has a gravity band");
        for p in bands.iter().flatten() {
            assert!((f64::from(dist(*p, origin)) - w.max_reach_m).abs() < 1e-4);
        }
    }

    #[test]
    fn the_scenery_follows_the_config() {
        let bank = BankConfig::embedded_default();
        let (c, h) = canopy_wall(&bank.orchard);
        assert!((f64::from(c[1] - h[1]) - bank.orchard.canopy_near_y_m).abs() < 1e-5, "the wall starts at the canopy face");
        assert_eq!(trunks(&bank.orchard).len(), bank.orchard.trunks_x_m().len());
        let (line, _) = path(&bank.platform);
        assert_eq!(line[0][0], bank.platform.start_x_m as f32);
        let reaches: Vec<ArmReach> = bank.arms.iter().map(ArmReach::for_bank_arm).collect();
        let (dc, dh) = deck(&reaches);
        for r in &reaches {
            let x = r.mount.arm_to_platform.translation.vector.x as f32;
            assert!(x > dc[0] - dh[0] && x < dc[0] + dh[0]);
        }
        assert_eq!(masts(&reaches).len(), reaches.len());
    }
}
