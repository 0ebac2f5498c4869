//! `vinebank sim` and `vinebank bench`: the edge around `vinebank-sim`
//! (wall clock, progress bar, files).

use crate::cli::{BenchArgs, SimArgs, ViewArgs};
use anyhow::{Context, Result, bail, ensure};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_sim::{NoObserver, Report, SimOptions, World};
use vinebank_view::{BankView, SimRecorder, ViewClock, ViewSink, ViewStats};

fn bank_for(args: &SimArgs, arm_config: Option<&Path>) -> Result<BankConfig> {
    if args.config.is_some() && args.arms.is_some() {
        bail!("--arms lays arms out on the default frame; it cannot be combined with --config");
    }
    let mut bank = crate::deploy_cmd::load_bank(args.config.as_deref(), arm_config)?;
    if let Some(n) = args.arms {
        ensure!((1..=64).contains(&n), "--arms {n} must be between 1 and 64");
        bank = bank.with_generated_arms(n);
    }
    if let Some(v) = args.platform_speed_mps {
        ensure!(v.is_finite() && v > 0.0 && v <= 5.0, "--platform-speed-mps {v} must be in (0, 5]");
        bank.platform.speed_mps = v;
    }
    if let Some(p) = &args.policy {
        bank.coordinator.policy.clone_from(p);
    }
    Ok(bank)
}

/// Runs `vinebank sim`; `arm_config` replaces the bank's arm file.
pub fn sim(args: &SimArgs, arm_config: Option<&Path>) -> Result<()> {
    if let Some(d) = args.duration_s {
        ensure!(d.is_finite() && d > 0.0, "--duration-s {d} must be a positive number");
    }
    let bank = bank_for(args, arm_config)?;
    let mut world = World::new(bank, SimOptions { seed: args.seed, duration_s: args.duration_s });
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
        let trees = crate::harvest_log::write(path, &crate::harvest_log::rows_of(&world.coordinator, &world.bank), &world.bank)?;
        println!("  harvest log           {} (per tree: {})", path.display(), trees.display());
    }
    if let Some(v) = view {
        print_view_summary(&args.view, &v.context("recording the view")?, report.sim_duration_s);
    }
    Ok(())
}

/// Opens the Rerun view the arguments ask for (none without --rrd, --spawn or --connect).
pub fn open_view_for(view: &ViewArgs, bank: &BankConfig, clock: ViewClock) -> Result<Option<BankView>> {
    ensure!(
        view.view_rate_hz.is_finite() && view.view_rate_hz > 0.0 && view.view_rate_hz <= 1000.0,
        "--view-rate-hz {} must be in (0, 1000]",
        view.view_rate_hz
    );
    let sink = if let Some(path) = &view.rrd {
        ViewSink::File(path.clone())
    } else if let Some(url) = &view.connect {
        ViewSink::Connect(url.clone())
    } else if view.spawn {
        ViewSink::Spawn
    } else {
        return Ok(None);
    };
    Ok(Some(BankView::open(&sink, bank, clock)?))
}

/// Prints where the recording went and how big it is.
pub fn print_view_summary(view: &ViewArgs, v: &ViewStats, covered_s: f64) {
    println!("{}", view_summary(view, v, covered_s));
}

