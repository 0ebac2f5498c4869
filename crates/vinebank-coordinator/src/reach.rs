//! An arm's reach along the platform path.

use crate::tuning::WINDOW_STEP_M;
use nalgebra::Vector3;
use vinebank_model::{ArmMount, GravityConditions, OutOfReach, PickLoads, ReleasePlanner, Workspace};
use vinebank_msg::ArmId;

/// What the coordinator knows of one arm's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmReach {
    /// The arm.
    pub arm: ArmId,
    /// Its mount on the platform.
    pub mount: ArmMount,
    /// Its cone.
    pub workspace: Workspace,
    /// Gravity at its operating pressure with the gripper on.
    pub gravity: GravityConditions,
    /// The bank's catching belts as this arm sees them: a target its body
    /// would reach through a belt for is out of reach.
    pub catch: Option<ReleasePlanner>,
    /// What bends its body through a pick besides gravity (the pull, the
    /// heaviest fruit): the interference rule's bodies.
    pub loads: PickLoads,
}

/// A stretch of platform positions (row-frame x of the platform origin)
/// over which an arm can hold an apple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// The arm.
    pub arm: ArmId,
    /// First platform x, m.
    pub from_x_m: f64,
    /// Last platform x, m.
    pub to_x_m: f64,
}

impl Window {
    /// Whether the platform at `x_m` is inside.
    #[must_use]
    pub fn contains(&self, x_m: f64) -> bool {
        x_m >= self.from_x_m && x_m <= self.to_x_m
    }

    /// Whether a stop-and-go platform standing at `stop_x_m` (stops every
    /// `spacing_m`) will stand inside this window at a later stop with at
    /// least `margin_m` of it left: if not, the window is only ever
    /// startable in passing.
    #[must_use]
    pub fn holds_a_later_stop(&self, stop_x_m: f64, spacing_m: f64, margin_m: f64) -> bool {
        if spacing_m.is_nan() || spacing_m <= 0.0 {
            return false;
        }
        let k = ((self.from_x_m - stop_x_m) / spacing_m).ceil().max(1.0);
        stop_x_m + k * spacing_m <= self.to_x_m - margin_m
    }
}

impl ArmReach {
    /// One arm of a bank: its mount, cone and the gravity conditions at its
    /// operating pressure.
    #[must_use]
    pub fn for_bank_arm(a: &vinebank_config::BankArm) -> Self {
        let c = &a.config;
        Self {
            arm: ArmId(a.id),
            mount: a.mount,
            workspace: c.workspace(),
            gravity: GravityConditions {
                pressure_pa: c.operating_pressure_pa(),
                tip_mass_kg: c.tip.mount_mass_kg + c.tip.gripper_mass_kg,
                gravity_arm: a.mount.gravity_in_arm_frame(),
                sag: c.sag(),
                layout: c.layout(),
            },
            catch: None,
            loads: c.pick_loads(),
        }
    }

    /// Every arm of `bank`, each with the bank's catching belts.
    #[must_use]
    pub fn all_for_bank(bank: &vinebank_config::BankConfig) -> Vec<Self> {
        bank.arms.iter().map(|a| Self { catch: bank.release_planner(a), ..Self::for_bank_arm(a) }).collect()
    }

    /// The apple (row frame) in this arm's frame with the platform at `platform_x_m`.
    #[must_use]
    pub fn to_arm(&self, apple_world_m: &Vector3<f64>, platform_x_m: f64) -> Vector3<f64> {
        self.mount.row_to_arm(apple_world_m, platform_x_m)
    }

    /// Checks the apple with the platform at `platform_x_m`.
    pub fn check(&self, apple_world_m: &Vector3<f64>, platform_x_m: f64) -> Result<(), OutOfReach> {
        let p = self.to_arm(apple_world_m, platform_x_m);
        self.workspace.check(&p, Some(&self.gravity))?;
        match self.catch.and_then(|c| c.belt_in_the_way(&p)) {
            Some(why) => Err(why),
            None => Ok(()),
        }
    }

    /// Whether [`ArmReach::check`] would accept the apple with the platform
    /// at `platform_x_m`, without working out the reason of a refusal.
    #[must_use]
    pub fn holds(&self, apple_world_m: &Vector3<f64>, platform_x_m: f64) -> bool {
        let p = self.to_arm(apple_world_m, platform_x_m);
        self.workspace.admits(&p, Some(&self.gravity)) && self.catch.and_then(|c| c.belt_in_the_way(&p)).is_none()
    }

    /// Platform x at which the arm's collar is level with the apple along the row.
    #[must_use]
    pub fn abeam_x_m(&self, apple_world_m: &Vector3<f64>) -> f64 {
        apple_world_m.x - self.mount.arm_to_platform.translation.vector.x
    }

