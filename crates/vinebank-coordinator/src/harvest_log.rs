//! The grower's record of a harvest: one row per detected apple (where it
//! hung, on which tree, what became of it, which arm, how many attempts,
//! when) and a summary per tree. Pure: built from the coordinator's book,
//! the same in the simulation and in a deployment; writing it is the
//! binary's job.

use crate::coordinator::Coordinator;
use serde::Serialize;
use vinebank_msg::AppleStateKind;

/// One detected apple.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarvestRow {
    /// The apple's id.
    pub apple: u32,
    /// The tree it hangs on (0 = the first trunk along the row), if any trunk is within half a spacing.
    pub tree: Option<usize>,
    /// Row-frame position, m.
    pub x_m: f64,
    /// ... across the row, m.
    pub y_m: f64,
    /// ... height, m.
    pub z_m: f64,
    /// Diameter, m.
    pub diameter_m: f64,
    /// `picked`, `missed`, `failed`, `unreachable`, `expired` (or, before the
    /// harvest is closed, `unassigned` or `assigned`): written by its name.
    pub outcome: AppleStateKind,
    /// The arm that picked or missed it (or is on it).
    pub arm: Option<u16>,
    /// Times an arm was given it.
    pub attempts: u32,
    /// When it was first detected, s.
    pub detected_s: f64,
    /// When an arm was last given it, s.
    pub last_assigned_s: Option<f64>,
    /// When it reached its outcome, s.
    pub finished_s: Option<f64>,
    /// The cycle of the pick that ended it, s.
    pub cycle_s: Option<f64>,
    /// Why, for missed, failed and unreachable apples.
    pub reason: Option<String>,
}

/// One tree's harvest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreeSummary {
    /// The tree (0 = the first trunk along the row).
    pub tree: usize,
    /// Its trunk along the row, m.
    pub trunk_x_m: f64,
    /// Apples detected on it.
    pub detected: usize,
    /// ... picked.
    pub picked: usize,
    /// ... missed.
    pub missed: usize,
    /// ... given up after arm failures.
    pub failed: usize,
    /// ... no arm could hold.
    pub unreachable: usize,
    /// ... whose windows passed with no arm free.
    pub expired: usize,
    /// ... not final yet.
    pub open: usize,
    /// `picked / detected` (0 for a tree with no apples).
    pub picked_share: f64,
}

/// The tree an apple at `x_m` hangs on: the nearest trunk within half a spacing.
#[must_use]
pub fn tree_of(x_m: f64, trunks_x_m: &[f64], spacing_m: f64) -> Option<usize> {
    let (i, d) = trunks_x_m.iter().enumerate().map(|(i, t)| (i, (x_m - t).abs())).min_by(|a, b| a.1.total_cmp(&b.1))?;
    (d <= 0.5 * spacing_m + 1e-9).then_some(i)
}

/// One row per apple in `coordinator`'s book, by id.
#[must_use]
pub fn harvest_rows(coordinator: &Coordinator, trunks_x_m: &[f64], spacing_m: f64) -> Vec<HarvestRow> {
    coordinator
        .apples()
        .map(|a| HarvestRow {
            apple: a.id.0,
            tree: tree_of(a.world_m.x, trunks_x_m, spacing_m),
            x_m: a.world_m.x,
            y_m: a.world_m.y,
            z_m: a.world_m.z,
            diameter_m: a.diameter_m,
            outcome: a.state.kind(),
            arm: a.state.arm().map(|arm| arm.0),
            attempts: a.history.assignments,
            detected_s: a.history.detected_s,
            last_assigned_s: a.history.last_assigned_s,
            finished_s: a.history.finished_s,
            cycle_s: a.history.cycle_s,
            reason: a.state.reason().map(str::to_owned),
        })
        .collect()
}

