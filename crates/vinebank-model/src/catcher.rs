//! The catcher: padded surfaces under the arms onto which a picked fruit is
//! dropped, and where an arm lets go of the fruit it holds.
//!
//! The paper's platform "involves dropping apples onto conveyor belts or
//! catchers below the arm right after picking". A fruit may fall at most
//! `max_drop_m` onto the padding (higher, it bruises), so after the stem
//! breaks the arm backs out along its approach line only until the fruit is
//! over a surface within that drop, and lowers it straight down where
//! backing out alone does not bring it low enough. [`ReleasePlanner::plan`]
//! chooses the quickest such pose by the arm's own speed laws; the sequencer
//! drives to it, the pick's physical bound is timed along it, and the next
//! pick starts from there.
//!
//! Platform frame throughout (docs/reference/frames-and-units.md); the
//! planner turns poses into arm-frame poses with the arm's mount.

use crate::angles::angle_between_deg;
use crate::mount::ArmMount;
use crate::pick_time::PickTimeModel;
use crate::pose::ArmPose;
use crate::tuning::{DROP_MARGIN_M, LINE_STEP_M};
use crate::workspace::Workspace;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The most catching surfaces one bank has (a belt under each row of arms;
/// a fixed number keeps an arm's parameters plain data).
pub const MAX_CATCH_SURFACES: usize = 4;

/// One horizontal padded surface (a conveyor belt or a catching tray),
/// platform frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CatchSurface {
    /// Height of the padding, m.
    pub z_m: f64,
    /// Extent along the row, `[low, high]`, m.
    pub x_m: [f64; 2],
    /// Extent towards the canopy, `[low, high]`, m (its high edge stays
    /// outside the canopy).
    pub y_m: [f64; 2],
}

impl CatchSurface {
    /// How far `p` (platform frame) is above the padding, when it is over
    /// the surface at all.
    #[must_use]
    pub fn height_above_m(&self, p: &Vector3<f64>) -> Option<f64> {
        self.height_above_inset_m(p, 0.0)
    }

    /// As [`CatchSurface::height_above_m`], over the surface shrunk by
    /// `inset_m` on every side.
    #[must_use]
    pub fn height_above_inset_m(&self, p: &Vector3<f64>, inset_m: f64) -> Option<f64> {
        let within = |v: f64, r: [f64; 2]| v >= r[0] + inset_m && v <= r[1] - inset_m;
        (within(p.x, self.x_m) && within(p.y, self.y_m)).then_some(p.z - self.z_m)
    }

    /// True when the straight segment from `a` to `b` passes through the
    /// surface (an arm body reaching from its collar at `a` to a tip at
    /// `b` would hit it).
    #[must_use]
    pub fn crossed_by(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let (da, db) = (a.z - self.z_m, b.z - self.z_m);
        if da * db > 0.0 || (da - db).abs() < 1e-12 {
            return false;
        }
        let t = da / (da - db);
        let p = a + (b - a) * t;
        (self.x_m[0]..=self.x_m[1]).contains(&p.x) && (self.y_m[0]..=self.y_m[1]).contains(&p.y)
    }
}

/// The bank's catching surfaces and the largest drop onto them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Catcher {
    /// The surfaces; only the first `count` are used.
    pub surfaces: [CatchSurface; MAX_CATCH_SURFACES],
    /// How many of `surfaces` there are.
    pub count: usize,
    /// The highest a fruit may fall onto the padding without bruising, m.
    pub max_drop_m: f64,
}

impl Catcher {
    /// A catcher of these surfaces (at most [`MAX_CATCH_SURFACES`]; the
    /// rest are left out: a bank file with more rows is refused at load).
    #[must_use]
    pub fn new(surfaces: &[CatchSurface], max_drop_m: f64) -> Self {
        let empty = CatchSurface { z_m: 0.0, x_m: [0.0, 0.0], y_m: [0.0, 0.0] };
        let mut all = [empty; MAX_CATCH_SURFACES];
        let count = surfaces.len().min(MAX_CATCH_SURFACES);
        all[..count].copy_from_slice(&surfaces[..count]);
        Self { surfaces: all, count, max_drop_m }
    }

    /// The surfaces in use.
    #[must_use]
    pub fn surfaces(&self) -> &[CatchSurface] {
        &self.surfaces[..self.count.min(MAX_CATCH_SURFACES)]
    }

