//! The interference rule: neighbouring arms whose cones overlap must not
//! reach into the same space at once.
//!
//! Rule (enforced by the coordinator for every policy, outside them): a pick
//! may start only if every body it will take stays at least `gap_m` (centre
//! line to centre line) from every body each running pick will take. A
//! body is the model's sagging curve ([`vinebank_model::body`]), not a
//! straight line. A pick's bodies: reaching the fruit (gripper on, at the
//! operating pressure); from where the arm let go of its last fruit, the
//! way from there to the fruit; without belts, the pull that breaks the
//! stem and the reel-in to the catcher under the collar (the cables holding
//! the reach's direction while the heaviest fruit, at the carrying
//! pressure, droops the tip); over belts, the pull and the way down to
//! where it lets go. An arm holding its fruit off the tree is taken from
//! its last reported tip, between its tip kept on its line and drooped.
//! Positions are in the platform frame at the moment of the decision.

use crate::reach::ArmReach;
use crate::tuning::MOVE_STEPS;
use nalgebra::Vector3;
pub use vinebank_model::body::segment_distance_m;
use vinebank_model::{ArmBody, BodyBox};

/// The bodies one arm takes through a pick, platform frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PickSweep {
    collar_m: Vector3<f64>,
    /// The farthest any point of a body lies from the collar, m.
    radius_m: f64,
    bodies: Vec<ArmBody>,
    /// Each body's box, worked out once for all the bodies it is tested against.
    boxes: Vec<BodyBox>,
}

impl PickSweep {
    /// A pick by `reach`'s arm of the fruit at `target_m`: reaching it and
    /// the pull; over belts carrying it to `release_m`; from `start_m`
    /// (where it let go of its last fruit) rather than home, the way from
    /// there. Points in the platform frame.
    #[must_use]
    pub fn pick(reach: &ArmReach, target_m: &Vector3<f64>, release_m: Option<&Vector3<f64>>, start_m: Option<&Vector3<f64>>) -> Self {
        let (g, loads) = (&reach.gravity, &reach.loads);
        let target = reach.mount.to_arm(target_m);
        let (at_fruit, collar_dir) = loads.reaching(g, &target);
        let mut bodies = vec![at_fruit];
        if let Some(start) = start_m.map(|p| reach.mount.to_arm(p)) {
            bodies.extend(std::iter::once(start).chain(between(&start, &target)).map(|p| loads.reaching(g, &p).0));
        }
        match release_m.map(|p| reach.mount.to_arm(p)) {
            Some(release) => {
                bodies.push(loads.pulled(g, &collar_dir, target.norm()));
                bodies.extend(between(&target, &release).chain(std::iter::once(release)).map(|p| loads.carrying(g, &p)));
            }
            None => bodies.extend(reeling_in(reach, &collar_dir, target.norm() - loads.detach_pull_m)),
        }
        Self::of(reach, bodies)
    }

    /// An arm standing with its tip at `tip_m` (platform frame), holding a
    /// fruit or not: all that is known of an arm that stopped talking, or
    /// rests where it let go of its last fruit.
    #[must_use]
    pub fn standing(reach: &ArmReach, tip_m: &Vector3<f64>, holding: bool) -> Self {
        let (g, loads) = (&reach.gravity, &reach.loads);
        let tip = reach.mount.to_arm(tip_m);
        let body = if holding { loads.carrying(g, &tip) } else { loads.reaching(g, &tip).0 };
        Self::of(reach, vec![body])
    }

