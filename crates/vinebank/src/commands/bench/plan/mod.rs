//! `vinebank bench plan`: the same seeded scenes through every planning
//! policy, each run measured against its own upper bounds, the runs spread
//! over the machine's cores, each kept as a CSV row as it ends; a sweep
//! split into parts for several machines (`--shard`) and joined again
//! (`--merge`).

mod grid;
mod merge;
mod rows;
mod shard;
mod sweep;
mod sweep_log;
mod table;
mod timer;

use crate::shared::Context;
use anyhow::{Context as _, Result, bail, ensure};
use clap::Args;
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use rows::RunRow;
pub use shard::Shard;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;
use sweep::RunSpec;
use sweep_log::SweepLog;
use timer::{ReplanTimer, record_run};
use vinebank_sim::{SimOptions, World};
use vinebank_view::blueprint::RunTab;
use vinebank_view::{RunsRecording, paths};

/// `vinebank bench plan ...`
#[derive(Debug, Args)]
pub struct PlanBenchArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Lay N arms out on the bank's orchard and platform, as `sim --arms` does.
    #[arg(long, value_name = "N")]
    pub arms: Option<usize>,
    /// How many scenes (seeds) to run.
    #[arg(long, default_value_t = 5)]
    pub scenes: usize,
    /// The first seed (scenes use consecutive seeds; the default is not one the policies were tuned on).
    #[arg(long, default_value_t = 100)]
    pub first_seed: u64,
    /// One policy, or `all` (greedy, hungarian, lookahead).
    #[arg(long, default_value = "all")]
    pub policy: String,
    /// The table as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also write one Rerun recording holding the first `--rrd-scenes`
    /// scenes of every policy, each under `runs/<policy>-<seed>/`, side by side.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Scenes per policy that go into the recording (the others still run).
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub rrd_scenes: usize,
    /// Frames per simulated second in the recording.
    #[arg(long, default_value_t = 10.0, value_name = "HZ")]
    pub rrd_rate_hz: f64,
    /// Runs at once, each on its own thread (default: the machine's cores).
    /// The rows do not depend on it; only the timing columns do.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Keep every run as a CSV row (its parameters, outcomes and timings),
    /// written as the run ends.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Continue the sweep in `--csv FILE`: its runs are not run again.
    #[arg(long, requires = "csv", conflicts_with = "rrd")]
    pub resume: bool,
    /// Run the grid instead of one bank: apples per tree 24, 48 and 72 x
    /// 4, 8 and 16 arms (the `--arms` layout on a 40 m row of `--config`'s
    /// orchard) x stop-and-go and continuous, each cell with every policy
    /// on the same `--scenes` seeds; one table line per cell and policy,
    /// and with `--csv` a row per run (its bank column names the cell).
    #[arg(long, conflicts_with_all = ["arms", "rrd", "resume"])]
    pub grid: bool,
    /// Run only part I of N of the sweep (runs dealt round-robin by their
    /// index), for a sweep split over several machines; their `--csv`
    /// files are joined with `--merge`.
    #[arg(long, value_name = "I/N", conflicts_with = "rrd")]
    pub shard: Option<Shard>,
    /// Run nothing: join the CSV rows of a sweep's parts (`--shard`) and
    /// print its table (with `--csv FILE`, also write the joined rows).
    #[arg(long, num_args = 1.., value_name = "FILE", conflicts_with_all = ["config", "arms", "grid", "rrd", "resume", "shard"])]
    pub merge: Vec<PathBuf>,
}

