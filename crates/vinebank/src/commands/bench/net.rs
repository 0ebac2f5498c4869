//! `vinebank bench net`: the deployment's figures, measured in one run on
//! this machine over Zenoh on loopback (a router of our own on a free port).
//!
//! * control-loop timing: a whole bank (scene, coordinator, N agents, each
//!   on its own Zenoh session) in this process; period jitter of every
//!   agent's 1 kHz loop, merged;
//! * state latency agent -> coordinator through the transport against raw
//!   Zenoh put/subscribe of the same bytes;
//! * coordinator capacity: N synthetic arms publishing state at 50 Hz (and
//!   reporting picks) against one coordinator; its re-plan latency.
//! * full-rate frame latency over iceoryx2 against raw iceoryx2 with the
//!   same wake-up;
//! * message latency on the same-host iceoryx2 bus, over Zenoh through the
//!   router (the deployment's cross-host path), and from the bus through a
//!   gateway and the router to a remote Zenoh subscriber;
//! * the serial path: command-to-measurement round trips against the
//!   firmware emulator on a pty, beside a bare pty echo (`bench serial`);
//! * a bank's load on one host: N agents at 1 kHz with full-rate frames
//!   over iceoryx2 against the same bank over Zenoh, the process's CPU
//!   share and the loops' jitter against a bare sleeping thread.

use crate::tuning::SYNTHETIC_PICK_S;
use anyhow::{Result, anyhow};
use clap::Args;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{AppleId, ArmId, ArmPhase, ArmStatus, Message, PickReport, PickResult, TopicFilter, TopicKind, decode, encode};
use vinebank_node::timing::{Histogram, Samples};
use vinebank_node::{StopFlag, run_agent, run_coordinator, run_scene};
use vinebank_transport::{Peer, Received, Transport};
use vinebank_zenoh::{Role, Router, ZenohTransport, free_port, loopback_section, zenoh_config};

/// `vinebank bench net ...`
#[derive(Debug, Args)]
pub struct NetBenchArgs {
    /// Agent counts for the control-loop timing (each runs a whole bank in this process).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 8])]
    pub loop_arms: Vec<usize>,
    /// Seconds of control-loop timing per agent count.
    #[arg(long, default_value_t = 10.0)]
    pub loop_s: f64,
    /// State messages per path for the latency comparison.
    #[arg(long, default_value_t = 2000)]
    pub latency_samples: usize,
    /// Arm counts for the coordinator capacity run.
    #[arg(long, value_delimiter = ',', default_values_t = [8usize, 32, 128, 512])]
    pub coordinator_arms: Vec<usize>,
    /// Seconds per coordinator run.
    #[arg(long, default_value_t = 5.0)]
    pub coordinator_s: f64,
    /// Agents for the same-host load run (full-rate frames over iceoryx2 against Zenoh).
    #[arg(long, default_value_t = 8)]
    pub load_arms: usize,
    /// Only these parts: loop, latency, coordinator, frames (iceoryx2 frame latency),
    /// bus (iceoryx2 bus, Zenoh through the router, the gateway), serial (the serial path against the
    /// firmware emulator), load (a bank's CPU and jitter per transport).
    #[arg(long, value_delimiter = ',', default_values_t = ["loop".to_owned(), "latency".to_owned(), "coordinator".to_owned(), "frames".to_owned(), "bus".to_owned(), "serial".to_owned(), "load".to_owned()])]
    pub only: Vec<String>,
}

