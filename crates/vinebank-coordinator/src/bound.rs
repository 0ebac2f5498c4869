//! The upper bounds a run is measured against (relaxations: no policy can
//! beat them, and they need not be reachable).
//!
//! * [`upper_bound_apples`]: the most pickable apples any policy could pick
//!   with this run's platform motion. An apple counts for an arm only if
//!   the platform spends at least the gripper's closing time inside the
//!   arm's window on it, widened by the grasp radius (growing and steering
//!   may start before the window, while the platform brings the fruit in;
//!   reeling in happens wherever the platform is by then); each arm grasps
//!   at most one more apple than its
//!   busiest possible time (the platform's time inside any of its windows)
//!   allows at its quickest pick; shared apples count once.
//! * [`upper_bound_apples_per_hour`]: every arm busy all the time, each pick
//!   at its physical bound, averaged over the apples in the arm's reach.
//!
//! * [`least_time_to_pick_s`]: the least time any policy could need to pick
//!   a set of apples (all arms busy at their quickest picks, or the
//!   platform at full speed to the last apple's first window).
//!
//! Over catching belts a pick's bound ends where the fruit is let go, and
//! starts where the arm let go of its last fruit, taken as where it would
//! let go of this one.

use crate::reach::{ArmReach, Window};
use nalgebra::Vector3;
use std::collections::BTreeSet;
use vinebank_model::{ArmPose, PickTimeModel};

/// How long the platform stood or drove at each x along the row: a
/// histogram of time over 1 cm bins.
#[derive(Debug, Clone, PartialEq)]
pub struct PathTime {
    start_x_m: f64,
    bin_m: f64,
    seconds: Vec<f64>,
}

impl PathTime {
    /// An empty histogram from `start_x_m` to `end_x_m`.
    #[must_use]
    pub fn new(start_x_m: f64, end_x_m: f64) -> Self {
        let bin_m = 0.01;
        let n = (((end_x_m - start_x_m) / bin_m).ceil().max(0.0) as usize) + 1;
        Self { start_x_m, bin_m, seconds: vec![0.0; n] }
    }

    fn bin(&self, x_m: f64) -> usize {
        (((x_m - self.start_x_m) / self.bin_m).floor().max(0.0) as usize).min(self.seconds.len().saturating_sub(1))
    }

    /// The platform spent `dt_s` at `x_m`.
    pub fn add(&mut self, x_m: f64, dt_s: f64) {
        if x_m.is_finite() && dt_s.is_finite() && dt_s > 0.0 {
            let i = self.bin(x_m);
            self.seconds[i] += dt_s;
        }
    }

    /// Time spent with the platform in `[from_x_m, to_x_m]`, s.
    #[must_use]
    pub fn seconds_within(&self, from_x_m: f64, to_x_m: f64) -> f64 {
        if to_x_m < from_x_m {
            return 0.0;
        }
        self.seconds[self.bin(from_x_m)..=self.bin(to_x_m)].iter().sum()
    }

    /// Time spent inside the union of `windows`, s (each bin counted once).
    #[must_use]
    pub fn seconds_within_any(&self, windows: &[(f64, f64)]) -> f64 {
        let bins: BTreeSet<usize> = windows.iter().filter(|w| w.1 >= w.0).flat_map(|w| self.bin(w.0)..=self.bin(w.1)).collect();
        bins.into_iter().map(|i| self.seconds[i]).sum()
    }
}

/// One apple, as the bounds see it.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundApple {
    /// Row-frame position, m.
    pub world_m: Vector3<f64>,
    /// Its windows (per arm).
    pub windows: Vec<Window>,
}

/// One arm, as the bounds see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundArm {
    /// Its reach.
    pub reach: ArmReach,
    /// Its actuators.
    pub pick_time: PickTimeModel,
}