/// Runs `vinebank bench plan`.
pub fn run(ctx: &Context, args: &PlanBenchArgs) -> Result<()> {
    if !args.merge.is_empty() {
        return run_merge(args);
    }
    ensure!((1..=1000).contains(&args.scenes), "--scenes {} must be between 1 and 1000", args.scenes);
    let jobs = args.jobs.unwrap_or_else(sweep::default_jobs);
    ensure!(jobs >= 1, "--jobs {jobs} must be at least 1");
    let bank = crate::commands::sim::with_arms(ctx.bank(args.config.as_deref())?, args.arms)?;
    let policies = policies_of(&args.policy)?;
    if args.grid {
        return run_grid(&bank, args, &policies, jobs);
    }
    let specs = sweep::runs(&policies, args.first_seed, args.scenes);
    let recorded = args.scenes.min(args.rrd_scenes);
    let runs_rrd = match &args.rrd {
        Some(path) => {
            ensure!(args.rrd_rate_hz.is_finite() && args.rrd_rate_hz > 0.0, "--rrd-rate-hz {} must be a positive number", args.rrd_rate_hz);
            let runs: Vec<RunTab> = specs
                .iter()
                .filter(|s| s.scene < recorded)
                .map(|s| RunTab { tab: format!("seed {}", s.seed), title: s.policy.clone(), root: paths::run(&s.policy, s.seed) })
                .collect();
            Some(RunsRecording::create(path, &bank, &runs)?)
        }
        None => None,
    };
    let (mut log, mut rows) = match &args.csv {
        Some(path) if args.resume => {
            let (log, rows) = SweepLog::resume(path, &specs, &bank.name, bank.arms.len())?;
            say!("{}: {} of the sweep's {} runs already done", path.display(), rows.len(), specs.len());
            (Some(log), rows)
        }
        Some(path) => (Some(SweepLog::create(path)?), Vec::new()),
        None => (None, Vec::new()),
    };
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    if let Some(r) = rows.iter().find(|r| !shard.holds(r.index)) {
        bail!(
            "{}: run {} is not part {shard}'s: the file is another part's",
            args.csv.as_ref().map_or(String::new(), |p| p.display().to_string()),
            r.index
        );
    }
    let done: BTreeSet<usize> = rows.iter().map(|r| r.index).collect();
    let pending: Vec<&RunSpec> = specs.iter().filter(|s| !done.contains(&s.index) && shard.holds(s.index)).collect();

    let run_one = |spec: &RunSpec| -> Result<RunRow> {
        let mut b = bank.clone();
        b.coordinator.policy.clone_from(&spec.policy);
        let mut world = World::new(b, SimOptions { seed: spec.seed, duration_s: None });
        let mut timer = ReplanTimer::default();
        let started = Instant::now();
        let report = match runs_rrd.as_ref().filter(|_| spec.scene < recorded) {
            Some(runs) => record_run(runs, &mut world, &mut timer, args.rrd_rate_hz)?,
            None => world.run(&mut timer),
        };
        let mut row = RunRow::new(spec.index, &report, started.elapsed().as_secs_f64(), &timer.samples_us);
        row.policy.clone_from(&spec.policy);
        Ok(row)
    };
    let (new_rows, wall_s) = run_logged(&pending, jobs, log.as_mut(), run_one)?;
    rows.extend(new_rows);
    say!(
        "{} runs in {wall_s:.1} s on {jobs} threads: {:.1} runs per minute",
        pending.len(),
        60.0 * pending.len() as f64 / wall_s.max(1e-9)
    );
    rows.sort_by_key(|r| r.index);
    let table = rows::policy_table(&rows);

    if let (Some(runs), Some(path)) = (runs_rrd, &args.rrd) {
        runs.finish().context("cannot finish the recording")?;
        let mb = std::fs::metadata(path).map_or(0.0, |m| m.len() as f64 / 1e6);
        say!(
            "recording {} ({mb:.1} MB): {} runs under runs/<policy>-<seed>/, one tab per scene; view it with `rerun {}`",
            path.display(),
            recorded * policies.len(),
            path.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&table)?);
        return Ok(());
    }
    let last_seed = args.first_seed + args.scenes as u64 - 1;
    table::print(
        &format!(
            "vinebank bench plan: {} ({} arms), seeds {}..={last_seed} ({} scenes, grasp failures {:.0} %){}",
            bank.name,
            bank.arms.len(),
            args.first_seed,
            args.scenes,
            100.0 * bank.orchard.grasp_failure_rate,
            part_note(args.shard)
        ),
        &table,
    );
    Ok(())
}