    /// The row-frame x of every apple this arm could hold with the platform
    /// at `platform_x_m`, m (low, high): each of an apple's windows lies
    /// within the scan [`ArmReach::windows`] makes around its abeam
    /// position, so an apple outside this range has no window containing
    /// `platform_x_m`. The coordinator's index reads only this slice.
    #[must_use]
    pub fn apple_x_range_m(&self, platform_x_m: f64) -> (f64, f64) {
        let collar_x = self.mount.arm_to_platform.translation.vector.x;
        let half = self.workspace.max_reach_m + 4.0 * WINDOW_STEP_M;
        (platform_x_m + collar_x - half, platform_x_m + collar_x + half)
    }

    /// Whether the arm holds the apple with the platform at `x`: the cheap
    /// cone test first (no trigonometry), the gravity test only inside it.
    fn holds_at(&self, apple_world_m: &Vector3<f64>, x: f64) -> bool {
        let p = self.to_arm(apple_world_m, x);
        self.workspace.in_cone(&p) && !self.catch.is_some_and(|c| c.body_blocked(&p)) && self.workspace.admits(&p, Some(&self.gravity))
    }

    /// Every window of this arm for an apple: a coarse scan of the platform
    /// positions within the arm's reach along the row, each edge refined by
    /// bisection to [`WINDOW_STEP_M`](crate::tuning::WINDOW_STEP_M).
    #[must_use]
    pub fn windows(&self, apple_world_m: &Vector3<f64>) -> Vec<Window> {
        let centre = self.abeam_x_m(apple_world_m);
        let coarse = 2.0 * WINDOW_STEP_M;
        let half = self.workspace.max_reach_m + coarse;
        let n = (2.0 * half / coarse).ceil() as usize;
        let at = |i: usize| centre - half + i as f64 * coarse;
        // Bisect between an outside and an inside position; returns the inside end.
        let edge = |mut outside: f64, mut inside: f64| {
            while (outside - inside).abs() > WINDOW_STEP_M / 2.0 {
                let mid = 0.5 * (outside + inside);
                if self.holds_at(apple_world_m, mid) {
                    inside = mid;
                } else {
                    outside = mid;
                }
            }
            inside
        };
        let mut out = Vec::new();
        let mut open: Option<f64> = None;
        let mut prev = false;
        for i in 0..=n {
            let x = at(i);
            let inside = self.holds_at(apple_world_m, x);
            match (prev, inside) {
                (false, true) => open = Some(if i == 0 { x } else { edge(at(i - 1), x) }),
                (true, false) => {
                    if let Some(from) = open.take() {
                        out.push(Window { arm: self.arm, from_x_m: from, to_x_m: edge(x, at(i - 1)) });
                    }
                }
                _ => {}
            }
            prev = inside;
        }
        if let Some(from) = open {
            out.push(Window { arm: self.arm, from_x_m: from, to_x_m: at(n) });
        }
        out
    }
}

/// Windows of an apple for every arm. Arms that differ only in where they
/// sit along the platform's x axis sweep the same space as the platform
/// drives, so their windows are one arm's shifted by the offset: each
/// distinct "arm shape" is searched once.
#[must_use]
pub fn windows_for_all(arms: &[ArmReach], apple_world_m: &Vector3<f64>) -> Vec<Window> {
    let mut searched: Vec<(&ArmReach, Vec<Window>)> = Vec::new();
    let mut out = Vec::new();
    for arm in arms {
        let twin = searched.iter().find(|(r, _)| same_shape(r, arm));
        let x_of = |r: &ArmReach| r.mount.arm_to_platform.translation.vector.x;
        match twin {
            Some((r, ws)) => {
                let shift = x_of(r) - x_of(arm);
                out.extend(ws.iter().map(|w| Window { arm: arm.arm, from_x_m: w.from_x_m + shift, to_x_m: w.to_x_m + shift }));
            }
            None => {
                let ws = arm.windows(apple_world_m);
                out.extend(ws.iter().copied());
                searched.push((arm, ws));
            }
        }
    }
    out
}

