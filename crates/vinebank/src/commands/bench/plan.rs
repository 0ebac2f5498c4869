//! `vinebank bench plan`: the same seeded scenes through every planning
//! policy, each run measured against its own upper bounds.

use crate::shared::Context;
use anyhow::{Context as _, Result, ensure};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use vinebank_sim::{Observer, Report, SimOptions, World};
use vinebank_view::blueprint::RunTab;
use vinebank_view::{RunsRecording, SimRecorder, paths};

/// `vinebank bench plan ...`
#[derive(Debug, Args)]
pub struct PlanBenchArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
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
}

/// Times every coordinator tick that re-planned (the world reads no clock;
/// a tick with nothing new to plan is not a sample).
#[derive(Default)]
struct ReplanTimer {
    samples_us: Vec<f64>,
    /// The last tick's duration, until the step's end tells whether it re-planned.
    last_tick_us: Option<f64>,
    replans_seen: u64,
}

impl Observer for ReplanTimer {
    fn on_step(&mut self, world: &World) {
        let replans = world.coordinator.stats().replans;
        if replans < self.replans_seen {
            // A new scene's world.
            self.replans_seen = 0;
        }
        if let Some(us) = self.last_tick_us.take()
            && replans > self.replans_seen
        {
            self.samples_us.push(us);
        }
        self.replans_seen = replans;
    }

    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        let t = Instant::now();
        tick();
        self.last_tick_us = Some(t.elapsed().as_secs_f64() * 1e6);
    }
}

/// Both observers of a recorded run: the tick timer and the recorder.
struct TimedRecorder<'a> {
    timer: &'a mut ReplanTimer,
    recorder: SimRecorder,
}

impl Observer for TimedRecorder<'_> {
    fn on_step(&mut self, world: &World) {
        self.timer.on_step(world);
        self.recorder.on_step(world);
    }

    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        let t = Instant::now();
        self.recorder.around_coordinator_tick(tick);
        self.timer.last_tick_us = Some(t.elapsed().as_secs_f64() * 1e6);
    }
}

/// Runs `world` drawn into `rec` under `runs/<policy>-<seed>/`, with its summary.
fn record_run(runs: &RunsRecording, world: &mut World, timer: &mut ReplanTimer, rate_hz: f64) -> Result<Report> {
    let view = runs.view(&paths::run(&world.bank.coordinator.policy, world.seed))?;
    let mut observer = TimedRecorder { timer, recorder: SimRecorder::new(view, world, rate_hz) };
    let report = world.run(&mut observer);
    let mut recorder = observer.recorder;
    recorder.summary(&run_summary(&report))?;
    recorder.finish(world)?;
    Ok(report)
}

/// A run's summary as markdown: what a reader compares first.
fn run_summary(r: &Report) -> String {
    format!(
        "**{}**, seed {}\n\n\
         - picked **{}** apples, {} of the {} pickable ({:.1} %)\n\
         - **{:.0} apples per hour** (bound {:.0})\n\
         - gap to bound {:.1} % (at most {} apples)\n\
         - mean cycle {:.2} s ({:.2}x its physical bound), {:.0} s simulated\n",
        r.policy,
        r.seed,
        r.apples_picked,
        r.apples_picked_pickable,
        r.apples_pickable,
        100.0 * r.picked_share_of_pickable,
        r.apples_per_hour,
        r.upper_bound_apples_per_hour,
        100.0 * r.gap_to_bound,
        r.upper_bound_apples,
        r.mean_cycle_s,
        r.mean_cycle_bound_ratio,
        r.sim_duration_s,
    )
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
    /// Latency of the coordinator ticks that re-planned, over every scene, median, us.
    pub replan_p50_us: f64,
    /// ... 99th percentile, us.
    pub replan_p99_us: f64,
    /// Interference violations over every scene (must be 0).
    pub interference_violations: u64,
    /// Double picks over every scene (must be 0).
    pub double_picks: usize,
}

fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Runs `vinebank bench plan`.
pub fn run(ctx: &Context, args: &PlanBenchArgs) -> Result<()> {
    ensure!((1..=1000).contains(&args.scenes), "--scenes {} must be between 1 and 1000", args.scenes);
    let bank = ctx.bank(args.config.as_deref())?;
    let policies: Vec<String> = if args.policy == "all" {
        ["greedy", "hungarian", "lookahead"].iter().map(|s| (*s).to_owned()).collect()
    } else {
        ensure!(
            vinebank_config::POLICY_NAMES.contains(&args.policy.as_str()),
            "--policy {}: one of all, {}",
            args.policy,
            vinebank_config::POLICY_NAMES.join(", ")
        );
        vec![args.policy.clone()]
    };
    let seeds: Vec<u64> = (0..args.scenes as u64).map(|i| args.first_seed + i).collect();
    let recorded = seeds.len().min(args.rrd_scenes);
    let runs_rrd = match &args.rrd {
        Some(path) => {
            ensure!(args.rrd_rate_hz.is_finite() && args.rrd_rate_hz > 0.0, "--rrd-rate-hz {} must be a positive number", args.rrd_rate_hz);
            let runs: Vec<RunTab> = seeds[..recorded]
                .iter()
                .flat_map(|seed| {
                    policies.iter().map(move |p| RunTab { tab: format!("seed {seed}"), title: p.clone(), root: paths::run(p, *seed) })
                })
                .collect();
            Some(RunsRecording::create(path, &bank, &runs)?)
        }
        None => None,
    };
    let mut rows = Vec::new();
    for policy in &policies {
        let mut reports: Vec<Report> = Vec::new();
        let mut timer = ReplanTimer::default();
        for (i, &seed) in seeds.iter().enumerate() {
            let mut b = bank.clone();
            b.coordinator.policy.clone_from(policy);
            let mut world = World::new(b, SimOptions { seed, duration_s: None });
            let report = match runs_rrd.as_ref().filter(|_| i < recorded) {
                Some(runs) => record_run(runs, &mut world, &mut timer, args.rrd_rate_hz)?,
                None => world.run(&mut timer),
            };
            reports.push(report);
            if !args.json {
                eprint!(".");
            }
        }
        let col = |f: &dyn Fn(&Report) -> f64| reports.iter().map(f).collect::<Vec<f64>>();
        let pick = col(&|r| r.picked_share_of_pickable);
        let reach = col(&|r| r.picked_share_of_reachable);
        let idle = col(&|r| 1.0 - r.per_arm.iter().map(|a| a.utilisation).sum::<f64>() / r.per_arm.len().max(1) as f64);
        let gap = col(&|r| r.gap_to_bound);
        rows.push(PolicyRow {
            policy: reports.first().map_or_else(|| policy.clone(), |r| r.policy.clone()),
            scenes: reports.len(),
            picked_share_of_pickable_min: quantile(&pick, 0.0),
            picked_share_of_pickable_median: quantile(&pick, 0.5),
            picked_share_of_reachable_min: quantile(&reach, 0.0),
            picked_share_of_reachable_median: quantile(&reach, 0.5),
            apples_per_hour_median: quantile(&col(&|r| r.apples_per_hour), 0.5),
            upper_bound_apples_per_hour_median: quantile(&col(&|r| r.upper_bound_apples_per_hour), 0.5),
            arm_idle_share_median: quantile(&idle, 0.5),
            mean_cycle_s_median: quantile(&col(&|r| r.mean_cycle_s), 0.5),
            mean_cycle_bound_ratio_median: quantile(&col(&|r| r.mean_cycle_bound_ratio), 0.5),
            gap_to_bound_max: quantile(&gap, 1.0),
            gap_to_bound_median: quantile(&gap, 0.5),
            replan_p50_us: quantile(&timer.samples_us, 0.5),
            replan_p99_us: quantile(&timer.samples_us, 0.99),
            interference_violations: reports.iter().map(|r| r.interference_violations).sum(),
            double_picks: reports.iter().map(|r| r.double_picks).sum(),
        });
    }
    if let (Some(runs), Some(path)) = (runs_rrd, &args.rrd) {
        runs.finish().context("cannot finish the recording")?;
        let mb = std::fs::metadata(path).map_or(0.0, |m| m.len() as f64 / 1e6);
        eprintln!(
            "\nrecording {} ({mb:.1} MB): {} runs under runs/<policy>-<seed>/, one tab per scene; view it with `rerun {}`",
            path.display(),
            recorded * policies.len(),
            path.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    eprintln!();
    println!(
        "vinebank bench plan: {} ({} arms), seeds {}..={} ({} scenes, grasp failures {:.0} %)",
        bank.name,
        bank.arms.len(),
        seeds[0],
        seeds[seeds.len() - 1],
        seeds.len(),
        100.0 * bank.orchard.grasp_failure_rate
    );
    println!(
        "{:<10} {:>15} {:>15} {:>13} {:>11} {:>8} {:>9} {:>11} {:>14} {:>13} {:>6}",
        "policy",
        "pickable% min/med",
        "reachable% min/med",
        "apples/h med",
        "bound/h",
        "idle %",
        "cycle s",
        "cycle/bound",
        "gap max/med %",
        "replan p50/p99 us",
        "interf"
    );
    for r in &rows {
        println!(
            "{:<10} {:>8.1}/{:<8.1} {:>8.1}/{:<8.1} {:>13.0} {:>11.0} {:>8.1} {:>9.2} {:>11.2} {:>7.1}/{:<6.1} {:>7.0}/{:<7.0} {:>6}",
            r.policy,
            100.0 * r.picked_share_of_pickable_min,
            100.0 * r.picked_share_of_pickable_median,
            100.0 * r.picked_share_of_reachable_min,
            100.0 * r.picked_share_of_reachable_median,
            r.apples_per_hour_median,
            r.upper_bound_apples_per_hour_median,
            100.0 * r.arm_idle_share_median,
            r.mean_cycle_s_median,
            r.mean_cycle_bound_ratio_median,
            100.0 * r.gap_to_bound_max,
            100.0 * r.gap_to_bound_median,
            r.replan_p50_us,
            r.replan_p99_us,
            r.interference_violations
        );
    }
    if let (Some(g), Some(best)) = (rows.iter().find(|r| r.policy == "greedy"), rows.iter().find(|r| r.policy == "lookahead")) {
        println!("lookahead / greedy apples per hour (medians): {:.2}x", best.apples_per_hour_median / g.apples_per_hour_median.max(1e-9));
    }
    Ok(())
}