    /// An arm holding its fruit off the tree with its tip at `tip_m`, on
    /// its way to let go of it at `release_m` over a belt (or, without
    /// belts, reeling in under its collar). Platform frame.
    #[must_use]
    pub fn carrying(reach: &ArmReach, tip_m: &Vector3<f64>, release_m: Option<&Vector3<f64>>) -> Self {
        let (g, loads) = (&reach.gravity, &reach.loads);
        let tip = reach.mount.to_arm(tip_m);
        let bodies = match release_m.map(|p| reach.mount.to_arm(p)) {
            Some(release) => {
                std::iter::once(tip).chain(between(&tip, &release)).chain(std::iter::once(release)).map(|p| loads.carrying(g, &p)).collect()
            }
            // Reeled in along its reach, between two bodies: the tip kept on
            // the line (the steering's feedforward knows the fruit) and the
            // tip drooped by the fruit under the cables' reach direction (it
            // does not); the plant's lies between. (A collar direction
            // inferred from the tip alone is not enough: the detach pull
            // lifts the tip for a moment.)
            None => reeling_in(reach, &loads.carrying_collar(g, &tip), tip.norm())
                .chain(reeling_in(reach, &loads.reaching(g, &tip).1, tip.norm()))
                .collect(),
        };
        Self::of(reach, bodies)
    }

    fn of(reach: &ArmReach, bodies_arm: Vec<ArmBody>) -> Self {
        let bodies: Vec<ArmBody> = bodies_arm.iter().map(|b| b.mapped(|p| reach.mount.to_platform(p))).collect();
        let collar_m = reach.mount.to_platform(&Vector3::zeros());
        let radius_m = bodies.iter().flat_map(|b| b.points_m.iter()).map(|p| (p - collar_m).norm()).fold(0.0, f64::max);
        let boxes = bodies.iter().map(ArmBody::bounds_m).collect();
        Self { collar_m, radius_m, bodies, boxes }
    }

    /// The bodies, platform frame.
    #[must_use]
    pub fn bodies(&self) -> &[ArmBody] {
        &self.bodies
    }
}

/// The held bodies of an arm reeling its fruit in without belts, from
/// `from_length_m` to the catcher under its collar, the cables holding
/// `collar_dir` (arm frame): the fruit's weight droops each below the reach.
fn reeling_in(reach: &ArmReach, collar_dir: &Vector3<f64>, from_length_m: f64) -> impl Iterator<Item = ArmBody> {
    let (g, loads) = (reach.gravity, reach.loads);
    let to_m = loads.reel_to_m.min(from_length_m);
    let collar_dir = *collar_dir;
    (0..=MOVE_STEPS).map(move |i| loads.held(&g, &collar_dir, from_length_m + (to_m - from_length_m) * i as f64 / MOVE_STEPS as f64))
}

/// Tips strictly between `from` and `to` (arm frame): direction and length
/// changed together, [`MOVE_STEPS`] steps.
fn between(from: &Vector3<f64>, to: &Vector3<f64>) -> impl Iterator<Item = Vector3<f64>> {
    let (l0, l1) = (from.norm(), to.norm());
    let (d0, d1) = (from / l0.max(1e-9), to / l1.max(1e-9));
    (1..MOVE_STEPS).map(move |i| {
        let t = i as f64 / MOVE_STEPS as f64;
        let d = ((1.0 - t) * d0 + t * d1).try_normalize(1e-9).unwrap_or(d1);
        d * ((1.0 - t) * l0 + t * l1)
    })
}

