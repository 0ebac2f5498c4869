//! An arm's body as one shape for everyone who needs it: the curve from
//! the collar to the tip that gravity bends, what it is through a pick,
//! and how near two bodies come.
//!
//! The cables hold the collar direction; gravity turns the tip down from
//! it by the sag angle ([`crate::sag`]). Only the two ends are modelled;
//! between them the body is the quadratic curve that leaves the collar
//! along the collar direction and ends at the tip (its control point half
//! the tip's distance out along the collar direction), so it bulges above
//! the straight collar-to-tip line by about a quarter of the sag angle
//! times the length. The simulated world's interference check, the
//! coordinator's interference rule and the viewer all use this one shape:
//! the rule is judged by the body it plans with.

use crate::drive::LoadedPressure;
use crate::workspace::GravityConditions;
use nalgebra::Vector3;

/// Segments of a body's curve: at the bank's lengths and sags the curve
/// lies within a millimetre of its chords.
pub const BODY_SEGMENTS: usize = 8;

/// An arm's body: points along its centre line from the collar to the tip,
/// in whatever frame they were made in, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmBody {
    /// From the collar (first) to the tip (last).
    pub points_m: [Vector3<f64>; BODY_SEGMENTS + 1],
}

impl ArmBody {
    /// The body from `collar_m`, leaving it along `collar_dir` (a unit
    /// vector; the cables' direction), to the tip at `tip_m`. A collar
    /// direction that is not finite gives the straight body.
    #[must_use]
    pub fn bent(collar_m: &Vector3<f64>, collar_dir: &Vector3<f64>, tip_m: &Vector3<f64>) -> Self {
        let chord = tip_m - collar_m;
        let dir = if collar_dir.iter().all(|v| v.is_finite()) && collar_dir.norm() > 1e-9 {
            collar_dir.normalize()
        } else {
            chord.try_normalize(1e-12).unwrap_or_else(Vector3::x)
        };
        let control = dir * (0.5 * chord.norm());
        let points_m = std::array::from_fn(|i| {
            let t = i as f64 / BODY_SEGMENTS as f64;
            collar_m + 2.0 * (1.0 - t) * t * control + t * t * chord
        });
        Self { points_m }
    }

    /// The straight body from `collar_m` to `tip_m` (no sag).
    #[must_use]
    pub fn straight(collar_m: &Vector3<f64>, tip_m: &Vector3<f64>) -> Self {
        Self::bent(collar_m, &(tip_m - collar_m), tip_m)
    }