/// The quickest physical pick of `apple` by `arm` anywhere in `window`:
/// (until the gripper holds it, the whole pick), s, each the least over
/// the window's ends and the point abeam.
#[must_use]
pub fn quickest_pick(arm: &BoundArm, apple: &BoundApple, window: &Window) -> (f64, f64) {
    pick_bounds(arm, apple, window)
        .map(|b| (b.total_s - b.reel_s - b.home_s, b.total_s))
        .fold((f64::INFINITY, f64::INFINITY), |a, b| (a.0.min(b.0), a.1.min(b.1)))
}

/// The least time any policy could need to pick all of `apples` (each
/// once), with the platform at `start_x_m` at time 0 and never faster than
/// `max_speed_mps`, s: the longer of two relaxations. Work: every arm that
/// has a window on them busy all the time, each pick no shorter than
/// closing the gripper and bringing the fruit over the catcher (from
/// wherever the last pick left the arm, so growing is not counted).
/// Travel: the platform from rest at the start, at its full acceleration
/// `accel_mps2` up to full speed and on, until the last of the apples'
/// earliest windows opens (widened by the grasp radius), and the gripper
/// closing there.
#[must_use]
pub fn least_time_to_pick_s(arms: &[BoundArm], apples: &[BoundApple], start_x_m: f64, max_speed_mps: f64, accel_mps2: f64) -> f64 {
    let mut work_s = 0.0;
    let mut travel_s: f64 = 0.0;
    let mut working = BTreeSet::new();
    for apple in apples {
        let mut least_pick_s = f64::INFINITY;
        let mut first_x = f64::INFINITY;
        let mut close_s = f64::INFINITY;
        for w in &apple.windows {
            let Some(arm) = arms.iter().find(|a| a.reach.arm == w.arm) else { continue };
            working.insert(w.arm);
            let after_grasp_s = pick_bounds(arm, apple, w).map(|b| b.reel_s + b.home_s).fold(f64::INFINITY, f64::min);
            least_pick_s = least_pick_s.min(arm.pick_time.gripper_close_time_s + after_grasp_s);
            first_x = first_x.min(w.from_x_m - arm.pick_time.grasp_radius_m);
            close_s = close_s.min(arm.pick_time.gripper_close_time_s);
        }
        if least_pick_s.is_finite() {
            work_s += least_pick_s;
            travel_s = travel_s.max(drive_time_s((first_x - start_x_m).max(0.0), max_speed_mps, accel_mps2) + close_s);
        }
    }
    (work_s / working.len().max(1) as f64).max(travel_s)
}

/// The least time to drive `distance_m` from rest at up to `speed_mps`,
/// accelerating at `accel_mps2`, s.
#[must_use]
pub fn drive_time_s(distance_m: f64, speed_mps: f64, accel_mps2: f64) -> f64 {
    let v = speed_mps.max(1e-9);
    if !(accel_mps2.is_finite() && accel_mps2 > 0.0) {
        return distance_m / v;
    }
    let ramp_m = v * v / (2.0 * accel_mps2);
    if distance_m >= ramp_m { distance_m / v + v / (2.0 * accel_mps2) } else { (2.0 * distance_m / accel_mps2).sqrt() }
}

/// The pick's physical bound of `apple` by `arm` at the window's ends and
/// the point abeam (clamped into it).
fn pick_bounds<'a>(arm: &'a BoundArm, apple: &'a BoundApple, window: &Window) -> impl Iterator<Item = vinebank_model::PickBound> + 'a {
    let abeam = arm.reach.abeam_x_m(&apple.world_m).clamp(window.from_x_m, window.to_x_m);
    [window.from_x_m, abeam, window.to_x_m].into_iter().map(move |x| {
        let target = ArmPose::from_cartesian(&arm.reach.to_arm(&apple.world_m, x));
        let catch = arm.reach.catch.as_ref();
        // Over the belts an arm is free where it let go of the last
        // fruit: it starts no shorter than its release of this one
        // would leave it (the fruit it let go last was as near).
        let start_m = catch
            .and_then(|c| c.plan_with(&target, &arm.pick_time, arm.pick_time.gripper_mass_kg))
            .map_or(arm.pick_time.home_length_m, |p| p.release.length_m.max(arm.pick_time.home_length_m));
        vinebank_model::catcher::pick_bound(&arm.pick_time, start_m, &target, 0.0, catch)
    })
}