/// Runs the parts asked for and prints their tables.
pub fn run(args: &NetBenchArgs) -> Result<()> {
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
    if wants("frames") {
        let f = vinebank_iceoryx2::bench::frame_latency(args.latency_samples, Duration::from_micros(500))?;
        println!(
            "full-rate state frame latency, control thread -> reader thread, iceoryx2 ({} samples each, interleaved):",
            f.vinebank.samples
        );
        println!("{:>30} {:>10} {:>10} {:>10}", "path", "p50 us", "p99 us", "max us");
        for (name, s) in [("vinebank frame path", f.vinebank), ("raw iceoryx2 loan/send+notify", f.raw)] {
            println!("{name:>30} {:>10.1} {:>10.1} {:>10.1}", s.p50_us, s.p99_us, s.max_us);
        }
        println!("ratio (median, vinebank / raw): {:.2} (target 1.5 or less)", f.ratio_p50());
    }
    if wants("bus") {
        let b = bus_latency(args.latency_samples.min(1000))?;
        println!("message latency, one way, an ArmStatus ({} samples each):", b.iceoryx2.samples);
        println!("{:>36} {:>10} {:>10} {:>10}", "path", "p50 us", "p99 us", "max us");
        for (name, s) in [
            ("iceoryx2 bus, same host", b.iceoryx2),
            ("Zenoh client -> router -> client", b.zenoh_router),
            ("bus -> gateway -> router -> client", b.gateway),
            ("client -> router -> gateway -> bus", b.gateway_in),
        ] {
            println!("{name:>36} {:>10.1} {:>10.1} {:>10.1}", s.p50_us, s.p99_us, s.max_us);
        }
        println!(
            "ratio (median, Zenoh through the router / iceoryx2 bus): {:.1}; the gateway adds {:.0} us (median) for a remote subscriber, {:.0} us for a remote publisher",
            b.zenoh_router.p50_us / b.iceoryx2.p50_us,
            b.gateway.p50_us - b.zenoh_router.p50_us,
            b.gateway_in.p50_us - b.zenoh_router.p50_us
        );
    }
    if wants("serial") {
        super::serial::serial_timing(args.loop_s)?;
        println!();
    }
    if wants("load") {
        let n = args.load_arms;
        println!("a bank on one host: {n} agents at 1 kHz, coordinator, scene, {} s per transport:", args.loop_s);
        println!("{:>30} {:>8} {:>10} {:>10} {:>10} {:>10}", "transport", "CPU %", "periods", "p50 us", "p99 us", "max us");
        let bare = bare_loop(args.loop_s);
        println!(
            "{:>30} {:>8} {:>10} {:>10.0} {:>10.0} {:>10.0}",
            "(bare sleeping thread)",
            "-",
            bare.count(),
            bare.quantile(0.5),
            bare.quantile(0.99),
            bare.max()
        );
        for (name, local) in [("iceoryx2 (with 1 kHz frames)", true), ("Zenoh through the router", false)] {
            let r = bank_load(n, args.loop_s, local)?;
            println!(
                "{name:>30} {:>8.1} {:>10} {:>10.0} {:>10.0} {:>10.0}",
                r.cpu_percent,
                r.jitter.count(),
                r.jitter.quantile(0.5),
                r.jitter.quantile(0.99),
                r.jitter.max()
            );
        }
        println!("(CPU % of one core for the whole process: the simulated arms and the controllers are the same in both rows)");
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

/// The bus paths of one run.
struct BusLatency {
    iceoryx2: vinebank_transport::LatencyStats,
    zenoh_router: vinebank_transport::LatencyStats,
    gateway: vinebank_transport::LatencyStats,
    gateway_in: vinebank_transport::LatencyStats,
}

/// An ArmStatus stamped with its send time (s since `base`).
fn stamped(base: Instant, seq: u32) -> Vec<u8> {
    encode(&Message::ArmStatus(ArmStatus {
        picks: seq,
        ..ArmStatus::synthetic(ArmId(1), base.elapsed().as_secs_f64(), ArmPhase::Extend, Some(AppleId(seq)))
    }))
}

/// One way latency from `publisher` (this thread) to `subscriber` (a
/// thread of its own that blocks in `wait`), `samples` ArmStatus messages
/// 500 us apart, after a warm-up that waits until the path carries.
fn path_latency<P: Transport, S: Transport + Send + 'static>(
    mut publisher: P,
    mut subscriber: S,
    samples: usize,
) -> Result<vinebank_transport::LatencyStats> {
    let base = Instant::now();
    let sub = subscriber.subscribe(TopicFilter::all(TopicKind::ArmState))?;
    let (tx, rx) = std::sync::mpsc::channel::<f64>();
    let stop = StopFlag::new();
    let s = stop.clone();
    let reader = std::thread::spawn(move || {
        let mut got = Vec::new();
        while !s.is_set() {
            if subscriber.wait(Duration::from_millis(50)).unwrap_or(false) {
                got.clear();
                let _ = subscriber.poll(sub, &mut got);
                for r in &got {
                    if let Ok(Message::ArmStatus(st)) = decode(&r.payload) {
                        let _ = tx.send(base.elapsed().as_secs_f64() - st.time_s);
                    }
                }
            }
        }
    });
    let topic = vinebank_msg::Topic::arm(TopicKind::ArmState, ArmId(1));
    let warm = Instant::now() + Duration::from_secs(20);
    loop {
        publisher.publish(&topic, &stamped(base, 0))?;
        if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
            break;
        }
        if Instant::now() > warm {
            stop.stop();
            return Err(anyhow!("the bench path carried nothing within 20 s"));
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    let mut us = Vec::with_capacity(samples);
    for i in 0..samples {
        while rx.try_recv().is_ok() {}
        publisher.publish(&topic, &stamped(base, u32::try_from(i).unwrap_or(u32::MAX)))?;
        if let Ok(s) = rx.recv_timeout(Duration::from_secs(2)) {
            us.push(s * 1e6);
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    stop.stop();
    let _ = reader.join();
    Ok(vinebank_transport::LatencyStats::from_us(us))
}

fn bench_bus(tag: &str) -> vinebank_iceoryx2::BusSettings {
    vinebank_iceoryx2::BusSettings::new(&format!("bench-{tag}")).with_prefix(&format!("vbb{}{tag}_", std::process::id()))
}

fn bus_latency(samples: usize) -> Result<BusLatency> {
    let settings = bench_bus("bus");
    let iceoryx2 =
        path_latency(vinebank_iceoryx2::IpcTransport::open(&settings)?, vinebank_iceoryx2::IpcTransport::open(&settings)?, samples)?;
    let _ = vinebank_iceoryx2::remove_prefix_files(&settings.prefix);

    let port = free_port()?;
    let bank = local_bank(1, port, "bus");
    let _router = Router::start(&bank.zenoh)?;
    let zenoh_router = path_latency(open(&bank)?, open(&bank)?, samples)?;

    // The agent on the bus; a gateway joins the bus to the router; the
    // subscriber is a Zenoh client on "another host".
    let mut settings = bench_bus("gw");
    settings.bank.clone_from(&bank.name);
    let stop = StopFlag::new();
    let gateway = {
        let (mut local, mut remote, s) = (vinebank_iceoryx2::IpcTransport::open(&settings)?, open(&bank)?, stop.clone());
        let waker = local.waker().ok_or_else(|| anyhow!("the iceoryx2 bus has a waker"))?;
        remote.on_arrival(waker);
        std::thread::spawn(move || vinebank_node::run_gateway(local, remote, &s, vinebank_node::tuning::GATEWAY_IDLE, None, &|_| {}))
    };
    let gateway_path = path_latency(vinebank_iceoryx2::IpcTransport::open(&settings)?, open(&bank)?, samples);
    let gateway_in = path_latency(open(&bank)?, vinebank_iceoryx2::IpcTransport::open(&settings)?, samples);
    stop.stop();
    gateway.join().map_err(|_| anyhow!("the gateway thread panicked"))??;
    let _ = vinebank_iceoryx2::remove_prefix_files(&settings.prefix);
    Ok(BusLatency { iceoryx2, zenoh_router, gateway: gateway_path?, gateway_in: gateway_in? })
}

struct BankLoad {
    cpu_percent: f64,
    jitter: Histogram,
}

/// This process's CPU time so far, s (user + system, from /proc).
fn process_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit_once(')').map(|(_, r)| r.split_whitespace().collect()).unwrap_or_default();
    // utime and stime are fields 14 and 15 of the line; 12 and 13 after the comm.
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Runs a whole bank of `n` agents in this process for `seconds`, every
/// participant on its own endpoint of the chosen transport.
fn bank_load(n: usize, seconds: f64, iceoryx2: bool) -> Result<BankLoad> {
    let port = free_port()?;
    let mut bank = local_bank(n, port, if iceoryx2 { "load-iox" } else { "load-zenoh" });
    bank.deploy.realtime_control = false;
    let _router = Router::start(&bank.zenoh)?;
    let mut settings = bench_bus(if iceoryx2 { "loadiox" } else { "loadz" });
    settings.bank.clone_from(&bank.name);
    let stop = StopFlag::new();
    let mut others: Vec<std::thread::JoinHandle<Result<()>>> = Vec::new();
    let mut agents: Vec<std::thread::JoinHandle<Result<vinebank_node::AgentSummary, vinebank_node::NodeError>>> = Vec::new();
    macro_rules! start {
        ($open:expr) => {{
            let (t, b, s) = ($open, bank.clone(), stop.clone());
            others.push(std::thread::spawn(move || run_coordinator(t, &b, &s).map(|_| ()).map_err(Into::into)));
            let (t, b, s) = ($open, bank.clone(), stop.clone());
            others.push(std::thread::spawn(move || run_scene(t, &b, 1, &s).map(|_| ()).map_err(Into::into)));
            for a in &bank.arms {
                let (t, b, s, id) = ($open, bank.clone(), stop.clone(), a.id);
                agents.push(std::thread::spawn(move || run_agent(t, &b, id, 1, &s)));
            }
        }};
    }
    if iceoryx2 {
        start!(vinebank_iceoryx2::IpcTransport::open(&settings)?);
    } else {
        start!(open(&bank)?);
    }
    // Let every participant settle, then measure the CPU over the window.
    std::thread::sleep(Duration::from_secs(1));
    let cpu0 = process_cpu_s();
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let cpu_percent = (process_cpu_s() - cpu0) / t0.elapsed().as_secs_f64() * 100.0;
    stop.stop();
    let mut jitter = Histogram::default();
    for a in agents {
        let s = a.join().map_err(|_| anyhow!("an agent thread panicked"))??;
        jitter.merge(&s.jitter);
    }
    for o in others {
        o.join().map_err(|_| anyhow!("a thread panicked"))??;
    }
    let _ = vinebank_iceoryx2::remove_prefix_files(&settings.prefix);
    Ok(BankLoad { cpu_percent, jitter })
}
