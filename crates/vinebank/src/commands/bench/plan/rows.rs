//! One row per run of a planning sweep, as it is kept in the sweep's CSV,
//! and the per-policy table made from the rows.
//!
//! A row holds every parameter that identifies its run (its index in the
//! sweep, the bank, the policy, the seed) and every outcome, so a sweep's
//! rows can be joined from any number of files and still say what they are.
//! The outcome columns are a pure function of the run's parameters (the
//! simulation is deterministic); the columns named `timing_*` are measured
//! with the wall clock and differ from run to run.

use serde::{Deserialize, Serialize};
use vinebank_sim::Report;

/// One run of a sweep: its parameters, its outcomes, its timings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// The run's position in the whole sweep (policy-major, then scene).
    pub index: usize,
    /// The bank's name.
    pub bank: String,
    /// Arms in the bank.
    pub arms: usize,
    /// The planning policy.
    pub policy: String,
    /// The scene and noise seed.
    pub seed: u64,
    /// Apples in the row.
    pub apples_total: usize,
    /// Apples picked.
    pub apples_picked: usize,
    /// Apples reachable, graspable and detected at least once.
    pub apples_pickable: usize,
    /// Share of the pickable apples picked.
    pub picked_share_of_pickable: f64,
    /// Share of the reachable apples picked.
    pub picked_share_of_reachable: f64,
    /// Apples per hour of simulated time.
    pub apples_per_hour: f64,
    /// The bound on apples per hour (every arm busy at its physical bound).
    pub upper_bound_apples_per_hour: f64,
    /// Mean over arms of the share of the run an arm had no apple.
    pub arm_idle_share: f64,
    /// Mean pick cycle, s.
    pub mean_cycle_s: f64,
    /// Mean cycle / physical bound.
    pub mean_cycle_bound_ratio: f64,
    /// `1 - picked pickable / the apples bound`.
    pub gap_to_bound: f64,
    /// `1 - the time bound / when the last pickable apple was picked`.
    pub gap_to_time_bound: f64,
    /// Coordinator re-plans.
    pub replans: u64,
    /// Interference violations (must be 0).
    pub interference_violations: u64,
    /// Double picks (must be 0).
    pub double_picks: usize,
    /// Simulated time, s.
    pub sim_duration_s: f64,
    /// Timing, not an outcome: the run's wall time, s.
    pub timing_wall_s: f64,
    /// Timing: latency of the run's coordinator ticks that re-planned, median, us.
    pub timing_replan_p50_us: f64,
    /// Timing: ... 99th percentile, us.
    pub timing_replan_p99_us: f64,
}

impl RunRow {
    /// The row of the run at `index` that gave `report`, with its timings.
    #[must_use]
    pub fn new(index: usize, report: &Report, wall_s: f64, replan_samples_us: &[f64]) -> Self {
        let utilisation = report.per_arm.iter().map(|a| a.utilisation).sum::<f64>() / report.per_arm.len().max(1) as f64;
        Self {
            index,
            bank: report.bank.clone(),
            arms: report.arms,
            policy: report.policy.clone(),
            seed: report.seed,
            apples_total: report.apples_total,
            apples_picked: report.apples_picked,
            apples_pickable: report.apples_pickable,
            picked_share_of_pickable: report.picked_share_of_pickable,
            picked_share_of_reachable: report.picked_share_of_reachable,
            apples_per_hour: report.apples_per_hour,
            upper_bound_apples_per_hour: report.upper_bound_apples_per_hour,
            arm_idle_share: 1.0 - utilisation,
            mean_cycle_s: report.mean_cycle_s,
            mean_cycle_bound_ratio: report.mean_cycle_bound_ratio,
            gap_to_bound: report.gap_to_bound,
            gap_to_time_bound: report.gap_to_time_bound,
            replans: report.replans,
            interference_violations: report.interference_violations,
            double_picks: report.double_picks,
            sim_duration_s: report.sim_duration_s,
            timing_wall_s: wall_s,
            timing_replan_p50_us: quantile(replan_samples_us, 0.5),
            timing_replan_p99_us: quantile(replan_samples_us, 0.99),
        }
    }