/// Where the recording went and how big it is, as one line.
pub fn view_summary(view: &ViewArgs, v: &ViewStats, covered_s: f64) -> String {
    let what = format!("{} frames, {} bodies, {} apple updates, {} events", v.frames, v.bodies, v.apple_updates, v.events);
    match &view.rrd {
        Some(path) => {
            let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            let per_min = if covered_s > 0.0 { bytes as f64 / (covered_s / 60.0) } else { 0.0 };
            format!(
                "  recording             {} ({:.1} MB, {:.2} MB per minute covered; {what}); view it with `rerun {}`",
                path.display(),
                bytes as f64 / 1e6,
                per_min / 1e6,
                path.display()
            )
        }
        None => format!("  view                  streamed to the viewer ({what})"),
    }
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
    println!("  missed                {:>6}", r.apples_missed);
    println!("  failed                {:>6}", r.apples_failed);
    println!("  unreachable           {:>6}   (detected, no arm can hold it)", r.apples_unreachable);
    println!("  never reached         {:>6}   (reach window passed with no arm free)", r.apples_never_reached);
    println!("  double picks          {:>6}", r.double_picks);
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
    println!("  stops added           {:>6}   (an apple's only windows lay between two stops)", r.stops_added);
    println!("  arm   picks   utilisation   mean cycle");
    for a in &r.per_arm {
        println!("  {:>3}   {:>5}   {:>10.1} %   {:>8.2} s", a.arm, a.picks, 100.0 * a.utilisation, a.mean_cycle_s);
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `vinebank bench`: simulation speed for each arm count, against a
/// baseline measured in the same run (the same number of arms' plants and
/// controllers stepped with no coordinator, scene or transport).
pub fn bench(args: &BenchArgs) -> Result<()> {
    if let Some(s) = args.sim_s {
        ensure!(s.is_finite() && s > 0.0, "--sim-s {s} must be positive");
    }
    ensure!(args.repeats >= 1, "--repeats must be at least 1");
    if let Some(hz) = args.view {
        return bench_view(args, hz);
    }
    println!("{:>5}  {:>14}  {:>16}  {:>9}  {:>12}", "arms", "sim speed (x)", "baseline (x)", "ratio", "us / arm-step");
    for &n in &args.arms {
        ensure!((1..=64).contains(&n), "--arms {n} must be between 1 and 64");
        let bank = BankConfig::embedded_default().with_generated_arms(n);
        let mut speeds = Vec::new();
        let mut base = Vec::new();
        for rep in 0..args.repeats {
            let mut world = World::new(bank.clone(), SimOptions { seed: 1 + rep as u64, duration_s: args.sim_s });
            let t = Instant::now();
            world.run(&mut NoObserver);
            speeds.push(world.time_s / t.elapsed().as_secs_f64());
            // The baseline steps as long as the run did, capped to keep the command short.
            base.push(baseline_speed(&bank, world.time_s.min(300.0)));
        }
        let (s, b) = (median(speeds), median(base));
        let per_arm_step_us = 1e6 / (s * 1000.0 * n as f64);
        println!("{n:>5}  {s:>14.0}  {b:>16.0}  {:>9.2}  {per_arm_step_us:>12.3}", s / b);
    }
    Ok(())
}

/// `vinebank bench --view`: each run twice, interleaved, without and with
/// a recording to a temporary file; speeds, their ratio and the file size.
fn bench_view(args: &BenchArgs, hz: f64) -> Result<()> {
    ensure!(hz.is_finite() && hz > 0.0 && hz <= 1000.0, "--view {hz} must be in (0, 1000] Hz");
    let dir = std::env::temp_dir().join(format!("vinebank-bench-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot make {}", dir.display()))?;
    println!("{:>5}  {:>16}  {:>18}  {:>9}  {:>14}  {:>10}", "arms", "no view (x)", "recording (x)", "ratio", "MB / sim min", "frames");
    for &n in &args.arms {
        ensure!((1..=64).contains(&n), "--arms {n} must be between 1 and 64");
        let bank = BankConfig::embedded_default().with_generated_arms(n);
        let (mut plain, mut viewed, mut sizes, mut frames) = (Vec::new(), Vec::new(), Vec::new(), 0);
        for rep in 0..args.repeats {
            let opts = SimOptions { seed: 1 + rep as u64, duration_s: args.sim_s };
            let mut world = World::new(bank.clone(), opts);
            let t = Instant::now();
            world.run(&mut NoObserver);
            plain.push(world.time_s / t.elapsed().as_secs_f64());

            let path = dir.join(format!("bench-{n}-{rep}.rrd"));
            let mut world = World::new(bank.clone(), opts);
            let t = Instant::now();
            let view = BankView::open(&ViewSink::File(path.clone()), &world.bank, ViewClock::Sim)?;
            let mut rec = SimRecorder::new(view, &world, hz);
            while !world.done() {
                world.step(&mut rec);
            }
            let stats = rec.finish(&world)?;
            viewed.push(world.time_s / t.elapsed().as_secs_f64());
            frames = stats.frames;
            let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            sizes.push(bytes as f64 / 1e6 / (world.time_s / 60.0));
            let _ = std::fs::remove_file(&path);
        }
        let (p, v) = (median(plain), median(viewed));
        println!("{n:>5}  {p:>16.0}  {v:>18.0}  {:>9.2}  {:>14.2}  {frames:>10}", v / p, median(sizes));
    }
    let _ = std::fs::remove_dir(&dir);
    Ok(())
}

fn baseline_speed(bank: &BankConfig, sim_s: f64) -> f64 {
    use vinebank_lab::ArmRig;
    use vinebank_model::ArmPose;
    let mut rigs: Vec<ArmRig> = bank.arms.iter().map(|a| ArmRig::new(&a.config, 1)).collect();
    let target = ArmPose { length_m: 0.9, pitch_deg: 25.0, rotation_deg: 60.0 };
    let steps = (sim_s * 1000.0) as usize;
    let t = Instant::now();
    for _ in 0..steps {
        for rig in &mut rigs {
            if rig.sequencer.phase() == vinebank_control::PickPhase::Idle {
                let _ = rig.start_pick(target);
            }
            rig.step_pick();
        }
    }
    sim_s / t.elapsed().as_secs_f64()
}
