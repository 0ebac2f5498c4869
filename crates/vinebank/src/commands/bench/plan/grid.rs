//! `bench plan --grid`: the orchards a grower meets, not the one the
//! planner was tuned on. Every cell is a fruit load x a bank size (the
//! `--arms` layout on a 40 m row) x a platform mode; every cell runs every
//! policy on the same seeds, one CSV row per run, one table row per cell
//! and policy.

use super::rows::{RunRow, quantile};
use super::sweep::RunSpec;
use serde::Serialize;
use vinebank_config::{BankConfig, PlatformMode};

/// Fruit loads of the grid, apples per tree (the banks were tuned on 24).
pub const GRID_LOADS: [u32; 3] = [24, 48, 72];
/// Bank sizes of the grid, arms.
pub const GRID_ARMS: [usize; 3] = [4, 8, 16];
/// The grid's row, m: long enough for a 16-arm bank to work all along it.
pub const GRID_ROW_M: u32 = 40;
/// The platform modes of the grid.
pub const GRID_MODES: [PlatformMode; 2] = [PlatformMode::StopAndGo, PlatformMode::Continuous];

/// One cell of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Mean apples per tree.
    pub apples_per_tree: u32,
    /// Arms in the bank.
    pub arms: usize,
    /// How the platform moves.
    pub mode: PlatformMode,
}

/// A platform mode as the config writes it.
#[must_use]
pub fn mode_name(mode: PlatformMode) -> &'static str {
    match mode {
        PlatformMode::StopAndGo => "stop-and-go",
        PlatformMode::Continuous => "continuous",
    }
}

impl Cell {
    /// The cell's bank name (its CSV rows carry it): `grid-<arms>-<load>-<mode>`.
    #[must_use]
    pub fn name(&self) -> String {
        format!("grid-{}-{}-{}", self.arms, self.apples_per_tree, mode_name(self.mode))
    }

    /// The cell whose bank name is `name`, if it is one of the grid's.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        cells().into_iter().find(|c| c.name() == name)
    }

    /// `base` with the cell's arms laid out (`--arms`), row, load and mode;
    /// the platform ends as far past the row as `base`'s does.
    #[must_use]
    pub fn bank(&self, base: &BankConfig) -> BankConfig {
        let mut b = base.with_generated_arms(self.arms);
        let past_row_m = base.platform.end_x_m - base.orchard.row_length_m;
        b.orchard.row_length_m = f64::from(GRID_ROW_M);
        b.platform.end_x_m = b.orchard.row_length_m + past_row_m;
        b.orchard.apples_per_tree = f64::from(self.apples_per_tree);
        b.platform.mode = self.mode;
        b.name = self.name();
        b
    }
}

/// Every cell: load-major, then bank size, then mode.
#[must_use]
pub fn cells() -> Vec<Cell> {
    GRID_LOADS
        .iter()
        .flat_map(|&apples_per_tree| {
            GRID_ARMS.iter().flat_map(move |&arms| GRID_MODES.iter().map(move |&mode| Cell { apples_per_tree, arms, mode }))
        })
        .collect()
}

/// One run of the grid: its cell and its run of that cell's sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct GridRun {
    /// The cell.
    pub cell: Cell,
    /// The run (its index counts through the whole grid).
    pub spec: RunSpec,
}

/// Every run of the grid: cell-major, then policy, then seed.
#[must_use]
pub fn runs(policies: &[String], first_seed: u64, scenes: usize) -> Vec<GridRun> {
    let mut out = Vec::new();
    for cell in cells() {
        for policy in policies {
            for scene in 0..scenes {
                let spec = RunSpec { index: out.len(), policy: policy.clone(), seed: first_seed + scene as u64, scene };
                out.push(GridRun { cell, spec });
            }
        }
    }
    out
}