/// One summary per tree of the row (trees with no detected apple included).
#[must_use]
pub fn tree_summaries(rows: &[HarvestRow], trunks_x_m: &[f64]) -> Vec<TreeSummary> {
    let mut trees: Vec<TreeSummary> = trunks_x_m
        .iter()
        .enumerate()
        .map(|(tree, &trunk_x_m)| TreeSummary {
            tree,
            trunk_x_m,
            detected: 0,
            picked: 0,
            missed: 0,
            failed: 0,
            unreachable: 0,
            expired: 0,
            open: 0,
            picked_share: 0.0,
        })
        .collect();
    for r in rows {
        let Some(t) = r.tree.and_then(|i| trees.get_mut(i)) else { continue };
        t.detected += 1;
        match r.outcome {
            AppleStateKind::Picked => t.picked += 1,
            AppleStateKind::Missed => t.missed += 1,
            AppleStateKind::Failed => t.failed += 1,
            AppleStateKind::Unreachable => t.unreachable += 1,
            AppleStateKind::Expired => t.expired += 1,
            AppleStateKind::Unassigned | AppleStateKind::Assigned => t.open += 1,
        }
    }
    for t in &mut trees {
        t.picked_share = if t.detected == 0 { 0.0 } else { t.picked as f64 / t.detected as f64 };
    }
    trees
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CoordinatorParams, GreedySoonest};
    use vinebank_msg::{AppleId, ArmId, Message, PickReport, PickResult, samples};

    #[test]
    fn an_apple_belongs_to_the_nearest_trunk_within_half_a_spacing() {
        let trunks = [0.45, 1.35, 2.25];
        assert_eq!(tree_of(0.0, &trunks, 0.9), Some(0));
        assert_eq!(tree_of(1.0, &trunks, 0.9), Some(1));
        assert_eq!(tree_of(2.7, &trunks, 0.9), Some(2));
        assert_eq!(tree_of(3.5, &trunks, 0.9), None, "past the last tree");
        assert_eq!(tree_of(1.0, &[], 0.9), None);
    }

    #[test]
    fn rows_follow_the_book_and_trees_add_them_up() {
        let bank = vinebank_config::BankConfig::embedded_default();
        let mut c = Coordinator::new(CoordinatorParams::for_bank(&bank), Box::new(GreedySoonest));
        let arm = ArmId(bank.arms[0].id);
        c.arm_alive(0.0, arm, true);
        c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 2.0, 60.0)));
        // In front of the arm's collar, inside its cone.
        let collar = c.arms().next().map(|s| s.reach.mount.arm_to_platform.translation.vector).unwrap();
        let d = samples::detections(1.0, 2.0, [samples::detected(1, [collar.x, 1.3, 1.6]), samples::detected(2, [40.0, 9.0, 9.0])]);
        // (Started at 0: by 1.5 s it has waited out the arms' stop latch.)
        c.tick(0.0);
        c.handle(1.0, &Message::Detections(d));
        c.take_in_detections(usize::MAX);
        c.tick(1.5);
        let assigned = c.apples().find(|a| a.id == AppleId(1)).map(|a| a.state.arm());
        let rows = harvest_rows(&c, &bank.orchard.trunks_x_m(), bank.orchard.tree_spacing_m);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].outcome, AppleStateKind::Unreachable);
        assert!(rows[1].reason.is_some());
        assert_eq!(rows[1].finished_s, Some(1.0), "unreachable from its detection");
        if let Some(Some(by)) = assigned {
            let r = PickReport {
                time_s: 9.0,
                cycle_s: 6.5,
                phases_s: [0.5, 3.0, 0.2, 0.3, 2.3, 0.2],
                bound_s: 4.0,
                ..samples::pick_report(by.0, 1, PickResult::Picked)
            };
            c.handle(9.0, &Message::PickReport(r));
            let rows = harvest_rows(&c, &bank.orchard.trunks_x_m(), bank.orchard.tree_spacing_m);
            let r = &rows[0];
            assert_eq!((r.outcome, r.arm, r.attempts), (AppleStateKind::Picked, Some(by.0), 1));
            assert_eq!((r.detected_s, r.last_assigned_s, r.finished_s, r.cycle_s), (1.0, Some(1.5), Some(9.0), Some(6.5)));
            let trees = tree_summaries(&rows, &bank.orchard.trunks_x_m());
            assert_eq!(trees.len(), bank.orchard.trunks_x_m().len());
            assert_eq!(trees.iter().map(|t| t.picked).sum::<usize>(), 1, "{rows:?}");
            assert_eq!(trees.iter().map(|t| t.detected).sum::<usize>(), rows.iter().filter(|r| r.tree.is_some()).count());
        } else {
            panic!("the free arm was given the reachable apple: {:?}", c.apples().map(|a| a.state.clone()).collect::<Vec<_>>());
        }
    }
}