    /// The row without its timing columns: what two runs of the same
    /// parameters must agree on, whatever the split or `--jobs`.
    #[cfg(test)]
    #[must_use]
    pub fn outcome(&self) -> Self {
        Self { timing_wall_s: 0.0, timing_replan_p50_us: 0.0, timing_replan_p99_us: 0.0, ..self.clone() }
    }

    /// A made-up row for tests: run `index` of `policy` on `bank` with
    /// `arms` arms, seed `seed`, `index` apples picked, made-up figures.
    #[cfg(test)]
    #[must_use]
    pub fn example(index: usize, bank: &str, arms: usize, policy: &str, seed: u64) -> Self {
        Self {
            index,
            bank: bank.into(),
            arms,
            policy: policy.into(),
            seed,
            apples_total: 10,
            apples_picked: index,
            apples_pickable: 8,
            picked_share_of_pickable: 0.5,
            picked_share_of_reachable: 0.5,
            apples_per_hour: 100.0,
            upper_bound_apples_per_hour: 200.0,
            arm_idle_share: 0.25,
            mean_cycle_s: 5.0,
            mean_cycle_bound_ratio: 1.5,
            gap_to_bound: 0.1,
            gap_to_time_bound: 0.2,
            replans: 3,
            interference_violations: 0,
            double_picks: 0,
            sim_duration_s: 60.0,
            timing_wall_s: 1.0,
            timing_replan_p50_us: 2.0,
            timing_replan_p99_us: 4.0,
        }
    }
}

/// One policy's figures over the scenes.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyRow {
    /// The policy.
    pub policy: String,
    /// Scenes run.
    pub scenes: usize,
    /// Share of the pickable apples picked: worst scene.
    pub picked_share_of_pickable_min: f64,
    /// ... median scene.
    pub picked_share_of_pickable_median: f64,
    /// Share of the reachable apples picked: worst scene.
    pub picked_share_of_reachable_min: f64,
    /// ... median scene.
    pub picked_share_of_reachable_median: f64,
    /// Apples per hour, median scene.
    pub apples_per_hour_median: f64,
    /// The bound on apples per hour, median scene.
    pub upper_bound_apples_per_hour_median: f64,
    /// Mean over arms of the share of the run an arm had no apple, median scene.
    pub arm_idle_share_median: f64,
    /// Mean pick cycle, median scene, s.
    pub mean_cycle_s_median: f64,
    /// Mean cycle / physical bound, median scene.
    pub mean_cycle_bound_ratio_median: f64,
    /// Gap to the apples bound: worst scene.
    pub gap_to_bound_max: f64,
    /// ... median scene.
    pub gap_to_bound_median: f64,
    /// Timing: the median run's median re-plan latency, us.
    pub replan_p50_us: f64,
    /// Timing: the median run's 99th-percentile re-plan latency, us.
    pub replan_p99_us: f64,
    /// Interference violations over every scene (must be 0).
    pub interference_violations: u64,
    /// Double picks over every scene (must be 0).
    pub double_picks: usize,
}