/// One cell and policy over its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct CellRow {
    /// Apples per tree.
    pub apples_per_tree: u32,
    /// Arms.
    pub arms: usize,
    /// Platform mode.
    pub mode: &'static str,
    /// The policy.
    pub policy: String,
    /// Seeds run.
    pub scenes: usize,
    /// Share of the pickable apples picked: worst seed.
    pub picked_share_of_pickable_min: f64,
    /// ... median seed.
    pub picked_share_of_pickable_median: f64,
    /// Share of all the row's fruit picked, median seed.
    pub picked_share_of_all_median: f64,
    /// Apples per hour, median seed.
    pub apples_per_hour_median: f64,
    /// ... per arm.
    pub apples_per_hour_per_arm_median: f64,
    /// Mean arm utilisation (share of the run with an apple), median seed.
    pub utilisation_median: f64,
    /// Gap to the apples bound, median seed.
    pub gap_to_count_bound_median: f64,
    /// Smallest margin to the apples bound over the seeds (negative: a
    /// run beat it, which must never happen).
    pub count_bound_margin_min: f64,
    /// Gap to the apples-per-hour bound, median seed.
    pub gap_to_rate_bound_median: f64,
    /// Smallest margin to the apples-per-hour bound over the seeds.
    pub rate_bound_margin_min: f64,
    /// Gap to the time bound, median seed.
    pub gap_to_time_bound_median: f64,
    /// Smallest margin to the time bound over the seeds.
    pub time_bound_margin_min: f64,
    /// Interference violations over every seed (must be 0).
    pub interference_violations: u64,
}

impl CellRow {
    /// The figures of `cell` and `policy` over `runs` (not empty).
    #[must_use]
    pub fn over(cell: &Cell, policy: &str, runs: &[&RunRow]) -> Self {
        let col = |f: &dyn Fn(&RunRow) -> f64| runs.iter().map(|r| f(r)).collect::<Vec<f64>>();
        let pick = col(&|r| r.picked_share_of_pickable);
        let rate_gap = col(&|r| 1.0 - r.apples_per_hour / r.upper_bound_apples_per_hour.max(1e-9));
        let count_gap = col(&|r| r.gap_to_bound);
        let per_hour = col(&|r| r.apples_per_hour);
        let time_gap = col(&|r| r.gap_to_time_bound);
        Self {
            apples_per_tree: cell.apples_per_tree,
            arms: cell.arms,
            mode: mode_name(cell.mode),
            policy: policy.to_owned(),
            scenes: runs.len(),
            picked_share_of_pickable_min: quantile(&pick, 0.0),
            picked_share_of_pickable_median: quantile(&pick, 0.5),
            picked_share_of_all_median: quantile(&col(&|r| r.apples_picked as f64 / r.apples_total.max(1) as f64), 0.5),
            apples_per_hour_median: quantile(&per_hour, 0.5),
            apples_per_hour_per_arm_median: quantile(&per_hour, 0.5) / cell.arms.max(1) as f64,
            utilisation_median: quantile(&col(&|r| 1.0 - r.arm_idle_share), 0.5),
            gap_to_count_bound_median: quantile(&count_gap, 0.5),
            count_bound_margin_min: quantile(&count_gap, 0.0),
            gap_to_rate_bound_median: quantile(&rate_gap, 0.5),
            rate_bound_margin_min: quantile(&rate_gap, 0.0),
            gap_to_time_bound_median: quantile(&time_gap, 0.5),
            time_bound_margin_min: quantile(&time_gap, 0.0),
            interference_violations: runs.iter().map(|r| r.interference_violations).sum(),
        }
    }
}

/// The grid's table from its rows: a line per cell (in the grid's order)
/// and policy (in the order the rows meet them), each over its seeds.
#[must_use]
pub fn table(rows: &[RunRow]) -> Vec<CellRow> {
    let policies = super::rows::policies_in_order(rows);
    let mut out = Vec::new();
    for cell in cells() {
        let name = cell.name();
        for p in &policies {
            let of: Vec<&RunRow> = rows.iter().filter(|r| r.bank == name && r.policy == *p).collect();
            if !of.is_empty() {
                out.push(CellRow::over(&cell, p, &of));
            }
        }
    }
    out
}

