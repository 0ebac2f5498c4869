//! `vinebank sim`: the edge around `vinebank-sim` (wall clock, progress bar, files).

use crate::shared::Context;
use crate::shared::harvest_log;
use crate::shared::view::{ViewArgs, open_view_for, print_view_summary};
use anyhow::{Context as _, Result, ensure};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_sim::{NoObserver, Report, SimOptions, World};
use vinebank_view::{SimRecorder, ViewClock};

/// `vinebank sim ...`
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Lay N arms out on the bank's orchard and platform (the default bank's, or `--config`'s): columns 1.1 m apart, two rows, the bank's arm parameters, stops spaced with the bank's new width.
    #[arg(long, value_name = "N")]
    pub arms: Option<usize>,
    /// Scene and noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this much simulated time (default: when the platform has passed the row).
    #[arg(long, allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Platform driving speed, m/s (default: from the config).
    #[arg(long)]
    pub platform_speed_mps: Option<f64>,
    /// Planning policy: greedy, hungarian, lookahead or best (default: the config's `[coordinator] policy`).
    #[arg(long, value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(vinebank_config::POLICY_NAMES))]
    pub policy: Option<String>,
    /// Kill an arm's agent process at a simulated time, as a crash would (`ARM@SECONDS`, repeatable): it says nothing more, its body stays where it was, the coordinator hears its liveliness go.
    #[arg(long, value_name = "ARM@SECONDS", value_parser = parse_arm_death)]
    pub kill_arm: Vec<(u16, f64)>,
    /// Pace the simulation to the wall clock (for watching it live).
    #[arg(long)]
    pub realtime: bool,
    /// Write the report as JSON.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Write the harvest log (CSV, one row per detected apple) here, and a per-tree summary beside it (`<stem>-trees.csv`).
    #[arg(long, value_name = "FILE")]
    pub harvest_log: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Where the Rerun view goes (none: no recording).
    #[command(flatten)]
    pub view: ViewArgs,
}

/// The bank with `arms` arms laid out on its orchard and platform (columns
/// 1.1 m apart, two rows; its arm parameters, stops spaced with the new
/// width), or as it is. Shared by `sim` and `bench plan`.
pub fn with_arms(bank: BankConfig, arms: Option<usize>) -> Result<BankConfig> {
    let Some(n) = arms else { return Ok(bank) };
    ensure!((1..=64).contains(&n), "--arms {n} must be between 1 and 64");
    Ok(bank.with_generated_arms(n))
}

fn bank_for(ctx: &Context, args: &SimArgs) -> Result<BankConfig> {
    let mut bank = with_arms(ctx.bank(args.config.as_deref())?, args.arms)?;
    if let Some(v) = args.platform_speed_mps {
        ensure!(v.is_finite() && v > 0.0 && v <= 5.0, "--platform-speed-mps {v} must be in (0, 5]");
        bank.platform.speed_mps = v;
    }
    if let Some(p) = &args.policy {
        bank.coordinator.policy.clone_from(p);
    }
    Ok(bank)
}

/// Runs `vinebank sim`; the context's `--arm-config` replaces the bank's arm file.
pub fn run(ctx: &Context, args: &SimArgs) -> Result<()> {
    if let Some(d) = args.duration_s {
        ensure!(d.is_finite() && d > 0.0, "--duration-s {d} must be a positive number");
    }
    let bank = bank_for(ctx, args)?;
    let arm_ids: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
    let mut world = World::new(bank, SimOptions { seed: args.seed, duration_s: args.duration_s });
    for &(arm, at_s) in &args.kill_arm {
        ensure!(arm_ids.contains(&arm), "--kill-arm {arm}@{at_s}: the bank has no arm {arm} (its arms: {arm_ids:?})");
        world.kill_arm_at(vinebank_msg::ArmId(arm), at_s);
    }
    let expected_s = args.duration_s.unwrap_or_else(|| estimate_duration_s(&world));
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new((expected_s * 10.0) as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:30}] {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> "),
    );
    let view = open_view_for(&args.view, &world.bank, ViewClock::Sim)?;
    let mut recorder = view.map(|view| SimRecorder::new(view, &world, args.view.view_rate_hz));
    let start = Instant::now();
    let mut last_draw = 0.0;
    while !world.done() {
        match recorder.as_mut() {
            Some(r) => world.step(r),
            None => world.step(&mut NoObserver),
        }
        if world.time_s - last_draw >= 1.0 {
            last_draw = world.time_s;
            let picked = world.coordinator.apples().filter(|a| matches!(a.state, vinebank_coordinator::AppleState::Picked { .. })).count();
            bar.set_position((world.time_s * 10.0) as u64);
            bar.set_message(format!(
                "sim {:>7.1} s  picked {:>4}  x{:>6.0}",
                world.time_s,
                picked,
                world.time_s / start.elapsed().as_secs_f64().max(1e-9)
            ));
            if args.realtime {
                let ahead = Duration::from_secs_f64(world.time_s).saturating_sub(start.elapsed());
                std::thread::sleep(ahead);
            }
        }
    }
    bar.finish_and_clear();
    let report = world.report(start.elapsed().as_secs_f64());
    // The run is done: its report goes out even if the view failed.
    let view = recorder.map(|r| r.finish(&world));
    print_summary(&report);
    for (reason, n) in world.miss_reasons() {
        println!("  {n:>6}  {reason}");
    }
    if let Some(path) = &args.report {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &args.harvest_log {
        let trees = harvest_log::write(path, &harvest_log::rows_of(&world.coordinator, &world.bank), &world.bank)?;
        println!("  harvest log           {} (per tree: {})", path.display(), trees.display());
    }
    if let Some(v) = view {
        print_view_summary(&args.view, &v.context("recording the view")?, report.sim_duration_s);
    }
    Ok(())
}