/// Equal but for the mount's x position.
fn same_shape(a: &ArmReach, b: &ArmReach) -> bool {
    let (ta, tb) = (a.mount.arm_to_platform.translation.vector, b.mount.arm_to_platform.translation.vector);
    ta.y == tb.y
        && ta.z == tb.z
        && a.mount.arm_to_platform.rotation == b.mount.arm_to_platform.rotation
        && a.workspace == b.workspace
        && a.gravity == b.gravity
        && a.loads == b.loads
        && a.catch.map(|c| c.catcher) == b.catch.map(|c| c.catcher)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A test arm facing the canopy at (x, 0.45, z), 8 psi, gripper on.
    pub(crate) fn reach(id: u16, x: f64, z: f64) -> ArmReach {
        use nalgebra::Unit;
        use vinebank_model::units::psi_to_pa;
        use vinebank_model::{MotorLayout, SagModel};
        ArmReach {
            arm: ArmId(id),
            mount: ArmMount::new([x, 0.45, z], 90.0, 0.0, 0.0),
            workspace: Workspace::default(),
            gravity: GravityConditions {
                pressure_pa: psi_to_pa(8.0),
                tip_mass_kg: 0.725,
                gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
                sag: SagModel { bending_stiffness_nm_per_rad_per_psi: 4.5, arm_linear_density_kg_per_m: 0.12 },
                layout: MotorLayout::default(),
            },
            catch: None,
            loads: vinebank_model::PickLoads {
                detach_pull_m: 0.08,
                fruit_mass_max_kg: 0.3,
                loaded: vinebank_model::LoadedPressure {
                    limit: vinebank_model::PayloadLimit { kg_per_psi: 0.14, reference_length_m: 1.2 },
                    payload_kg: 0.75,
                    margin: 1.1,
                    floor_pa: psi_to_pa(2.0),
                    ceiling_pa: psi_to_pa(10.0),
                },
                reel_to_m: 0.3,
            },
        }
    }

    #[test]
    fn a_window_between_two_stops_holds_no_later_stop() {
        let w = |from_x_m: f64, to_x_m: f64| Window { arm: ArmId(0), from_x_m, to_x_m };
        // Stops at 0, 0.45, 0.9, ... and 5 cm of window needed to start.
        assert!(w(-0.2, 0.6).holds_a_later_stop(0.0, 0.45, 0.05), "holds the next stop");
        assert!(!w(-0.2, 0.48).holds_a_later_stop(0.0, 0.45, 0.05), "the next stop with too little left");
        assert!(!w(0.5, 0.85).holds_a_later_stop(0.0, 0.45, 0.05), "between the next two stops");
        assert!(w(0.5, 1.0).holds_a_later_stop(0.0, 0.45, 0.05), "the stop after next");
        assert!(!w(-1.0, -0.1).holds_a_later_stop(0.0, 0.45, 0.05), "behind");
        assert!(!w(-0.2, 0.6).holds_a_later_stop(0.0, 0.0, 0.05), "no stops");
    }

    #[test]
    fn holds_agrees_with_the_check_over_a_canopy_and_the_platform_s_travel() {
        // At 3 psi the gravity bands are wide: refusals of every kind.
        let mut arm = reach(0, 0.0, 1.25);
        arm.gravity.pressure_pa = vinebank_model::units::psi_to_pa(3.0);
        let (mut yes, mut no) = (0, 0);
        for i in 0..600 {
            let f = f64::from(i);
            let apple = Vector3::new((f * 0.173) % 2.0 - 1.0, 1.0 + (f * 0.071) % 0.8, 0.6 + (f * 0.057) % 1.6);
            let x = (f * 0.31) % 1.2 - 0.6;
            let holds = arm.holds(&apple, x);
            assert_eq!(holds, arm.check(&apple, x).is_ok(), "apple {apple:?} at x {x}");
            if holds { yes += 1 } else { no += 1 }
        }
        assert!(yes > 50 && no > 50, "both answers tried: {yes} held, {no} not");
    }

    #[test]
    fn every_window_lies_inside_the_arms_apple_range() {
        let arms = [reach(0, -0.55, 1.25), reach(1, 0.55, 1.25), reach(2, 1.1, 2.45)];
        let mut n = 0;
        for i in 0..400 {
            // A lattice of apples across the canopy, near and far.
            let apple = Vector3::new(0.37 * f64::from(i % 20) - 2.0, 0.6 + 0.07 * f64::from(i % 17), 0.5 + 0.11 * f64::from(i % 23));
            for w in windows_for_all(&arms, &apple) {
                let arm = arms.iter().find(|a| a.arm == w.arm).expect("arm");
                for x in [w.from_x_m, 0.5 * (w.from_x_m + w.to_x_m), w.to_x_m] {
                    let (lo, hi) = arm.apple_x_range_m(x);
                    assert!(apple.x >= lo && apple.x <= hi, "apple {apple:?} in {w:?} at x {x}, range {lo}..{hi}");
                }
                n += 1;
            }
        }
        assert!(n > 100, "the lattice must give windows to check: {n}");
    }

    #[test]
    fn shifted_twins_give_the_windows_a_search_gives() {
        let arms = [reach(0, -0.55, 1.25), reach(1, 0.55, 1.25), reach(2, 1.1, 2.45), reach(3, -0.3, 2.45)];
        for apple in [Vector3::new(3.0, 1.3, 1.6), Vector3::new(2.0, 1.5, 2.2), Vector3::new(1.0, 1.1, 0.9)] {
            let fast = windows_for_all(&arms, &apple);
            let slow: Vec<Window> = arms.iter().flat_map(|a| a.windows(&apple)).collect();
            assert_eq!(fast.len(), slow.len());
            for (f, s) in fast.iter().zip(&slow) {
                assert_eq!(f.arm, s.arm);
                // The scan grid differs by the shift: edges agree to the search's resolution.
                assert!((f.from_x_m - s.from_x_m).abs() <= WINDOW_STEP_M && (f.to_x_m - s.to_x_m).abs() <= WINDOW_STEP_M, "{f:?} vs {s:?}");
            }
        }
    }
}