impl PolicyRow {
    /// The figures of `policy` over its `runs` (not empty).
    #[must_use]
    pub fn over(policy: &str, runs: &[&RunRow]) -> Self {
        let col = |f: &dyn Fn(&RunRow) -> f64| runs.iter().map(|r| f(r)).collect::<Vec<f64>>();
        let pick = col(&|r| r.picked_share_of_pickable);
        let reach = col(&|r| r.picked_share_of_reachable);
        let gap = col(&|r| r.gap_to_bound);
        Self {
            policy: policy.to_owned(),
            scenes: runs.len(),
            picked_share_of_pickable_min: quantile(&pick, 0.0),
            picked_share_of_pickable_median: quantile(&pick, 0.5),
            picked_share_of_reachable_min: quantile(&reach, 0.0),
            picked_share_of_reachable_median: quantile(&reach, 0.5),
            apples_per_hour_median: quantile(&col(&|r| r.apples_per_hour), 0.5),
            upper_bound_apples_per_hour_median: quantile(&col(&|r| r.upper_bound_apples_per_hour), 0.5),
            arm_idle_share_median: quantile(&col(&|r| r.arm_idle_share), 0.5),
            mean_cycle_s_median: quantile(&col(&|r| r.mean_cycle_s), 0.5),
            mean_cycle_bound_ratio_median: quantile(&col(&|r| r.mean_cycle_bound_ratio), 0.5),
            gap_to_bound_max: quantile(&gap, 1.0),
            gap_to_bound_median: quantile(&gap, 0.5),
            replan_p50_us: quantile(&col(&|r| r.timing_replan_p50_us), 0.5),
            replan_p99_us: quantile(&col(&|r| r.timing_replan_p99_us), 0.5),
            interference_violations: runs.iter().map(|r| r.interference_violations).sum(),
            double_picks: runs.iter().map(|r| r.double_picks).sum(),
        }
    }
}

/// The policies of `rows`, each once, in the order the rows meet them.
#[must_use]
pub fn policies_in_order(rows: &[RunRow]) -> Vec<&str> {
    let mut policies: Vec<&str> = Vec::new();
    for r in rows {
        if !policies.contains(&r.policy.as_str()) {
            policies.push(&r.policy);
        }
    }
    policies
}

/// The table of a one-bank sweep from its rows (in index order): a line
/// per policy, in the order the rows meet them.
#[must_use]
pub fn policy_table(rows: &[RunRow]) -> Vec<PolicyRow> {
    policies_in_order(rows)
        .into_iter()
        .map(|p| {
            let runs: Vec<&RunRow> = rows.iter().filter(|r| r.policy == p).collect();
            PolicyRow::over(p, &runs)
        })
        .collect()
}

/// The `q` quantile of `values` (nearest rank; 0 for none).
#[must_use]
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(index: usize, share: f64, p50: f64) -> RunRow {
        RunRow {
            apples_picked: 5,
            picked_share_of_pickable: share,
            picked_share_of_reachable: share,
            apples_per_hour: 100.0 * share,
            gap_to_bound: 1.0 - share,
            gap_to_time_bound: 0.5,
            timing_replan_p50_us: p50,
            timing_replan_p99_us: 2.0 * p50,
            ..RunRow::example(index, "b", 2, "greedy", 100 + index as u64)
        }
    }

    #[test]
    fn the_outcome_drops_timings_only() {
        let (a, mut b) = (row(0, 0.5, 10.0), row(0, 0.5, 99.0));
        b.timing_wall_s = 7.0;
        assert_ne!(a, b);
        assert_eq!(a.outcome(), b.outcome());
        b.apples_picked += 1;
        assert_ne!(a.outcome(), b.outcome(), "an outcome column is compared");
    }

    #[test]
    fn a_policy_row_takes_the_worst_and_the_median_scene() {
        let runs = [row(0, 0.9, 30.0), row(1, 0.5, 10.0), row(2, 0.7, 20.0)];
        let p = PolicyRow::over("greedy", &runs.iter().collect::<Vec<_>>());
        assert_eq!(p.scenes, 3);
        assert!((p.picked_share_of_pickable_min - 0.5).abs() < 1e-12);
        assert!((p.picked_share_of_pickable_median - 0.7).abs() < 1e-12);
        assert!((p.gap_to_bound_max - 0.5).abs() < 1e-12);
        assert!((p.replan_p50_us - 20.0).abs() < 1e-12);
    }

    #[test]
    fn a_row_survives_the_csv_bit_for_bit() {
        let mut r = row(4, 0.1 + 0.2, 1.0 / 3.0);
        r.apples_per_hour = 1_234.567_890_123_456_7;
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&r).unwrap();
        let bytes = w.into_inner().unwrap();
        let back: RunRow = csv::Reader::from_reader(bytes.as_slice()).deserialize().next().unwrap().unwrap();
        assert_eq!(back, r);
    }
}
