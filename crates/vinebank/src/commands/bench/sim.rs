//! `vinebank bench sim` (and a bare `vinebank bench`): simulation speed for
//! each arm count against the bare arm baseline measured in the same run.

use anyhow::{Context as _, Result, ensure};
use clap::Args;
use std::time::Instant;
use vinebank_config::BankConfig;
use vinebank_sim::{NoObserver, SimOptions, World};
use vinebank_view::{BankView, SimRecorder, ViewClock, ViewSink};

/// `vinebank bench [sim] ...`
#[derive(Debug, Args)]
pub struct SimBenchArgs {
    /// Arm counts to run.
    #[arg(long, value_delimiter = ',', default_values_t = [4usize, 8, 16])]
    pub arms: Vec<usize>,
    /// Simulated seconds per run (default: the whole row, as `vinebank sim` runs it).
    #[arg(long)]
    pub sim_s: Option<f64>,
    /// Runs per arm count (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Also run each with a Rerun recording to a temporary file (at this
    /// display rate, Hz) and report its speed and size against the same run without.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "30")]
    pub view: Option<f64>,
}

/// The median of `v` (0 when empty).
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

/// Runs `vinebank bench` (or `bench sim`): simulation speed for each arm count, against a
/// baseline measured in the same run (the same number of arms' plants and
/// controllers stepped with no coordinator, scene or transport).
pub fn run(args: &SimBenchArgs) -> Result<()> {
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
fn bench_view(args: &SimBenchArgs, hz: f64) -> Result<()> {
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
