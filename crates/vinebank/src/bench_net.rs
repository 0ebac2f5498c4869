//! `vinebank bench-net`: the deployment's figures, measured in one run on
//! this machine over Zenoh on loopback (a router of our own on a free port).
//!
//! * control-loop timing: a whole bank (scene, coordinator, N agents, each
//!   on its own Zenoh session) in this process; period jitter of every
//!   agent's 1 kHz loop, merged;
//! * state latency agent -> coordinator through the transport against raw
//!   Zenoh put/subscribe of the same bytes;
//! * coordinator capacity: N synthetic arms publishing state at 50 Hz (and
//!   reporting picks) against one coordinator; its re-plan latency.

use crate::cli::BenchNetArgs;
use anyhow::{Result, anyhow};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{AppleId, ArmId, ArmPhase, ArmStatus, Message, PickReport, PickResult, TopicFilter, TopicKind, decode, encode};
use vinebank_node::timing::{Histogram, Samples};
use vinebank_node::{StopFlag, run_agent, run_coordinator, run_scene};
use vinebank_transport::{Peer, Received, Transport};
use vinebank_zenoh::{Role, Router, ZenohTransport, free_port, loopback_section, zenoh_config};

/// Runs the parts asked for and prints their tables.
pub fn bench_net(args: &BenchNetArgs) -> Result<()> {
    let wants = |p: &str| args.only.iter().any(|o| o == p);
    if wants("loop") {
        println!("control-loop timing at 1 kHz (whole bank in one process over Zenoh; jitter = |period - 1 ms|):");
        println!(
            "{:>6} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "agents", "scheduling", "periods", "p50 us", "p99 us", "max us", "overruns"
        );
        let bare = bare_loop(args.loop_s);
        println!(
            "{:>6} {:>10} {:>10} {:>10.0} {:>10.0} {:>10.0} {:>10}  <- baseline: a bare thread sleeping to the same schedule",
            0,
            "normal",
            bare.count(),
            bare.quantile(0.5),
            bare.quantile(0.99),
            bare.max(),
            "-"
        );
        for &n in &args.loop_arms {
            for realtime in [false, true] {
                let (h, overruns) = loop_timing(n, args.loop_s, realtime)?;
                let sched = if realtime { "real-time" } else { "normal" };
                println!(
                    "{n:>6} {sched:>10} {:>10} {:>10.0} {:>10.0} {:>10.0} {overruns:>10}",
                    h.count(),
                    h.quantile(0.5),
                    h.quantile(0.99),
                    h.max()
                );
            }
        }
    }
    if wants("latency") {
        let c = vinebank_zenoh::bench::state_latency(args.latency_samples, Duration::from_micros(500))?;
        println!("state latency agent -> coordinator, one way, same bytes ({} samples each, interleaved):", c.transport.samples);
        println!("{:>24} {:>10} {:>10} {:>10}", "path", "p50 us", "p99 us", "max us");
        for (name, s) in [("vinebank transport", c.transport), ("raw zenoh put/sub", c.raw), ("raw, same encoding tag", c.raw_tagged)] {
            println!("{name:>24} {:>10.1} {:>10.1} {:>10.1}", s.p50_us, s.p99_us, s.max_us);
        }
        println!("ratio (median, transport / raw): {:.2} (target 1.1 or less)", c.ratio_p50());
        println!("ratio (median, transport / raw with the same encoding tag): {:.2}", c.ratio_tagged_p50());
    }
    if wants("coordinator") {
        println!("coordinator capacity: N arms at 50 Hz state, one coordinator, {} s each:", args.coordinator_s);
        println!("{:>6} {:>12} {:>9} {:>10} {:>10} {:>10} {:>8}", "arms", "states/s", "replans", "p50 us", "p99 us", "max us", "<10 ms");
        for &n in &args.coordinator_arms {
            let r = coordinator_capacity(n, args.coordinator_s)?;
            println!(
                "{n:>6} {:>12.0} {:>9} {:>10.0} {:>10.0} {:>10.0} {:>8}",
                r.states_per_s,
                r.replans.count(),
                r.replans.quantile(0.5),
                r.replans.quantile(0.99),
                r.replans.max(),
                if r.replans.quantile(0.99) < 10_000.0 { "yes" } else { "no" }
            );
        }
    }
    Ok(())
}

/// A bank of `n` generated arms meeting at a router on `router_port`, with
/// a row long enough for all of them.
fn local_bank(n: usize, router_port: u16, tag: &str) -> BankConfig {
    let mut bank = BankConfig::embedded_default().with_generated_arms(n);
    bank.name = format!("bench-{tag}-{}-{n}", std::process::id());
    bank.zenoh = loopback_section(router_port);
    let platform_len = bank.arms.iter().map(|a| a.mount.arm_to_platform.translation.vector.x).fold(0.0_f64, |m, x| m.max(x.abs())) * 2.0;
    bank.orchard.row_length_m = bank.orchard.row_length_m.max(platform_len + 2.0);
    bank
}

fn open(bank: &BankConfig) -> Result<ZenohTransport> {
    Ok(ZenohTransport::open(zenoh_config(&bank.zenoh, Role::AsConfigured)?, &bank.name)?)
}