/// `ARM@SECONDS`: an arm id and a simulated time at or after 0.
fn parse_arm_death(text: &str) -> Result<(u16, f64), String> {
    let (arm, at) = text.split_once('@').ok_or_else(|| format!("{text:?}: expected ARM@SECONDS, e.g. 2@90"))?;
    let arm: u16 = arm.trim().parse().map_err(|e| format!("{text:?}: arm {arm:?}: {e}"))?;
    let at_s: f64 = at.trim().parse().map_err(|e| format!("{text:?}: time {at:?}: {e}"))?;
    if !(at_s.is_finite() && at_s >= 0.0) {
        return Err(format!("{text:?}: the time must be a number of seconds at or after 0"));
    }
    Ok((arm, at_s))
}

/// Simulated time the platform needs to pass the row (for the progress bar).
fn estimate_duration_s(world: &World) -> f64 {
    let p = world.platform().params();
    let distance = p.end_x_m - p.start_x_m;
    let drive = distance / p.speed_mps;
    let stops = match p.mode {
        vinebank_scene::PlatformMode::Continuous => 0.0,
        vinebank_scene::PlatformMode::StopAndGo => (distance / p.stop_spacing_m).ceil() * p.dwell_s,
    };
    drive + stops
}

fn print_summary(r: &Report) {
    println!("vinebank sim: {} ({} arms), seed {}, policy {}", r.bank, r.arms, r.seed, r.policy);
    println!("  simulated {:.1} s in {:.2} s wall ({:.0}x real time)", r.sim_duration_s, r.wall_time_s, r.sim_speed_x);
    println!("  apples in the scene   {:>6}", r.apples_total);
    println!("  reachable             {:>6}   (some arm can hold it somewhere on the path)", r.apples_reachable);
    println!("  detected              {:>6}", r.apples_detected);
    println!("  pickable              {:>6}   (reachable, graspable, detected)", r.apples_pickable);
    println!(
        "  picked                {:>6}   ({:.1} % of reachable, {:.1} % of pickable)",
        r.apples_picked,
        100.0 * r.picked_share_of_reachable,
        100.0 * r.picked_share_of_pickable
    );
    println!(
        "  upper bound           {:>6}   (pickable apples; {} of them picked, gap to bound {:.1} %)",
        r.upper_bound_apples,
        r.apples_picked_pickable,
        100.0 * r.gap_to_bound
    );
    println!(
        "  last pick at          {:>8.1} s (time bound {:.1} s for what was picked, gap {:.1} %)",
        r.last_pick_s,
        r.least_time_s,
        100.0 * r.gap_to_time_bound
    );
    println!("  missed                {:>6}", r.apples_missed);
    println!("  failed                {:>6}", r.apples_failed);
    println!("  unreachable           {:>6}   (detected, no arm can hold it)", r.apples_unreachable);
    println!("  never reached         {:>6}   (reach window passed with no arm free)", r.apples_never_reached);
    println!("  double picks          {:>6}", r.double_picks);
    if r.worst_drop_m > 0.0 || r.drops_over_limit > 0 {
        println!(
            "  drops onto the belts  {:>6}   over the largest drop or off the padding (longest fall {:.2} m)",
            r.drops_over_limit, r.worst_drop_m
        );
    }
    println!(
        "  apples per hour       {:>8.0}   (bound {:.0}: every arm always busy at its physical pick time)",
        r.apples_per_hour, r.upper_bound_apples_per_hour
    );
    println!("  mean cycle            {:>8.2} s   ({:.2}x the physical bound)", r.mean_cycle_s, r.mean_cycle_bound_ratio);
    let phases: Vec<String> =
        vinebank_msg::PHASE_NAMES.iter().map(|n| format!("{n} {:.2}", r.phase_means_s.get(*n).copied().unwrap_or(0.0))).collect();
    println!("  phases (mean s)       {}", phases.join(", "));
    println!("  grasp attempts        {:>6}", r.grasp_attempts);
    println!("  interference          {:>6}   violations (closest bodies {:.2} m apart)", r.interference_violations, r.closest_bodies_m);
    println!("  stops left early      {:>6}", r.stops_left_early);
    println!("  stay orders           {:>6}   (a stop held past its dwell while apples there would be lost)", r.stays_ordered);
    println!("  speed orders          {:>6}   (continuous: the speed planned with the picks)", r.speed_orders);
    println!("  stops added           {:>6}   (an apple's only windows lay between two stops)", r.stops_added);
    println!("  hops                  {:>6}   (short moves on that lose nothing, for arms without work)", r.hops);
    if !r.dead_arms.is_empty() || r.apples_handed_back > 0 {
        println!("  arms died             {:?}   ({} apples handed back to the others)", r.dead_arms, r.apples_handed_back);
    }
    println!("  arm   picks   utilisation   mean cycle");
    for a in &r.per_arm {
        println!("  {:>3}   {:>5}   {:>10.1} %   {:>8.2} s", a.arm, a.picks, 100.0 * a.utilisation, a.mean_cycle_s);
    }
}