    /// The same body with every point mapped (into another frame).
    #[must_use]
    pub fn mapped(&self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Self {
        Self { points_m: self.points_m.map(|p| f(&p)) }
    }

    /// The collar end.
    #[must_use]
    pub fn collar_m(&self) -> Vector3<f64> {
        self.points_m[0]
    }

    /// The tip end.
    #[must_use]
    pub fn tip_m(&self) -> Vector3<f64> {
        self.points_m[BODY_SEGMENTS]
    }

    /// The least distance between the two bodies' centre lines, m.
    #[must_use]
    pub fn distance_m(&self, other: &Self) -> f64 {
        let mut best = f64::INFINITY;
        for a in self.points_m.windows(2) {
            for b in other.points_m.windows(2) {
                best = best.min(segment_distance_m(&a[0], &a[1], &b[0], &b[1]));
            }
        }
        best
    }

    /// Whether the two centre lines stay at least `gap_m` apart (a box
    /// test first: most pairs of a bank are far apart).
    #[must_use]
    pub fn clear_of(&self, other: &Self, gap_m: f64) -> bool {
        self.clear_of_boxed(&self.bounds_m(), other, &other.bounds_m(), gap_m)
    }

    /// [`ArmBody::clear_of`] with each body's [`ArmBody::bounds_m`] worked
    /// out already: for a body tested against many (an interference check
    /// tests every body of one pick against every body of another). The
    /// same answer as `clear_of`, bit for bit: the same box gap, and the
    /// nearest pair of segments compared with the gap, stopping at the
    /// first pair nearer than it.
    #[must_use]
    pub fn clear_of_boxed(&self, mine: &BodyBox, other: &Self, theirs: &BodyBox, gap_m: f64) -> bool {
        box_gap_between_m(mine, theirs) >= gap_m || self.stays_apart(other, gap_m)
    }

    /// Whether `distance_m(other) >= gap_m`, stopping at the first pair of
    /// segments nearer than `gap_m` (a NaN distance never counts as
    /// nearer, as `f64::min` skips it; a NaN gap is never kept).
    ///
    /// A pair of segments whose boxes lie more than [`SEGMENT_BOX_MARGIN_M`]
    /// beyond the gap apart is passed without its distance: the distance
    /// is at least the box gap, and the margin is far wider than the
    /// rounding of either figure, so the answer is the one the distance
    /// would give.
    fn stays_apart(&self, other: &Self, gap_m: f64) -> bool {
        let limit_sq = (gap_m + SEGMENT_BOX_MARGIN_M) * (gap_m + SEGMENT_BOX_MARGIN_M);
        let theirs: [BodyBox; BODY_SEGMENTS] = std::array::from_fn(|j| segment_box(&other.points_m[j], &other.points_m[j + 1]));
        for a in self.points_m.windows(2) {
            let mine = segment_box(&a[0], &a[1]);
            for (b, tb) in other.points_m.windows(2).zip(&theirs) {
                if box_gap_sq_m2(&mine, tb) >= limit_sq {
                    continue;
                }
                if segment_distance_m(&a[0], &a[1], &b[0], &b[1]) < gap_m {
                    return false;
                }
            }
        }
        !gap_m.is_nan()
    }

    /// How far apart the boxes around the two bodies are, m: never more
    /// than [`ArmBody::distance_m`], and cheap.
    #[must_use]
    pub fn box_gap_m(&self, other: &Self) -> f64 {
        box_gap_between_m(&self.bounds_m(), &other.bounds_m())
    }

    /// The box around the body, m (low corner, high corner).
    #[must_use]
    pub fn bounds_m(&self) -> BodyBox {
        let mut lo = self.points_m[0];
        let mut hi = lo;
        for p in &self.points_m[1..] {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }
}

/// The box around a body, m (low corner, high corner): [`ArmBody::bounds_m`].
pub type BodyBox = (Vector3<f64>, Vector3<f64>);

/// How far apart two boxes are, m: [`ArmBody::box_gap_m`] of bodies whose
/// boxes are worked out already (never more than their distance).
#[must_use]
pub fn box_gap_between_m((lo_a, hi_a): &BodyBox, (lo_b, hi_b): &BodyBox) -> f64 {
    (0..3).map(|k| (lo_a[k] - hi_b[k]).max(lo_b[k] - hi_a[k]).max(0.0)).fold(0.0, |s, d| s + d * d).sqrt()
}

/// How far beyond the gap two segments' boxes must lie apart for the
/// segments to be passed without their distance, m: a micrometre, some
/// nine orders of magnitude above the rounding of a distance between
/// points a few metres from the origin.
const SEGMENT_BOX_MARGIN_M: f64 = 1e-6;

/// The box around one segment.
fn segment_box(p: &Vector3<f64>, q: &Vector3<f64>) -> BodyBox {
    (p.inf(q), p.sup(q))
}

/// The square of the gap between two boxes, m². (A segment with a NaN end
/// is passed here or by its NaN distance: either way it is never nearer
/// than the gap, as before.)
fn box_gap_sq_m2((lo_a, hi_a): &BodyBox, (lo_b, hi_b): &BodyBox) -> f64 {
    let mut sum = 0.0;
    for k in 0..3 {
        let d = (lo_a[k] - hi_b[k]).max(lo_b[k] - hi_a[k]).max(0.0);
        sum += d * d;
    }
    sum
}

/// What shapes an arm's body through a pick besides gravity's conditions
/// at its operating pressure: the pull that breaks the stem and the
/// heaviest fruit it may then hold, at the pressure it carries it at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickLoads {
    /// The pull that breaks the stem, m (the sequencer's `detach_pull_m`).
    pub detach_pull_m: f64,
    /// The heaviest fruit planned for, kg.
    pub fruit_mass_max_kg: f64,
    /// The pressure a fruit is carried at (the sequencer's schedule).
    pub loaded: LoadedPressure,
    /// The length a held fruit is reeled in to without belts, m (the
    /// sequencer's `release_length_m`: the catcher under the collar).
    pub reel_to_m: f64,
}

/// The bodies an arm takes through a pick, arm frame: what the
/// coordinator's interference rule keeps apart.
impl PickLoads {
    /// The body reaching with its tip at `tip_arm_m` (gripper on, no
    /// fruit, at `g`'s pressure), and the collar direction that puts the tip there.
    #[must_use]
    pub fn reaching(&self, g: &GravityConditions, tip_arm_m: &Vector3<f64>) -> (ArmBody, Vector3<f64>) {
        self.tip_at(g, tip_arm_m, g.tip_mass_kg, g.pressure_pa)
    }

