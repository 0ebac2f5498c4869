//! `vinebank bench replan`: one coordinator core, many apples in view, many
//! arms: how long a re-plan takes, and how a burst of detections enters the
//! book without holding up a tick.
//!
//! The core is driven as the coordinator process drives it, without a
//! transport: the platform stands at a stop, every arm is busy, and each
//! round one arm reports its pick (freeing it) and one new apple is detected
//! (taken in outside the timing), so the number in view stays put. Only the
//! tick that re-plans is timed. The same rounds run under `greedy` in the
//! same process as the baseline.

use anyhow::{Result, ensure};
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;
use std::time::Instant;
use vinebank_config::BankConfig;
use vinebank_coordinator::{AppleState, Coordinator};
use vinebank_msg::{AppleId, ArmId, DetectedApple, Detections, Message, PickReport, PickResult, PlatformOdometry};
use vinebank_node::timing::Samples;

/// `vinebank bench replan ...`
#[derive(Debug, Args)]
pub struct ReplanBenchArgs {
    /// Apples in view (one burst of detections, then kept at this number).
    #[arg(long, default_value_t = 500)]
    pub apples: usize,
    /// Arms (the default bank's arm, laid out in two rows like `sim --arms`).
    #[arg(long, default_value_t = 8)]
    pub arms: usize,
    /// The policy to measure (`greedy` always runs beside it as the baseline).
    #[arg(long, default_value = "best")]
    pub policy: String,
    /// Re-plans to time per policy.
    #[arg(long, default_value_t = 2000)]
    pub rounds: usize,
    /// Seed of the apples' positions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The figures as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Mixed into the seed of the apples detected during the rounds, so they
/// are not the burst's own sequence again.
const ROUNDS_SEED: u64 = 0x5eed_0f7e_9a11_u64;

/// One policy's figures.
#[derive(Debug, Clone, Serialize)]
struct PolicyRow {
    policy: String,
    replans: usize,
    replan_p50_us: f64,
    replan_p99_us: f64,
    replan_max_us: f64,
}

/// The whole result.
#[derive(Debug, Clone, Serialize)]
struct BenchReplan {
    apples: usize,
    arms: usize,
    /// Apples of the burst with a window on some arm.
    apples_reachable: usize,
    /// Handing the burst's one message to the core, ms.
    burst_handle_ms: f64,
    /// Searching every window of the burst (all ticks together), ms.
    burst_take_in_ms: f64,
    /// Ticks the burst took to enter at the simulation's per-tick budget.
    burst_ticks: usize,
    /// The longest of those ticks (heartbeat and plan, the windows apart), ms.
    burst_tick_max_ms: f64,
    /// The policy measured, then `greedy` as the same run's baseline.
    rows: Vec<PolicyRow>,
    /// `rows[0].replan_p99_us / rows[1].replan_p99_us`.
    p99_ratio_to_greedy: f64,
}

/// An apple somewhere in the canopy facing the bank (platform frame, at x = 0).
fn canopy_apple(bank: &BankConfig, rng: &mut Pcg64Mcg, id: u32) -> DetectedApple {
    let xs = bank.arms.iter().map(|a| a.mount.arm_to_platform.translation.vector.x);
    let zs = bank.arms.iter().map(|a| a.mount.arm_to_platform.translation.vector.z);
    let (x_lo, x_hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x), h.max(x)));
    let (z_lo, z_hi) = zs.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), z| (l.min(z), h.max(z)));
    let y0 = bank.arms.first().map_or(0.45, |a| a.mount.arm_to_platform.translation.vector.y);
    let x = x_lo - 0.9 + (x_hi - x_lo + 1.8) * rng.random::<f64>();
    let y = y0 + 0.35 + 0.8 * rng.random::<f64>();
    let z = (z_lo - 0.8 + (z_hi - z_lo + 1.6) * rng.random::<f64>()).max(0.2);
    DetectedApple { apple: AppleId(id), position_platform_m: [x, y, z], diameter_m: 0.08 }
}

/// A core with `bank`'s arms, all alive and busy, the platform at a long stop,
/// and `burst` in its book. Returns the burst's figures beside it.
fn loaded_core(bank: &BankConfig, policy: &str, burst: &[DetectedApple]) -> Result<(Coordinator, [f64; 3], usize)> {
    let mut b = bank.clone();
    policy.clone_into(&mut b.coordinator.policy);
    let mut core = Coordinator::for_bank(&b)?;
    for a in &b.arms {
        core.arm_alive(0.0, ArmId(a.id), true);
    }
    let odometry = PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 1.0e6 };
    core.handle(0.0, &Message::PlatformOdometry(odometry));
    let t = Instant::now();
    core.handle(0.0, &Message::Detections(Detections { time_s: 0.0, platform_x_m: 0.0, apples: burst.to_vec() }));
    let handle_ms = t.elapsed().as_secs_f64() * 1e3;
    // As the simulation does it: a batch of windows, then a tick, each timed on its own.
    let (mut take_in_ms, mut tick_max_ms, mut ticks) = (0.0, 0.0_f64, 0);
    let mut now = 0.0;
    while core.pending_detections() > 0 {
        now += b.coordinator.period_s;
        let t = Instant::now();
        core.take_in_detections(vinebank_coordinator::tuning::DETECTIONS_PER_TICK);
        take_in_ms += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        core.tick(now);
        tick_max_ms = tick_max_ms.max(t.elapsed().as_secs_f64() * 1e3);
        ticks += 1;
        core.drain_outbox().for_each(drop);
    }
    Ok((core, [handle_ms, take_in_ms, tick_max_ms], ticks))
}