/// Prints the grid's table, one line per cell and policy.
pub fn print(header: &str, rows: &[CellRow]) {
    println!("{header}");
    println!(
        "{:>5} {:>4} {:<12} {:<10} {:>17} {:>7} {:>9} {:>7} {:>7} {:>15} {:>15} {:>15} {:>6}",
        "load",
        "arms",
        "mode",
        "policy",
        "pickable% min/med",
        "all %",
        "apples/h",
        "per arm",
        "util %",
        "count gap/margin",
        "rate gap/margin",
        "time gap/margin",
        "interf"
    );
    for r in rows {
        println!(
            "{:>5} {:>4} {:<12} {:<10} {:>8.1}/{:<8.1} {:>7.1} {:>9.0} {:>7.0} {:>7.1} {:>7.1}/{:<7.1} {:>7.1}/{:<7.1} {:>7.1}/{:<7.1} {:>6}",
            r.apples_per_tree,
            r.arms,
            r.mode,
            r.policy,
            100.0 * r.picked_share_of_pickable_min,
            100.0 * r.picked_share_of_pickable_median,
            100.0 * r.picked_share_of_all_median,
            r.apples_per_hour_median,
            r.apples_per_hour_per_arm_median,
            100.0 * r.utilisation_median,
            100.0 * r.gap_to_count_bound_median,
            100.0 * r.count_bound_margin_min,
            100.0 * r.gap_to_rate_bound_median,
            100.0 * r.rate_bound_margin_min,
            100.0 * r.gap_to_time_bound_median,
            100.0 * r.time_bound_margin_min,
            r.interference_violations
        );
    }
    println!("(gaps: 1 - achieved / bound, median seed; margins: the smallest gap over the seeds, never below 0)");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_has_every_load_bank_and_mode_once_and_its_runs_are_numbered_through() {
        let c = cells();
        assert_eq!(c.len(), GRID_LOADS.len() * GRID_ARMS.len() * GRID_MODES.len());
        for (i, a) in c.iter().enumerate() {
            assert!(c.iter().skip(i + 1).all(|b| b != a), "{a:?} twice");
        }
        let policies = vec!["greedy".to_owned(), "lookahead".to_owned()];
        let r = runs(&policies, 100, 3);
        assert_eq!(r.len(), c.len() * 2 * 3);
        assert!(r.iter().enumerate().all(|(i, g)| g.spec.index == i));
        // Every cell and policy meets the same seeds.
        assert!(r.iter().all(|g| (100..103).contains(&g.spec.seed)));
    }

    #[test]
    fn a_cells_bank_is_the_arms_layout_on_the_long_row_with_its_load_and_mode() {
        let mut base = BankConfig::embedded_default();
        base.catcher = Some(vinebank_config::BELTS_UNDER_THE_ROWS);
        let cell = Cell { apples_per_tree: 72, arms: 16, mode: PlatformMode::Continuous };
        let b = cell.bank(&base);
        assert_eq!(b.arms.len(), 16);
        assert_eq!(b.orchard.row_length_m, 40.0);
        assert_eq!(b.orchard.apples_per_tree, 72.0);
        assert_eq!(b.platform.mode, PlatformMode::Continuous);
        assert!((b.platform.end_x_m - b.orchard.row_length_m - (base.platform.end_x_m - base.orchard.row_length_m)).abs() < 1e-12);
        assert_eq!(b.name, "grid-16-72-continuous");
        assert_eq!(Cell::from_name(&b.name), Some(cell), "a row's bank names its cell");
        assert_eq!(Cell::from_name("grid-5-24-continuous"), None, "not a cell of the grid");
        assert!(b.catcher().is_some(), "the belts come with the layout");
    }
}