    /// The body holding the heaviest fruit with its tip at `tip_arm_m`, at
    /// the carrying pressure for that length.
    #[must_use]
    pub fn carrying(&self, g: &GravityConditions, tip_arm_m: &Vector3<f64>) -> ArmBody {
        let pressure_pa = self.loaded.at_length_pa(tip_arm_m.norm());
        self.tip_at(g, tip_arm_m, g.tip_mass_kg + self.fruit_mass_max_kg, pressure_pa).0
    }

    /// The body just after the pull from a reach of `length_m` along
    /// `collar_dir`: the cables still hold the reach's collar direction,
    /// and the heaviest fruit at the carrying pressure droops the tip.
    #[must_use]
    pub fn pulled(&self, g: &GravityConditions, collar_dir: &Vector3<f64>, length_m: f64) -> ArmBody {
        self.held(g, collar_dir, length_m - self.detach_pull_m)
    }

    /// The body holding the heaviest fruit at `length_m` with the cables
    /// holding `collar_dir`, at the carrying pressure for that length: what
    /// the arm is while it reels its fruit in along its reach.
    #[must_use]
    pub fn held(&self, g: &GravityConditions, collar_dir: &Vector3<f64>, length_m: f64) -> ArmBody {
        let length_m = length_m.max(0.0);
        let pressure_pa = self.loaded.at_length_pa(length_m);
        let tip_dir = g.sag.tip_direction(collar_dir, length_m, pressure_pa, g.tip_mass_kg + self.fruit_mass_max_kg, &g.gravity_arm);
        ArmBody::bent(&Vector3::zeros(), collar_dir, &(tip_dir * length_m))
    }

    /// The collar direction that holds the heaviest fruit with its tip at
    /// `tip_arm_m` (at the carrying pressure for that length).
    #[must_use]
    pub fn carrying_collar(&self, g: &GravityConditions, tip_arm_m: &Vector3<f64>) -> Vector3<f64> {
        let pressure_pa = self.loaded.at_length_pa(tip_arm_m.norm());
        self.tip_at(g, tip_arm_m, g.tip_mass_kg + self.fruit_mass_max_kg, pressure_pa).1
    }