    /// The drop onto the highest surface under `p` (platform frame) when a
    /// fruit let go there falls at most `max_drop_m` onto padding, m.
    #[must_use]
    pub fn drop_at_m(&self, p: &Vector3<f64>) -> Option<f64> {
        self.drop_within_m(p, self.max_drop_m, 0.0)
    }

    /// The fall from `p` onto the highest surface under it (each shrunk by
    /// `inset_m`) when it is at most `max_drop_m`.
    #[must_use]
    pub fn drop_within_m(&self, p: &Vector3<f64>, max_drop_m: f64, inset_m: f64) -> Option<f64> {
        let highest = self.surfaces().iter().filter_map(|s| s.height_above_inset_m(p, inset_m)).filter(|h| *h >= 0.0).reduce(f64::min);
        highest.filter(|h| *h <= max_drop_m)
    }

    /// True when a straight body from `collar` to `tip` (platform frame)
    /// would pass through a surface.
    #[must_use]
    pub fn blocks_body(&self, collar: &Vector3<f64>, tip: &Vector3<f64>) -> bool {
        self.surfaces().iter().any(|s| s.crossed_by(collar, tip))
    }
}

/// Where an arm lets go of a detached fruit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReleasePlan {
    /// Back out along the approach line to this pose first (arm frame).
    pub on_line: ArmPose,
    /// Then move to this pose, and open over the catcher (arm frame; the
    /// same as `on_line` when backing out alone brings the fruit low enough).
    pub release: ArmPose,
    /// The fruit's fall onto the padding from `release`, m.
    pub drop_m: f64,
    /// The actuators' least time from the detach to `release` with the
    /// fruit held, s.
    pub least_time_s: f64,
}

/// One arm's view of the catcher: where it can let go of a fruit, and
/// which reaches its body would make through the padding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleasePlanner {
    /// Where the arm sits.
    pub mount: ArmMount,
    /// The bank's catcher.
    pub catcher: Catcher,
    /// The arm's reach (release poses stay inside it).
    pub workspace: Workspace,
    /// The arm's speed laws, to choose the quickest release.
    pub speeds: PickTimeModel,
    /// What it carries to the release: gripper and the heaviest fruit, kg.
    pub payload_kg: f64,
}

impl ReleasePlanner {
    /// The quickest release of a fruit held at `held` (arm frame), by the
    /// arm's own speed laws and payload, or `None` when no pose inside the
    /// cone brings the fruit over padding within the largest drop.
    #[must_use]
    pub fn plan(&self, held: &ArmPose) -> Option<ReleasePlan> {
        self.plan_with(held, &self.speeds, self.payload_kg)
    }

    /// [`ReleasePlanner::plan`] with other speed laws or another payload
    /// (a bound plans the lightest fruit).
    #[must_use]
    pub fn plan_with(&self, held: &ArmPose, speeds: &PickTimeModel, payload_kg: f64) -> Option<ReleasePlan> {
        if !held.is_finite() || held.length_m <= 0.0 {
            return None;
        }
        let steer_dps = (speeds.steer_motor_speed_dps * speeds.cable_gain_deg_per_deg).max(1e-9);
        let shortest = self.workspace.min_reach_m.max(LINE_STEP_M);
        let mut best: Option<ReleasePlan> = None;
        let mut length = held.length_m;
        while length >= shortest - 1e-9 {
            let on_line = ArmPose { length_m: length, ..*held };
            let reel_s = speeds.reel_time_s(held.length_m, length, payload_kg);
            if best.is_some_and(|b| reel_s >= b.least_time_s) {
                break;
            }
            let p = self.mount.to_platform(&on_line.to_cartesian());
            // A margin on every side: the tip settles within a centimetre or two.
            if let Some(drop_m) = self.catcher.drop_within_m(&p, self.catcher.max_drop_m - DROP_MARGIN_M, DROP_MARGIN_M) {
                best = Some(ReleasePlan { on_line, release: on_line, drop_m, least_time_s: reel_s });
                break;
            }
            if let Some((release, drop_m)) = self.lowered(&p) {
                let turn_deg = angle_between_deg(&on_line.to_cartesian(), &release.to_cartesian(), 1e-12);
                let grow_m = (release.length_m - length).abs();
                let move_s = (turn_deg / steer_dps).max(grow_m / speeds.retraction_speed_mps(speeds.operating_limit_pa).max(1e-9));
                let total_s = reel_s + move_s;
                if best.is_none_or(|b| total_s < b.least_time_s) {
                    best = Some(ReleasePlan { on_line, release, drop_m, least_time_s: total_s });
                }
            }
            length -= LINE_STEP_M;
        }
        best
    }