/// Runs `specs` on `jobs` threads with a progress bar, each row kept in
/// `log` as it ends: the rows (in the order they ended) and the wall time, s.
fn run_logged(
    specs: &[&RunSpec],
    jobs: usize,
    mut log: Option<&mut SweepLog>,
    run_one: impl Fn(&RunSpec) -> Result<RunRow> + Sync,
) -> Result<(Vec<RunRow>, f64)> {
    let bar = progress_bar(specs.len());
    let started = Instant::now();
    let mut rows = Vec::new();
    sweep::run_parallel(specs, jobs, run_one, |row| {
        if let Some(log) = log.as_mut() {
            log.append(&row)?;
        }
        rows.push(row);
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    Ok((rows, started.elapsed().as_secs_f64()))
}

/// The policies `--policy` names: one, or `all`.
fn policies_of(policy: &str) -> Result<Vec<String>> {
    if policy == "all" {
        return Ok(["greedy", "hungarian", "lookahead"].iter().map(|s| (*s).to_owned()).collect());
    }
    ensure!(vinebank_config::POLICY_NAMES.contains(&policy), "--policy {policy}: one of all, {}", vinebank_config::POLICY_NAMES.join(", "));
    Ok(vec![policy.to_owned()])
}

/// `bench plan --grid`: every cell of the grid with every policy.
fn run_grid(base: &vinebank_config::BankConfig, args: &PlanBenchArgs, policies: &[String], jobs: usize) -> Result<()> {
    let runs = grid::runs(policies, args.first_seed, args.scenes);
    let banks: Vec<(grid::Cell, vinebank_config::BankConfig)> = grid::cells().into_iter().map(|c| (c, c.bank(base))).collect();
    let mut log = args.csv.as_deref().map(SweepLog::create).transpose()?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let specs: Vec<&RunSpec> = runs.iter().map(|r| &r.spec).filter(|s| shard.holds(s.index)).collect();
    let run_one = |spec: &RunSpec| -> Result<RunRow> {
        let cell = runs[spec.index].cell;
        let (_, bank) = banks.iter().find(|(c, _)| *c == cell).context("every run's cell has a bank")?;
        let mut b = bank.clone();
        b.coordinator.policy.clone_from(&spec.policy);
        let mut world = World::new(b, SimOptions { seed: spec.seed, duration_s: None });
        let mut timer = ReplanTimer::default();
        let started = Instant::now();
        let report = world.run(&mut timer);
        let mut row = RunRow::new(spec.index, &report, started.elapsed().as_secs_f64(), &timer.samples_us);
        row.policy.clone_from(&spec.policy);
        Ok(row)
    };
    let (mut rows, wall_s) = run_logged(&specs, jobs, log.as_mut(), run_one)?;
    say!("{} runs in {wall_s:.1} s on {jobs} threads", specs.len());
    rows.sort_by_key(|r| r.index);
    let table = grid::table(&rows);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&table)?);
        return Ok(());
    }
    let last_seed = args.first_seed + args.scenes as u64 - 1;
    grid::print(
        &format!(
            "vinebank bench plan --grid: {}'s orchard on a {} m row, seeds {}..={last_seed} ({} per cell and policy){}",
            base.name,
            grid::GRID_ROW_M,
            args.first_seed,
            args.scenes,
            part_note(args.shard)
        ),
        &table,
    );
    Ok(())
}

/// The table header's note of a part of a sweep.
fn part_note(shard: Option<Shard>) -> String {
    shard.map_or(String::new(), |s| format!(", part {s} of the runs"))
}

/// `bench plan --merge FILES`: the joined rows' table (and with `--csv`, the rows).
fn run_merge(args: &PlanBenchArgs) -> Result<()> {
    let merged = merge::merge(&args.merge)?;
    if !merged.missing.is_empty() {
        say!(
            "warning: {} runs below the last one are in none of the files (a part not merged, or not finished): {}",
            merged.missing.len(),
            merged.missing.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")
        );
    }
    if let Some(path) = &args.csv {
        let mut log = SweepLog::create(path)?;
        for r in &merged.rows {
            log.append(r)?;
        }
    }
    let rows = &merged.rows;
    let (first, last) = (rows.iter().map(|r| r.seed).min().unwrap_or(0), rows.iter().map(|r| r.seed).max().unwrap_or(0));
    let from = format!("{} runs from {} files, seeds {first}..={last}", rows.len(), args.merge.len());
    if merged.grid {
        let table = grid::table(rows);
        if args.json {
            println!("{}", serde_json::to_string_pretty(&table)?);
        } else {
            grid::print(&format!("vinebank bench plan --merge: the grid, {from}"), &table);
        }
    } else {
        let table = rows::policy_table(rows);
        if args.json {
            println!("{}", serde_json::to_string_pretty(&table)?);
        } else {
            table::print(&format!("vinebank bench plan --merge: {} ({} arms), {from}", rows[0].bank, rows[0].arms), &table);
        }
    }
    Ok(())
}

/// Runs done, runs per minute and the time left, on stderr (hidden when
/// stderr is not a terminal).
fn progress_bar(runs: usize) -> ProgressBar {
    let bar = ProgressBar::new(runs as u64);
    let style = ProgressStyle::with_template("[{bar:30}] {pos}/{len} runs, {per_min} runs/min, {eta} left")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .with_key("per_min", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.1}", 60.0 * s.per_sec());
        })
        .progress_chars("=> ");
    bar.set_style(style);
    bar
}