/// The machine's own timer jitter: a thread doing nothing but sleeping to
/// an absolute 1 kHz schedule, as the control loop does.
fn bare_loop(seconds: f64) -> Histogram {
    let period = Duration::from_millis(1);
    let mut stats = vinebank_node::timing::PeriodStats::new(0.001);
    let start = Instant::now();
    let mut k = 0u32;
    while start.elapsed().as_secs_f64() < seconds {
        k += 1;
        let deadline = start + period * k;
        if let Some(left) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
        stats.tick(Instant::now());
    }
    stats.jitter().clone()
}

fn loop_timing(n: usize, seconds: f64, realtime: bool) -> Result<(Histogram, u64)> {
    let port = free_port()?;
    let mut bank = local_bank(n, port, "loop");
    bank.deploy.realtime_control = realtime;
    let _router = Router::start(&bank.zenoh)?;
    let stop = StopFlag::new();
    let coordinator = {
        let (t, b, s) = (open(&bank)?, bank.clone(), stop.clone());
        std::thread::spawn(move || run_coordinator(t, &b, &s).map(|_| ()))
    };
    let scene = {
        let (t, b, s) = (open(&bank)?, bank.clone(), stop.clone());
        std::thread::spawn(move || run_scene(t, &b, 1, &s).map(|_| ()))
    };
    let agents: Vec<_> = bank
        .arms
        .iter()
        .map(|a| {
            let (t, b, s, id) = (open(&bank)?, bank.clone(), stop.clone(), a.id);
            Ok(std::thread::spawn(move || run_agent(t, &b, id, 1, &s)))
        })
        .collect::<Result<_>>()?;
    std::thread::sleep(Duration::from_secs_f64(seconds));
    stop.stop();
    let mut merged = Histogram::default();
    let mut overruns = 0;
    for a in agents {
        let s = a.join().map_err(|_| anyhow!("an agent thread panicked"))??;
        merged.merge(&s.jitter);
        overruns += s.timing.overruns;
    }
    coordinator.join().map_err(|_| anyhow!("the coordinator thread panicked"))??;
    scene.join().map_err(|_| anyhow!("the scene thread panicked"))??;
    Ok((merged, overruns))
}

struct Capacity {
    states_per_s: f64,
    replans: Samples,
}

/// How long a synthetic arm takes per pick, s.
const SYNTHETIC_PICK_S: f64 = 3.0;

fn coordinator_capacity(n: usize, seconds: f64) -> Result<Capacity> {
    let port = free_port()?;
    let bank = local_bank(n, port, "coord");
    let _router = Router::start(&bank.zenoh)?;
    let stop = StopFlag::new();
    let coordinator = {
        let (t, b, s) = (open(&bank)?, bank.clone(), stop.clone());
        std::thread::spawn(move || run_coordinator(t, &b, &s))
    };
    let scene = {
        let (t, b, s) = (open(&bank)?, bank.clone(), stop.clone());
        std::thread::spawn(move || run_scene(t, &b, 1, &s).map(|_| ()))
    };
    let mut fleet = open(&bank)?;
    for a in &bank.arms {
        fleet.declare_alive(Peer::Arm(ArmId(a.id)))?;
    }
    let assignments = fleet.subscribe(TopicFilter::all(TopicKind::ArmAssignment))?;
    let mut busy: BTreeMap<ArmId, (AppleId, Instant)> = BTreeMap::new();
    let start = Instant::now();
    let mut next = start;
    let mut states = 0u64;
    let mut rx: Vec<Received> = Vec::new();
    while start.elapsed().as_secs_f64() < seconds {
        fleet.wait(next.saturating_duration_since(Instant::now()))?;
        rx.clear();
        fleet.poll(assignments, &mut rx)?;
        for r in &rx {
            if let Ok(Message::Assignment(a)) = decode(&r.payload) {
                busy.insert(a.arm, (a.apple, Instant::now()));
            }
        }
        let done: Vec<(ArmId, AppleId)> = busy
            .iter()
            .filter(|(_, (_, t))| t.elapsed().as_secs_f64() > SYNTHETIC_PICK_S)
            .map(|(arm, (apple, _))| (*arm, *apple))
            .collect();
        for (arm, apple) in done {
            busy.remove(&arm);
            let m = Message::PickReport(PickReport {
                arm,
                apple,
                result: PickResult::Picked,
                time_s: vinebank_node::wall_now_s(),
                cycle_s: SYNTHETIC_PICK_S,
                grasp_at_arm_m: None,
                phases_s: [0.0; 6],
                grasp_attempts: 1,
                bound_s: 0.0,
            });
            fleet.publish(&m.topic(), &encode(&m))?;
        }
        if Instant::now() >= next {
            next += Duration::from_millis(20);
            for a in &bank.arms {
                let id = ArmId(a.id);
                let apple = busy.get(&id).map(|(apple, _)| *apple);
                let m = Message::ArmStatus(ArmStatus::synthetic(
                    id,
                    vinebank_node::wall_now_s(),
                    if apple.is_some() { ArmPhase::Extend } else { ArmPhase::Idle },
                    apple,
                ));
                fleet.publish(&m.topic(), &encode(&m))?;
                states += 1;
            }
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    stop.stop();
    let summary = coordinator.join().map_err(|_| anyhow!("the coordinator thread panicked"))??;
    scene.join().map_err(|_| anyhow!("the scene thread panicked"))??;
    let mut replans = Samples::new(summary.replan_us.len().max(1));
    for v in &summary.replan_us {
        replans.push(*v);
    }
    Ok(Capacity { states_per_s: states as f64 / elapsed, replans })
}