    /// The pose straight below platform point `p` from which a fruit falls
    /// a little less than the largest drop onto the surface under `p`, if it
    /// lies inside the cone. Lowered no further than that: the fruit stays
    /// at least `max_drop_m - DROP_MARGIN_M` above the padding, and no body
    /// of the row below passes up through this belt (the reach rule), so
    /// near the canopy face a row's releases keep that far above the next
    /// row's reaches.
    fn lowered(&self, p: &Vector3<f64>) -> Option<(ArmPose, f64)> {
        let drop_m = self.catcher.max_drop_m - DROP_MARGIN_M;
        // The fruit lands on the highest surface under it.
        let (surface, height_m) = self
            .catcher
            .surfaces()
            .iter()
            .filter_map(|s| s.height_above_inset_m(p, DROP_MARGIN_M).filter(|h| *h >= 0.0).map(|h| (s, h)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if height_m <= drop_m {
            return None;
        }
        let arm = self.mount.to_arm(&Vector3::new(p.x, p.y, surface.z_m + drop_m));
        self.workspace.in_cone(&arm).then(|| (ArmPose::from_cartesian(&arm), drop_m))
    }

    /// True when this arm's straight body reaching `target_arm` (arm frame)
    /// would pass through the catcher's padding.
    #[must_use]
    pub fn body_blocked(&self, target_arm: &Vector3<f64>) -> bool {
        self.belt_in_the_way(target_arm).is_some()
    }

    /// The belt this arm's straight body reaching `target_arm` (arm frame)
    /// would pass through, as the reason a target is out of reach.
    pub fn belt_in_the_way(&self, target_arm: &Vector3<f64>) -> Option<crate::workspace::OutOfReach> {
        let collar = self.mount.to_platform(&Vector3::zeros());
        let tip = self.mount.to_platform(target_arm);
        let belt = self.catcher.surfaces().iter().find(|s| s.crossed_by(&collar, &tip))?;
        Some(crate::workspace::OutOfReach::ThroughCatcher { belt_z_m: belt.z_m })
    }

    /// True when a fruit held at `tip_arm` (arm frame) may be let go now.
    #[must_use]
    pub fn may_release_at(&self, tip_arm: &Vector3<f64>) -> bool {
        self.catcher.drop_at_m(&self.mount.to_platform(tip_arm)).is_some()
    }

    /// True when a fruit held at `tip_arm` (arm frame) may be let go at
    /// once, on its way to its release pose: over padding by the margin the
    /// plans keep on every side and under the largest drop by it (the
    /// measured tip may be a centimetre or two off).
    #[must_use]
    pub fn safe_to_release_at(&self, tip_arm: &Vector3<f64>) -> bool {
        let p = self.mount.to_platform(tip_arm);
        self.catcher.drop_within_m(&p, self.catcher.max_drop_m - DROP_MARGIN_M, DROP_MARGIN_M).is_some()
    }
}

/// A pick's physical bound by an arm with `speeds` ([`PickTimeModel::bound`]),
/// over `catcher`'s belts when there are any: the fruit is let go at the
/// quickest pose over the padding and the arm is free there.
#[must_use]
pub fn pick_bound(
    speeds: &PickTimeModel,
    start_length_m: f64,
    target: &ArmPose,
    fruit_mass_kg: f64,
    catcher: Option<&ReleasePlanner>,
) -> crate::pick_time::PickBound {
    match catcher {
        Some(c) => {
            let release = |held: &ArmPose, payload_kg: f64| c.plan_with(held, speeds, payload_kg).map(|p| p.least_time_s);
            speeds.bound_with_release(start_length_m, target, fruit_mass_kg, Some(&release))
        }
        None => speeds.bound(start_length_m, target, fruit_mass_kg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pick_time::tests::model;

    /// A level arm facing the canopy at +y from (0, 0.45, 1.25), a belt
    /// 0.7 m under it reaching to 5 cm short of the canopy face at 1.05.
    fn planner(max_drop_m: f64) -> ReleasePlanner {
        let belt = CatchSurface { z_m: 0.55, x_m: [-2.0, 2.0], y_m: [0.45, 1.0] };
        ReleasePlanner {
            mount: ArmMount::new([0.0, 0.45, 1.25], 90.0, 0.0, 0.0),
            catcher: Catcher::new(&[belt], max_drop_m),
            workspace: Workspace { min_reach_m: 0.3, max_reach_m: 1.2, max_pitch_deg: 60.0 },
            speeds: model(),
            payload_kg: 0.7,
        }
    }

    fn pose_at(planner: &ReleasePlanner, platform: [f64; 3]) -> ArmPose {
        ArmPose::from_cartesian(&planner.mount.to_arm(&Vector3::from(platform)))
    }

    #[test]
    fn a_low_fruit_is_let_go_as_soon_as_it_is_out_of_the_canopy_over_the_belt() {
        let p = planner(0.3);
        // Low and 0.25 m inside the canopy: near the face it is 0.24 m over the belt.
        let held = pose_at(&p, [0.0, 1.3, 0.5]);
        let plan = p.plan(&held).expect("a release");
        assert_eq!(plan.on_line, plan.release, "no lowering needed");
        let at = p.mount.to_platform(&plan.release.to_cartesian());
        assert!(at.y <= 0.97 && at.y > 0.95, "over the belt 3 cm inside its edge, by the least step: {at:?}");
        assert!(plan.drop_m <= 0.27 && plan.drop_m >= 0.0, "3 cm under the largest drop: {plan:?}");
        assert!(plan.release.length_m > 0.5, "nowhere near the collar: {plan:?}");
    }

    #[test]
    fn a_high_fruit_is_lowered_to_within_the_drop_and_never_let_go_higher() {
        let p = planner(0.3);
        let held = pose_at(&p, [0.0, 1.3, 1.6]);
        let plan = p.plan(&held).expect("a release");
        assert_ne!(plan.on_line, plan.release, "lowered: {plan:?}");
        let at = p.mount.to_platform(&plan.release.to_cartesian());
        let drop = p.catcher.drop_at_m(&at).expect("over the belt within the drop");
        assert!(drop <= 0.3 && (drop - plan.drop_m).abs() < 1e-9, "{drop} {plan:?}");
        assert!(p.may_release_at(&plan.release.to_cartesian()));
        assert!(!p.may_release_at(&held.to_cartesian()), "not from where it was picked");
        assert!(plan.least_time_s > 0.0);
    }

    #[test]
    fn a_lowered_fruit_is_let_go_just_under_the_largest_drop_never_lower() {
        for platform in [[0.0, 1.3, 1.6], [0.3, 1.5, 0.9], [-0.2, 1.2, 2.0]] {
            for max_drop_m in [0.3, 0.5] {
                let p = planner(max_drop_m);
                let plan = p.plan(&pose_at(&p, platform)).expect("a release");
                let at = p.mount.to_platform(&plan.release.to_cartesian());
                assert!((at.z - 0.55 - (max_drop_m - 0.03)).abs() < 1e-9 || plan.on_line == plan.release, "{platform:?}: {at:?}");
            }
        }
    }

    #[test]
    fn no_padding_within_reach_means_no_plan() {
        let mut p = planner(0.3);
        p.catcher = Catcher::new(&[CatchSurface { z_m: 0.55, x_m: [5.0, 6.0], y_m: [0.45, 1.0] }], 0.3);
        assert_eq!(p.plan(&pose_at(&p, [0.0, 1.3, 1.0])), None);
        assert_eq!(p.plan(&ArmPose { length_m: f64::NAN, pitch_deg: 0.0, rotation_deg: 0.0 }), None);
    }

    #[test]
    fn a_body_through_the_padding_is_blocked_and_one_past_its_edge_is_not() {
        let p = planner(0.3);
        // Steeply down: the body meets the belt's height before its edge.
        assert!(p.body_blocked(&p.mount.to_arm(&Vector3::new(0.0, 0.95, 0.45))), "through the belt");
        // Level, or down but meeting the belt's height inside the canopy.
        assert!(!p.body_blocked(&p.mount.to_arm(&Vector3::new(0.0, 1.4, 1.25))));
        assert!(!p.body_blocked(&p.mount.to_arm(&Vector3::new(0.0, 1.6, 0.6))));
    }
}
