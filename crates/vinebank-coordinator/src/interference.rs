//! The interference rule: neighbouring arms whose cones overlap must not
//! reach into the same space at once.
//!
//! Rule (enforced by the coordinator for every policy, outside them): a pick
//! may start only if, for every pick already running, the two targets are
//! at least `clearance_m` apart and the straight reaches from each collar to
//! its target stay at least half of that apart. Over catching belts a
//! pick's reach is also the straight line from its collar to where it will
//! let go of the fruit, and to where the arm starts (where it let go of
//! its last one): every pair of those lines of two picks stays half the
//! clearance apart. Positions are in the platform frame at the moment of
//! the decision.

use nalgebra::Vector3;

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

/// One arm's reach for the rule: its collar and its target, platform frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// The collar.
    pub collar_m: Vector3<f64>,
    /// The target.
    pub target_m: Vector3<f64>,
    /// Where it will let go of the fruit, over a catching belt.
    pub release_m: Option<Vector3<f64>>,
    /// Where the arm starts from, if not home (where it let go of its last fruit).
    pub start_m: Option<Vector3<f64>>,
}

impl Reach {
    /// A straight reach to `target_m` from home.
    #[must_use]
    pub fn straight(collar_m: Vector3<f64>, target_m: Vector3<f64>) -> Self {
        Self { collar_m, target_m, release_m: None, start_m: None }
    }

    /// The points the body reaches for from the collar.
    fn ends(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        std::iter::once(self.target_m).chain(self.release_m).chain(self.start_m)
    }
}

/// Whether two picks may run at once under the rule.
#[must_use]
pub fn compatible(a: &Reach, b: &Reach, clearance_m: f64) -> bool {
    (a.target_m - b.target_m).norm() >= clearance_m
        && a.ends().all(|p| b.ends().all(|q| segment_distance_m(&a.collar_m, &p, &b.collar_m, &q) >= 0.5 * clearance_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_between_segments() {
        let v = Vector3::new;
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
    fn picks_that_cross_or_share_a_target_are_not_compatible() {
        let v = Vector3::new;
        let a = Reach::straight(v(-0.55, 0.45, 1.25), v(-0.2, 1.3, 1.5));
        let far = Reach::straight(v(0.55, 0.45, 1.25), v(0.8, 1.3, 1.4));
        let same = Reach::straight(v(0.55, 0.45, 1.25), v(-0.1, 1.3, 1.5));
        let crossing = Reach::straight(v(0.55, 0.45, 1.25), v(-0.9, 1.3, 1.25));
        assert!(compatible(&a, &far, 0.3));
        assert!(!compatible(&a, &same, 0.3), "targets 10 cm apart");
        assert!(!compatible(&a, &crossing, 0.3), "the reaches cross");
    }

    #[test]
    fn a_release_or_a_start_off_the_straight_reach_counts_too() {
        let v = Vector3::new;
        // Two arms one above the other, reaching straight out, 1.2 m apart.
        let low = Reach::straight(v(0.0, 0.45, 1.25), v(0.0, 1.3, 1.25));
        let high = Reach::straight(v(0.0, 0.45, 2.45), v(0.0, 1.3, 2.45));
        assert!(compatible(&low, &high, 0.5));
        // The upper one lets go of its fruit lowered close to the lower one's reach.
        let lowering = Reach { release_m: Some(v(0.0, 0.97, 1.4)), ..high };
        assert!(!compatible(&low, &lowering, 0.5), "its way down meets the lower reach");
        assert!(!compatible(&lowering, &low, 0.5), "either way round");
        // Or it starts from such a release.
        let from_low = Reach { start_m: Some(v(0.0, 0.97, 1.4)), ..high };
        assert!(!compatible(&low, &from_low, 0.5));
    }
}