/// The quickest whole physical pick of `apple` by `arm` anywhere in `window`, s.
#[must_use]
pub fn quickest_pick_s(arm: &BoundArm, apple: &BoundApple, window: &Window) -> f64 {
    quickest_pick(arm, apple, window).1
}

/// The most apples any policy could pick from `apples` with the platform
/// motion `path` (see the module doc).
#[must_use]
pub fn upper_bound_apples(arms: &[BoundArm], apples: &[BoundApple], path: &PathTime) -> usize {
    let mut eligible_any = BTreeSet::new();
    let mut total = 0usize;
    for arm in arms {
        let mut count = 0usize;
        let mut quickest = f64::INFINITY;
        let mut spans = Vec::new();
        for (i, a) in apples.iter().enumerate() {
            let fits = a.windows.iter().filter(|w| w.arm == arm.reach.arm).any(|w| {
                let whole_s = quickest_pick_s(arm, a, w);
                let r = arm.pick_time.grasp_radius_m;
                let ok = path.seconds_within(w.from_x_m - r, w.to_x_m + r) >= arm.pick_time.gripper_close_time_s;
                if ok {
                    quickest = quickest.min(whole_s);
                    spans.push((w.from_x_m, w.to_x_m));
                }
                ok
            });
            if fits {
                count += 1;
                eligible_any.insert(i);
            }
        }
        if count > 0 {
            // Grasps at least a whole quickest pick apart, all inside the windows' time (the last one's reel-in may end after it).
            let capacity = (path.seconds_within_any(&spans) / quickest.max(1e-6)).floor() as usize + 1;
            total += count.min(capacity);
        }
    }
    total.min(eligible_any.len())
}