/// Whether two picks may run at once under the rule.
#[must_use]
pub fn compatible(a: &PickSweep, b: &PickSweep, gap_m: f64) -> bool {
    // Arms whose farthest bodies cannot meet need no body test.
    if (a.collar_m - b.collar_m).norm() >= a.radius_m + b.radius_m + gap_m {
        return true;
    }
    a.bodies.iter().zip(&a.boxes).all(|(p, pb)| b.bodies.iter().zip(&b.boxes).all(|(q, qb)| p.clear_of_boxed(pb, q, qb, gap_m)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reach::tests::reach;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn picks_that_cross_or_share_a_target_are_not_compatible() {
        let (left, right) = (reach(0, -0.55, 1.25), reach(1, 0.55, 1.25));
        let a = PickSweep::pick(&left, &v(-0.2, 1.3, 1.5), None, None);
        let far = PickSweep::pick(&right, &v(0.8, 1.3, 1.4), None, None);
        let same = PickSweep::pick(&right, &v(-0.1, 1.3, 1.5), None, None);
        let crossing = PickSweep::pick(&right, &v(-0.9, 1.3, 1.25), None, None);
        assert!(compatible(&a, &far, 0.2));
        assert!(!compatible(&a, &same, 0.2), "targets 10 cm apart");
        assert!(!compatible(&a, &crossing, 0.2), "the reaches cross");
    }

    #[test]
    fn the_sag_and_the_loaded_droop_count_where_a_straight_reach_would_pass() {
        // Two arms one above the other, 0.7 m apart, reaching straight out.
        let (low, high) = (reach(0, 0.0, 1.25), reach(1, 0.0, 1.95));
        let below = PickSweep::pick(&low, &v(0.0, 1.45, 1.25), None, None);
        let above = PickSweep::pick(&high, &v(0.0, 1.45, 1.95), None, None);
        let straight = |r: &ArmReach, t: Vector3<f64>| ArmBody::straight(&r.mount.to_platform(&Vector3::zeros()), &t);
        let chords = straight(&low, v(0.0, 1.45, 1.25)).distance_m(&straight(&high, v(0.0, 1.45, 1.95)));
        assert!((chords - 0.7).abs() < 1e-9);
        // The lower body bulges up towards the upper one, and the upper one
        // droops down with its fruit after the pull.
        let bodies = below.bodies().iter().flat_map(|p| above.bodies().iter().map(|q| p.distance_m(q))).fold(f64::INFINITY, f64::min);
        assert!(bodies < chords - 0.1, "the bodies come nearer than their chords: {bodies:.3}");
        assert!(compatible(&below, &above, bodies - 0.01));
        assert!(!compatible(&below, &above, bodies + 0.01));
    }

    #[test]
    fn a_release_or_a_start_off_the_reach_counts_too() {
        let (low, high) = (reach(0, 0.0, 1.25), reach(1, 0.0, 2.45));
        let below = PickSweep::pick(&low, &v(0.0, 1.3, 1.25), None, None);
        let above = PickSweep::pick(&high, &v(0.0, 1.3, 2.45), None, None);
        assert!(compatible(&below, &above, 0.3));
        // The upper one lets go of its fruit lowered close to the lower one's reach.
        let lowering = PickSweep::pick(&high, &v(0.0, 1.3, 2.45), Some(&v(0.0, 0.97, 1.45)), None);
        assert!(!compatible(&below, &lowering, 0.3), "its way down meets the lower reach");
        assert!(!compatible(&lowering, &below, 0.3), "either way round");
        // Or it starts from such a release.
        let from_low = PickSweep::pick(&high, &v(0.0, 1.3, 2.45), None, Some(&v(0.0, 0.97, 1.45)));
        assert!(!compatible(&below, &from_low, 0.3));
        // A body standing there, holding a fruit, blocks it as much.
        assert!(!compatible(&below, &PickSweep::standing(&high, &v(0.0, 0.97, 1.45), true), 0.3));
        assert!(!compatible(&below, &PickSweep::carrying(&high, &v(0.0, 1.3, 2.45), Some(&v(0.0, 0.97, 1.45))), 0.3));
    }

    #[test]
    fn an_arm_reeling_its_fruit_in_counts_its_droop_even_from_a_lifted_tip() {
        // Two upper-row neighbours whose reaches cross in plan view (the
        // grid's 8 arms at 72 apples per tree, seed 404): arm 6 holds its
        // fruit, the detach pull has lifted its tip 3 cm above the fruit's
        // place; arm 5 would reach under its way in.
        let (left, right) = (reach(5, -0.55, 2.45), reach(6, 0.55, 2.45));
        let under = PickSweep::pick(&left, &v(0.24, 1.09, 2.39), None, None);
        let reeling = PickSweep::carrying(&right, &v(0.02, 1.40, 2.55), None);
        assert!(!compatible(&under, &reeling, 0.15), "the fruit droops its body onto the other's reach");
        // Far enough along the row, the same pick is fine.
        let beside = PickSweep::pick(&left, &v(-0.9, 1.09, 2.39), None, None);
        assert!(compatible(&beside, &reeling, 0.15));
    }
}