/// Frees one busy arm per round and times the re-plan that follows.
fn replan_rounds(bank: &BankConfig, policy: &str, burst: &[DetectedApple], rounds: usize, seed: u64) -> Result<(PolicyRow, Coordinator)> {
    let (mut core, _, _) = loaded_core(bank, policy, burst)?;
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ ROUNDS_SEED);
    let first_new_id = u32::try_from(burst.len()).unwrap_or(u32::MAX - 1_000_000) + 1;
    let mut now = 100.0;
    let mut samples = Samples::new(rounds);
    // Fill every arm first.
    core.tick(now);
    core.drain_outbox().for_each(drop);
    for (round, id) in (0..rounds).zip(first_new_id..) {
        now += 0.01;
        let busy: Vec<(ArmId, AppleId)> = core.arms().filter_map(|s| Some((s.reach.arm, s.work.apple?))).collect();
        if let Some(&(arm, apple)) = busy.get(round % busy.len().max(1)) {
            let report = PickReport {
                arm,
                apple,
                result: PickResult::Picked,
                time_s: now,
                cycle_s: 7.0,
                grasp_at_arm_m: None,
                phases_s: [1.0; 6],
                grasp_attempts: 1,
                bound_s: 6.0,
            };
            core.handle(now, &Message::PickReport(report));
        }
        let apple = canopy_apple(bank, &mut rng, id);
        core.handle(now, &Message::Detections(Detections { time_s: now, platform_x_m: 0.0, apples: vec![apple] }));
        core.take_in_detections(usize::MAX);
        let before = core.stats().replans;
        let t = Instant::now();
        core.tick(now);
        let us = t.elapsed().as_secs_f64() * 1e6;
        if core.stats().replans > before {
            samples.push(us);
        }
        core.drain_outbox().for_each(drop);
    }
    let row = PolicyRow {
        policy: core.policy_name().to_owned(),
        replans: samples.window().len(),
        replan_p50_us: samples.quantile(0.5),
        replan_p99_us: samples.quantile(0.99),
        replan_max_us: samples.max(),
    };
    Ok((row, core))
}

/// Runs the benchmark and prints its table (or JSON).
pub fn run(args: &ReplanBenchArgs) -> Result<()> {
    ensure!(args.arms >= 1 && args.arms <= 64, "--arms {} must be 1..=64", args.arms);
    ensure!(args.apples >= 1 && args.apples <= 1_000_000, "--apples {} must be 1..=1000000", args.apples);
    ensure!(args.rounds >= 1, "--rounds must be at least 1");
    let bank = BankConfig::embedded_default().with_generated_arms(args.arms);
    let mut rng = Pcg64Mcg::seed_from_u64(args.seed);
    let burst: Vec<DetectedApple> =
        (1..=args.apples).map(|i| canopy_apple(&bank, &mut rng, u32::try_from(i).unwrap_or(u32::MAX))).collect();
    let (core, [burst_handle_ms, burst_take_in_ms, burst_tick_max_ms], burst_ticks) = loaded_core(&bank, &args.policy, &burst)?;
    let apples_reachable = core.apples().filter(|a| !matches!(a.state, AppleState::Unreachable { .. })).count();
    let mut rows = Vec::new();
    for policy in [args.policy.as_str(), "greedy"] {
        let (row, core) = replan_rounds(&bank, policy, &burst, args.rounds, args.seed)?;
        core.check_invariants().map_err(|e| anyhow::anyhow!("{policy}: the book broke an invariant: {e}"))?;
        rows.push(row);
    }
    let r = BenchReplan {
        apples: args.apples,
        arms: args.arms,
        apples_reachable,
        burst_handle_ms,
        burst_take_in_ms,
        burst_ticks,
        burst_tick_max_ms,
        p99_ratio_to_greedy: rows[0].replan_p99_us / rows[1].replan_p99_us,
        rows,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!(
        "vinebank bench replan: {} apples in view ({} reachable), {} arms, {} rounds",
        r.apples, r.apples_reachable, r.arms, args.rounds
    );
    println!(
        "burst of {} detections: handed over in {:.2} ms, windows searched in {:.1} ms over {} ticks (longest tick {:.2} ms)",
        r.apples, r.burst_handle_ms, r.burst_take_in_ms, r.burst_ticks, r.burst_tick_max_ms
    );
    println!("{:<10} {:>8} {:>12} {:>12} {:>12}", "policy", "replans", "p50 us", "p99 us", "max us");
    for row in &r.rows {
        println!(
            "{:<10} {:>8} {:>12.1} {:>12.1} {:>12.1}",
            row.policy, row.replans, row.replan_p50_us, row.replan_p99_us, row.replan_max_us
        );
    }
    println!("p99 against greedy in the same run: {:.2}x", r.p99_ratio_to_greedy);
    Ok(())
}