    fn tip_at(&self, g: &GravityConditions, tip_arm_m: &Vector3<f64>, mass_kg: f64, pressure_pa: f64) -> (ArmBody, Vector3<f64>) {
        let length_m = tip_arm_m.norm();
        let tip_dir = tip_arm_m.try_normalize(1e-9).unwrap_or_else(Vector3::x);
        let collar = g.sag.collar_direction_for(&tip_dir, length_m, pressure_pa, mass_kg, &g.gravity_arm);
        (ArmBody::bent(&Vector3::zeros(), &collar, tip_arm_m), collar)
    }
}

/// The shortest distance between segments `p0-p1` and `q0-q1`, m.
#[must_use]
pub fn segment_distance_m(p0: &Vector3<f64>, p1: &Vector3<f64>, q0: &Vector3<f64>, q1: &Vector3<f64>) -> f64 {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let eps = 1e-12;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p0 + d1 * s) - (q0 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::PayloadLimit;
    use crate::paper::MotorLayout;
    use crate::sag::SagModel;
    use crate::units::psi_to_pa;
    use nalgebra::Unit;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    fn conditions() -> GravityConditions {
        GravityConditions {
            pressure_pa: psi_to_pa(8.0),
            tip_mass_kg: 0.725,
            gravity_arm: Unit::new_normalize(v(0.0, 0.0, -1.0)),
            sag: SagModel { bending_stiffness_nm_per_rad_per_psi: 4.5, arm_linear_density_kg_per_m: 0.12 },
            layout: MotorLayout::default(),
        }
    }

    fn loads() -> PickLoads {
        PickLoads {
            detach_pull_m: 0.08,
            fruit_mass_max_kg: 0.3,
            loaded: LoadedPressure {
                limit: PayloadLimit { kg_per_psi: 0.14, reference_length_m: 1.2 },
                payload_kg: 0.75,
                margin: 1.1,
                floor_pa: psi_to_pa(2.0),
                ceiling_pa: psi_to_pa(10.0),
            },
            reel_to_m: 0.3,
        }
    }

    #[test]
    fn distances_between_segments() {
        // Parallel, 1 m apart.
        assert!((segment_distance_m(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0), &v(0.0, 1.0, 0.0), &v(1.0, 1.0, 0.0)) - 1.0).abs() < 1e-12);
        // Crossing.
        assert!(segment_distance_m(&v(0.0, 0.0, 0.0), &v(1.0, 1.0, 0.0), &v(0.0, 1.0, 0.0), &v(1.0, 0.0, 0.0)) < 1e-12);
        // Skew, end points nearest.
        assert!(
            (segment_distance_m(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0), &v(2.0, 0.0, 1.0), &v(2.0, 0.0, 3.0)) - 2f64.sqrt()).abs() < 1e-12
        );
        // A point against a segment.
        assert!((segment_distance_m(&v(0.5, 0.3, 0.0), &v(0.5, 0.3, 0.0), &v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_body_leaves_the_collar_along_the_cables_and_ends_at_the_tip() {
        let collar_dir = v(1.0, 0.0, 0.3).normalize();
        let tip = v(1.0, 0.0, 0.0);
        let b = ArmBody::bent(&Vector3::zeros(), &collar_dir, &tip);
        assert_eq!(b.collar_m(), Vector3::zeros());
        assert!((b.tip_m() - tip).norm() < 1e-12);
        let first = (b.points_m[1] - b.points_m[0]).normalize();
        assert!((first - collar_dir).norm() < 0.05, "leaves along the cables: {first}");
        assert!(b.points_m[BODY_SEGMENTS / 2].z > 0.05, "bulges above the chord: {}", b.points_m[BODY_SEGMENTS / 2]);
        let straight = ArmBody::straight(&Vector3::zeros(), &tip);
        assert!(straight.points_m.iter().all(|p| p.z.abs() < 1e-12 && p.y.abs() < 1e-12));
    }

    #[test]
    fn two_bodies_are_as_near_as_their_nearest_points() {
        let low = ArmBody::straight(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0));
        let high = ArmBody::straight(&v(0.0, 0.0, 0.5), &v(1.0, 0.0, 0.5));
        assert!((low.distance_m(&high) - 0.5).abs() < 1e-12);
        assert!(low.clear_of(&high, 0.4) && !low.clear_of(&high, 0.6));
        // The upper one bent down towards the lower one's tip.
        let drooped = ArmBody::bent(&v(0.0, 0.0, 0.5), &Vector3::x(), &v(1.0, 0.0, 0.1));
        assert!(drooped.distance_m(&low) < 0.11 && !drooped.clear_of(&low, 0.2));
        // Far apart boxes are clear without the segment test.
        let far = ArmBody::straight(&v(5.0, 5.0, 5.0), &v(6.0, 5.0, 5.0));
        assert!(far.clear_of(&low, 1.0));
        for (a, b) in [(&far, &low), (&drooped, &low), (&high, &low)] {
            assert!(a.box_gap_m(b) <= a.distance_m(b) + 1e-12, "the box gap is a lower bound");
        }
        assert!(far.box_gap_m(&low) > 6.0);
    }

    proptest::proptest! {
        #[test]
        fn the_boxed_clear_test_agrees_with_the_distance_bit_for_bit(
            a in proptest::array::uniform6(-1.0f64..1.0),
            b in proptest::array::uniform6(-1.0f64..1.0),
            bend in proptest::array::uniform3(-1.0f64..1.0),
            gap_m in 0.0f64..1.5,
        ) {
            let body = |p: [f64; 6]| ArmBody::bent(&v(p[0], p[1], p[2]), &v(bend[0], bend[1], bend[2]), &v(p[3], p[4], p[5]));
            let (x, y) = (body(a), body(b));
            let by_distance = x.box_gap_m(&y) >= gap_m || x.distance_m(&y) >= gap_m;
            proptest::prop_assert_eq!(x.clear_of(&y, gap_m), by_distance);
            proptest::prop_assert_eq!(x.clear_of_boxed(&x.bounds_m(), &y, &y.bounds_m(), gap_m), by_distance);
        }

        /// With the gap within a nanometre of the bodies' distance (where
        /// passing segments by their boxes could go wrong if it were not
        /// exact), the answer is still the distance's.
        #[test]
        fn the_segment_boxes_pass_nothing_the_distance_would_not(
            a in proptest::array::uniform6(-1.0f64..1.0),
            b in proptest::array::uniform6(-1.0f64..1.0),
            bend in proptest::array::uniform3(-1.0f64..1.0),
            off_m in -1e-9f64..1e-9,
        ) {
            let body = |p: [f64; 6]| ArmBody::bent(&v(p[0], p[1], p[2]), &v(bend[0], bend[1], bend[2]), &v(p[3], p[4], p[5]));
            let (x, y) = (body(a), body(b));
            let gap_m = (x.distance_m(&y) + off_m).max(0.0);
            let by_distance = x.box_gap_m(&y) >= gap_m || x.distance_m(&y) >= gap_m;
            proptest::prop_assert_eq!(x.clear_of(&y, gap_m), by_distance);
        }
    }

    #[test]
    fn a_nan_gap_is_never_kept_and_a_nan_body_only_where_the_distance_says() {
        let low = ArmBody::straight(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0));
        let high = ArmBody::straight(&v(0.0, 0.0, 0.5), &v(1.0, 0.0, 0.5));
        assert!(!low.clear_of(&high, f64::NAN));
        let broken = ArmBody { points_m: [v(f64::NAN, 0.0, 0.0); BODY_SEGMENTS + 1] };
        let by_distance = low.box_gap_m(&broken) >= 0.2 || low.distance_m(&broken) >= 0.2;
        assert_eq!(low.clear_of(&broken, 0.2), by_distance);
    }

    #[test]
    fn the_reaching_body_ends_at_its_target_and_the_pulled_one_droops_below_it() {
        let g = conditions();
        let target = v(1.0, 0.3, 0.0);
        let (reach, collar) = loads().reaching(&g, &target);
        assert!((reach.tip_m() - target).norm() < 1e-9);
        assert!(collar.z > 0.0, "the cables aim above the target: {collar}");
        let pulled = loads().pulled(&g, &collar, target.norm());
        let tip = pulled.tip_m();
        assert!((tip.norm() - (target.norm() - 0.08)).abs() < 1e-9, "shorter by the pull");
        assert!(tip.z < -0.01, "the fruit's weight at the carrying pressure drops it: {tip}");
        // Carrying to a point ends there, bent more than reaching it empty.
        let carried = loads().carrying(&g, &target);
        assert!((carried.tip_m() - target).norm() < 1e-9);
        assert!(carried.points_m[BODY_SEGMENTS / 2].z > reach.points_m[BODY_SEGMENTS / 2].z);
        // Reeled in along the pull's collar direction, it still droops.
        let half = loads().held(&g, &collar, 0.6);
        assert!((half.tip_m().norm() - 0.6).abs() < 1e-9 && half.tip_m().z < 0.0, "{}", half.tip_m());
        let c = loads().carrying_collar(&g, &target);
        assert!((loads().held(&g, &c, target.norm()).tip_m() - target).norm() < 1e-6, "the carrying collar holds the tip there");
    }
}