/// Apples per hour with every arm busy all the time, each pick at its
/// physical bound averaged over the apples in that arm's reach.
#[must_use]
pub fn upper_bound_apples_per_hour(arms: &[BoundArm], apples: &[BoundApple]) -> f64 {
    arms.iter()
        .map(|arm| {
            let picks: Vec<f64> = apples
                .iter()
                .filter_map(|a| a.windows.iter().filter(|w| w.arm == arm.reach.arm).map(|w| quickest_pick_s(arm, a, w)).reduce(f64::min))
                .collect();
            if picks.is_empty() { 0.0 } else { 3600.0 / (picks.iter().sum::<f64>() / picks.len() as f64) }
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::ArmId;

    fn arm() -> BoundArm {
        let bank = vinebank_config::BankConfig::embedded_default();
        let a = &bank.arms[0];
        BoundArm { reach: ArmReach::for_bank_arm(a), pick_time: a.config.pick_time_model() }
    }

    fn apple(arm: &BoundArm, x: f64) -> BoundApple {
        let world = Vector3::new(x, 1.4, 1.4);
        BoundApple { world_m: world, windows: crate::reach::windows_for_all(&[arm.reach], &world) }
    }

    #[test]
    fn an_apple_counts_when_the_window_holds_the_gripper_closing_not_the_whole_pick() {
        let a = arm();
        let apple = apple(&a, 1.2);
        let (until_held_s, whole_s) = quickest_pick(&a, &apple, &apple.windows[0]);
        assert!(until_held_s > a.pick_time.gripper_close_time_s && whole_s > until_held_s + 1.0, "{until_held_s} {whole_s}");
        // The platform stands abeam a little longer than the gripper takes to close, much less than the whole pick
        // (the arm may have grown towards the fruit while the platform brought it in).
        let mut p = PathTime::new(-5.0, 10.0);
        p.add(a.reach.abeam_x_m(&apple.world_m), a.pick_time.gripper_close_time_s + 0.01);
        assert_eq!(upper_bound_apples(&[a], std::slice::from_ref(&apple), &p), 1, "a fruit held in time is a pick");
        let mut brief = PathTime::new(-5.0, 10.0);
        brief.add(a.reach.abeam_x_m(&apple.world_m), 0.5 * a.pick_time.gripper_close_time_s);
        assert_eq!(upper_bound_apples(&[a], std::slice::from_ref(&apple), &brief), 0, "too brief to close the gripper");
    }

    #[test]
    fn path_time_sums_the_time_spent_in_a_stretch() {
        let mut p = PathTime::new(0.0, 10.0);
        p.add(1.0, 5.0);
        p.add(2.0, 3.0);
        p.add(2.005, 1.0);
        assert_eq!(p.seconds_within(0.5, 1.5), 5.0);
        assert_eq!(p.seconds_within(0.5, 2.5), 9.0);
        assert_eq!(p.seconds_within_any(&[(0.5, 1.5), (1.0, 2.5)]), 9.0, "overlaps count once");
        assert_eq!(p.seconds_within(3.0, 2.0), 0.0);
    }

    #[test]
    fn the_bound_counts_apples_the_platform_gives_enough_time_and_no_more_than_an_arm_can_do() {
        let a = arm();
        let apples: Vec<BoundApple> = (0..10).map(|i| apple(&a, 1.0 + 0.05 * f64::from(i))).collect();
        assert!(apples.iter().all(|x| !x.windows.is_empty()), "every apple in reach somewhere");
        // The platform races past: no time in any window.
        let racing = PathTime::new(-5.0, 10.0);
        assert_eq!(upper_bound_apples(&[a], &apples, &racing), 0);
        // A long stop abeam of each apple: all ten.
        let mut long = PathTime::new(-5.0, 10.0);
        for x in &apples {
            long.add(a.reach.abeam_x_m(&x.world_m), 60.0);
        }
        assert_eq!(upper_bound_apples(&[a], &apples, &long), 10);
        let centre = a.reach.abeam_x_m(&apples[5].world_m);
        // A short stop: capacity limits the count to about time / quickest pick.
        let mut short = PathTime::new(-5.0, 10.0);
        short.add(centre, 12.0);
        let n = upper_bound_apples(&[a], &apples, &short);
        assert!((1..=5).contains(&n), "{n}");
        let rate = upper_bound_apples_per_hour(&[a], &apples);
        assert!(rate > 360.0 && rate < 3600.0, "{rate}");
        let _ = ArmId(0);
    }

    #[test]
    fn driving_from_rest_takes_the_ramp_and_the_time_bound_takes_the_longer_relaxation() {
        // 1 m at 0.5 m/s with 0.5 m/s^2: 1 s of ramp (0.25 m), then 1.5 s.
        assert!((drive_time_s(1.0, 0.5, 0.5) - 2.5).abs() < 1e-12);
        assert!((drive_time_s(0.1, 0.5, 0.5) - (0.4f64).sqrt()).abs() < 1e-12, "all ramp");
        assert!((drive_time_s(1.0, 0.5, f64::INFINITY) - 2.0).abs() < 1e-12, "no ramp");
        let a = arm();
        let near: Vec<BoundApple> = (0..3).map(|i| apple(&a, 0.1 * f64::from(i))).collect();
        let far = [apple(&a, 30.0)];
        let start = -1.0;
        let work = least_time_to_pick_s(&[a], &near, start, 0.25, 0.5);
        let travel = least_time_to_pick_s(&[a], &far, start, 0.25, 0.5);
        assert!(work > 3.0 * a.pick_time.gripper_close_time_s, "three picks one after another: {work}");
        let first = far[0].windows.iter().map(|w| w.from_x_m).fold(f64::INFINITY, f64::min);
        assert!(travel >= drive_time_s(first - a.pick_time.grasp_radius_m - start, 0.25, 0.5), "{travel}");
        assert_eq!(least_time_to_pick_s(&[a], &[], start, 0.25, 0.5), 0.0, "nothing to pick");
    }
}
