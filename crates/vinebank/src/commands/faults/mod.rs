//! `vinebank faults`: faults injected into a bank of processes (SIGKILL of
//! an agent, a coordinator killed and restarted, SIGSTOP/SIGCONT of an
//! agent or of the coordinator, one of two routers killed, on loopback;
//! as root, an agent on a network
//! namespace of its own cut off for 5 s, and every agent behind a lossy,
//! slow link), N trials per scenario at random moments, each trial a whole
//! harvest, against a fault-free harvest of the same seed; prints the
//! fault table.

use crate::shared::Context;
use crate::tuning::STOP_FOR;
use anyhow::{Context as _, Result, bail};
use clap::Args;
use nix::sys::signal::Signal;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vinebank_msg::{AppleStateKind, ArmId, ArmPhase, CoordinatorStatusReport};
use vinebank_testbed::{Hosts, LinkDelay};

mod bank;
mod presses;
mod router;
use bank::Bank;
use presses::{percentile, presses, write_private};

/// A fault the command injects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenario {
    /// SIGKILL of an agent in the middle of a pick (it stays down).
    KillAgent,
    /// SIGKILL of the coordinator at a random moment, started again at once.
    RestartCoordinator,
    /// SIGSTOP of an agent in the middle of a pick for 5 s, then SIGCONT.
    StopAgent,
    /// SIGSTOP of the coordinator for 5 s, then SIGCONT.
    StopCoordinator,
    /// Two routers, the second linked to the first, every process a Zenoh
    /// client of both: the first router SIGKILLed at a random moment (it
    /// stays down).
    RouterFailover,
    /// An agent on a host (network namespace) of its own, its link cut for
    /// 5 s in the middle of a pick, then healed (root only).
    PartitionAgent,
    /// An agent on a host of its own whose every outgoing packet is dropped
    /// for 5 s in the middle of a pick (it still hears the bank), then
    /// let through again (root and nftables only).
    OneWayLoss,
    /// The bank's router SIGSTOPped for 5 s, then SIGCONT, with an agent on
    /// a host of its own that only the router joins to the coordinator
    /// (root only).
    FrozenRouter,
    /// Every agent on a host of its own behind a link with 10 % packet loss
    /// each way and 50 +- 20 ms delay each way, for the whole harvest (root
    /// and nftables only).
    LossyLink,
    /// The emergency stop pressed and released `--presses` times (with
    /// `vinebank estop`, as an operator does) while every agent sits behind
    /// the lossy link: how long from the press to each arm held, and until
    /// the tool has every arm's confirmation (root and nftables only).
    EstopLossyLink,
}

impl Scenario {
    /// Every scenario, in the table's order.
    pub const ALL: [Self; 10] = [
        Self::KillAgent,
        Self::RestartCoordinator,
        Self::StopAgent,
        Self::StopCoordinator,
        Self::RouterFailover,
        Self::PartitionAgent,
        Self::OneWayLoss,
        Self::FrozenRouter,
        Self::LossyLink,
        Self::EstopLossyLink,
    ];

    /// Whether it needs network namespaces (root, iproute2).
    fn needs_hosts(self) -> bool {
        matches!(self, Self::PartitionAgent | Self::OneWayLoss | Self::FrozenRouter | Self::LossyLink | Self::EstopLossyLink)
    }

    /// Where its run's processes live; `arm` is the one a partition cuts off.
    fn layout(self, arm: u16) -> Layout {
        match self {
            Self::PartitionAgent | Self::OneWayLoss | Self::FrozenRouter => Layout::ArmApart { arm },
            Self::LossyLink | Self::EstopLossyLink => Layout::ArmsBehindLink {
                loss_percent: 10,
                delay: LinkDelay { mean: Duration::from_millis(50), jitter: Duration::from_millis(20) },
            },
            Self::RouterFailover => Layout::TwoRouters,
            _ => Layout::OneHost,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::KillAgent => "kill-agent",
            Self::RestartCoordinator => "restart-coordinator",
            Self::StopAgent => "stop-agent",
            Self::StopCoordinator => "stop-coordinator",
            Self::RouterFailover => "router-failover",
            Self::PartitionAgent => "partition-agent",
            Self::OneWayLoss => "one-way-loss",
            Self::FrozenRouter => "frozen-router",
            Self::LossyLink => "lossy-link",
            Self::EstopLossyLink => "estop-lossy-link",
        }
    }

    /// What detection and recovery mean in this scenario (the table's notes).
    fn measures(self) -> &'static str {
        match self {
            Self::KillAgent => {
                "detect: coordinator sees the arm gone; recover: its apple taken back from the dead arm (back to the others, or final)"
            }
            Self::RestartCoordinator => "detect: the new coordinator answers; recover: it has work out (adopted or assigned)",
            Self::StopAgent => "detect: coordinator calls the arm silent; recover: after SIGCONT, the arm heard again",
            Self::StopCoordinator => "detect: an agent's coordinator watchdog trips; recover: after SIGCONT, no watchdog tripped",
            Self::RouterFailover => {
                "detect: the coordinator and every agent answer again (through the second router); \
                 recover: the coordinator then hears every arm alive and unexcluded (every process on Zenoh; throughput against a fault-free run so)"
            }
            Self::PartitionAgent => {
                "detect: coordinator sees the cut-off arm gone or silent (lease 600 ms); recover: after the heal, the arm heard again"
            }
            Self::OneWayLoss => {
                "detect: coordinator sees the muted arm gone or silent (lease 600 ms); recover: after its packets pass again, the arm heard again"
            }
            Self::FrozenRouter => {
                "detect: coordinator records the arm apart gone (lease 600 ms; read after the thaw: the status goes through the router); \
                 recover: after SIGCONT, the arm heard alive again"
            }
            Self::LossyLink => "the whole harvest over the lossy link (lease 10 s); no single fault to detect",
            Self::EstopLossyLink => {
                "per press, behind the lossy link: detect = published -> held at each arm (its control period, one way); \
                 recover = published -> every arm's heartbeat confirms it (vinebank estop's round trip); trials = presses"
            }
        }
    }
}

/// One row of the fault table (`--json` prints a list of these).
#[derive(Debug, Clone, serde::Serialize)]
pub struct FaultRow {
    /// The scenario's name.
    pub scenario: String,
    /// Trials run.
    pub trials: usize,
    /// Fault to detection, median, ms (null in JSON for the lossy link: no single fault to time).
    pub detect_p50_ms: f64,
    /// Fault to detection, 99th percentile, ms.
    pub detect_p99_ms: f64,
    /// Fault to detection, largest, ms.
    pub detect_max_ms: f64,
    /// Recovery time (see the scenario's notes), median, ms.
    pub recover_p50_ms: f64,
    /// Recovery time, 99th percentile, ms.
    pub recover_p99_ms: f64,
    /// Recovery time, largest, ms.
    pub recover_max_ms: f64,
    /// Apples not final when the harvest ended (or timed out), all trials.
    pub apples_lost: usize,
    /// Apples that reached the catcher more than once, all trials.
    pub double_picks: usize,
    /// Picked apples per hour against the fault-free run, median over trials.
    pub throughput_ratio: f64,
}

/// What one harvest gave.
#[derive(Debug, Clone, Default)]
struct Harvest {
    /// The coordinator's book at the end: apples by state.
    states: BTreeMap<AppleStateKind, usize>,
    picked: usize,
    lost: usize,
    double_picks: usize,
    apples_per_h: f64,
    /// Why apples failed, with how many each reason took.
    failures: BTreeMap<String, usize>,
}

/// One faulty trial.
#[derive(Debug, Clone)]
struct Trial {
    detect_ms: f64,
    recover_ms: f64,
    harvest: Harvest,
}

/// Where a run's processes live.
#[derive(Debug, Clone, Copy)]
enum Layout {
    /// Every process on this host, on loopback.
    OneHost,
    /// Arm `arm`'s agent (and a gateway) on a network namespace of its
    /// own; the router also listens on its link.
    ArmApart { arm: u16 },
    /// Every agent (and a gateway) on a network namespace whose link goes
    /// through a delaying relay and drops packets.
    ArmsBehindLink { loss_percent: u32, delay: LinkDelay },
    /// Every process on this host a Zenoh client of two routers (the
    /// second, `router b`, linked to the first), no iceoryx2 bus.
    TwoRouters,
}

/// The bank `faults` runs when given none: `config/bank-3-small.toml`.
const SMALL_BANK_TOML: &str = include_str!("../../../../../config/bank-3-small.toml");

/// `vinebank faults ...`
#[derive(Debug, Args)]
pub struct FaultsArgs {
    /// Bank configuration (TOML). Default: the tests' short harvest, config/bank-3-small.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Trials per scenario (each a whole harvest, after one fault-free harvest of the same seed).
    #[arg(long, default_value_t = 3)]
    pub trials: usize,
    /// Scenarios to run (repeat the flag; default: all).
    #[arg(long, value_enum)]
    pub scenario: Vec<Scenario>,
    /// Seed of the scene and of the fault moments.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The fault comes at a random moment up to this long after the first pick, s.
    #[arg(long, default_value_t = 8.0)]
    pub spread_s: f64,
    /// JSON on stdout: a list of {scenario, trials, detect_p50_ms, detect_p99_ms, detect_max_ms,
    /// recover_p50_ms, recover_p99_ms, recover_max_ms, apples_lost, double_picks, throughput_ratio}.
    #[arg(long)]
    pub json: bool,
    /// Presses of the emergency stop in `estop-lossy-link` (each released before the next).
    #[arg(long, default_value_t = 100)]
    pub presses: usize,
}

/// `vinebank faults`
pub fn run(ctx: &Context, args: &FaultsArgs) -> Result<()> {
    // The short harvest of the tests unless told otherwise: each trial is a whole harvest.
    let source = match &args.config {
        Some(c) => c.clone(),
        None => {
            let file = std::env::temp_dir().join(format!("vinebank-faults-{}-bank-3-small.toml", std::process::id()));
            std::fs::write(&file, SMALL_BANK_TOML).with_context(|| format!("writing {}", file.display()))?;
            file
        }
    };
    // The runs' own operator: a fresh key, its public half added to a copy of the config.
    let secret = {
        let mut seed = [0u8; 32];
        getrandom::fill(&mut seed).map_err(|e| anyhow::anyhow!("the system's random generator: {e}"))?;
        vinebank_msg::OperatorSecret::from_seed(seed)
    };
    let text = std::fs::read_to_string(&source).with_context(|| format!("reading {}", source.display()))?;
    let scratch = std::env::temp_dir().join(format!("vinebank-faults-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).with_context(|| format!("creating {}", scratch.display()))?;
    let key = scratch.join("operator.key");
    write_private(&key, &secret.to_hex())?;
    let with_operator = scratch.join("bank.toml");
    let operator = format!("\n[[operators]]\nname = \"vinebank-faults\"\npublic_key = \"{}\"\n", secret.public_hex());
    std::fs::write(&with_operator, format!("{text}{operator}")).with_context(|| format!("writing {}", with_operator.display()))?;
    let source = with_operator;
    let bank = ctx.bank(Some(&source))?;
    let mut scenarios: Vec<Scenario> = if args.scenario.is_empty() { Scenario::ALL.to_vec() } else { args.scenario.clone() };
    if let Some(why) = vinebank_testbed::hosts::missing_prerequisite() {
        if !args.scenario.is_empty() && scenarios.iter().any(|s| s.needs_hosts()) {
            bail!("the network scenarios cannot run here: {why}");
        }
        say!("faults: the network scenarios are left out: {why}");
        scenarios.retain(|s| !s.needs_hosts());
    }
    let exe = std::env::current_exe().context("finding the vinebank binary")?;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(args.seed);
    let mut run = 0usize;
    let arms: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
    // Router failover: the same bank with every process a Zenoh client (no
    // iceoryx2 bus), so that every link goes through a router.
    let zenoh_only = if scenarios.contains(&Scenario::RouterFailover) {
        let file = scratch.join("bank-zenoh.toml");
        std::fs::write(&file, router::zenoh_only(&std::fs::read_to_string(&source)?))
            .with_context(|| format!("writing {}", file.display()))?;
        let b = ctx.bank(Some(&file))?;
        if b.transport.local != vinebank_config::LocalTransport::Zenoh {
            bail!("{}: could not set [transport] local = \"zenoh\" for router-failover", file.display());
        }
        Some((file, b))
    } else {
        None
    };
    let source = Some(source);
    let mut next_bank = |label: &str, layout: Layout| -> Result<Bank> {
        run += 1;
        say!("faults: run {run}: {label}");
        match (&zenoh_only, layout) {
            (Some((file, b)), Layout::TwoRouters) => Bank::start(&exe, Some(file), ctx.arm_config_path(), b, args.seed, run, layout),
            _ => Bank::start(&exe, source.as_deref(), ctx.arm_config_path(), &bank, args.seed, run, layout),
        }
    };

    // The stop's presses are timed, not set against a harvest: alone they need no fault-free run.
    let baseline = if scenarios.iter().all(|s| *s == Scenario::EstopLossyLink) {
        Harvest::default()
    } else {
        let b = next_bank("fault-free", Layout::OneHost)?.finish()?;
        say!(
            "faults: fault-free: {} picked, {:.0} apples/h; {}",
            b.picked,
            b.apples_per_h,
            serde_json::to_string(&b.states).unwrap_or_default()
        );
        b
    };
    // Router failover's trials run every process on Zenoh: their own fault-free run.
    let zenoh_baseline = if scenarios.contains(&Scenario::RouterFailover) {
        let b = next_bank("fault-free, every process on Zenoh (two routers)", Layout::TwoRouters)?.finish()?;
        say!("faults: fault-free on Zenoh: {} picked, {:.0} apples/h", b.picked, b.apples_per_h);
        Some(b)
    } else {
        None
    };
    let mut rows = Vec::new();
    for scenario in scenarios {
        let baseline = match (&zenoh_baseline, scenario) {
            (Some(z), Scenario::RouterFailover) => z,
            _ => &baseline,
        };
        let mut trials = Vec::new();
        for t in 0..args.trials {
            let victim = arms[rng.random_range(0..arms.len())];
            let mut b = next_bank(&format!("{} trial {}", scenario.name(), t + 1), scenario.layout(victim))?;
            let delay = Duration::from_secs_f64(rng.random_range(0.0..args.spread_s.max(0.001)));
            if scenario == Scenario::EstopLossyLink {
                let (held_ms, confirmed_ms) = presses(&mut b, &key, args.presses)?;
                let harvest = Harvest::default();
                trials.extend(held_ms.iter().zip(confirmed_ms.iter().cycle()).map(|(&detect_ms, &recover_ms)| Trial {
                    detect_ms,
                    recover_ms,
                    harvest: harvest.clone(),
                }));
                // The round trips are fewer than the arms' samples: their own percentiles.
                let row = row(scenario, &trials, baseline);
                rows.push(FaultRow {
                    trials: confirmed_ms.len(),
                    recover_p50_ms: percentile(&confirmed_ms, 0.5),
                    recover_p99_ms: percentile(&confirmed_ms, 0.99),
                    recover_max_ms: percentile(&confirmed_ms, 1.0),
                    throughput_ratio: f64::NAN,
                    ..row
                });
                trials.clear();
                break;
            }
            let (detect_ms, recover_ms) = inject(&mut b, scenario, delay, &mut rng)?;
            let harvest = b.finish()?;
            say!(
                "faults: {} trial {}: detected in {detect_ms:.0} ms, recovered in {recover_ms:.0} ms; {} picked, {} lost, {} double; {}{}",
                scenario.name(),
                t + 1,
                harvest.picked,
                harvest.lost,
                harvest.double_picks,
                serde_json::to_string(&harvest.states).unwrap_or_default(),
                if harvest.failures.is_empty() {
                    String::new()
                } else {
                    format!("; failed: {}", serde_json::to_string(&harvest.failures).unwrap_or_default())
                }
            );
            trials.push(Trial { detect_ms, recover_ms, harvest });
        }
        if !trials.is_empty() {
            rows.push(row(scenario, &trials, baseline));
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print_table(&rows, &baseline);
    }
    Ok(())
}

fn row(scenario: Scenario, trials: &[Trial], baseline: &Harvest) -> FaultRow {
    let detect: Vec<f64> = trials.iter().map(|t| t.detect_ms).collect();
    let recover: Vec<f64> = trials.iter().map(|t| t.recover_ms).collect();
    let ratios: Vec<f64> = trials.iter().map(|t| t.harvest.apples_per_h / baseline.apples_per_h).collect();
    FaultRow {
        scenario: scenario.name().to_owned(),
        trials: trials.len(),
        detect_p50_ms: percentile(&detect, 0.5),
        detect_p99_ms: percentile(&detect, 0.99),
        detect_max_ms: percentile(&detect, 1.0),
        recover_p50_ms: percentile(&recover, 0.5),
        recover_p99_ms: percentile(&recover, 0.99),
        recover_max_ms: percentile(&recover, 1.0),
        apples_lost: trials.iter().map(|t| t.harvest.lost).sum(),
        double_picks: trials.iter().map(|t| t.harvest.double_picks).sum(),
        throughput_ratio: percentile(&ratios, 0.5),
    }
}

fn print_table(rows: &[FaultRow], baseline: &Harvest) {
    if baseline.apples_per_h > 0.0 {
        println!("fault-free run: {} apples picked, {:.0} apples/h", baseline.picked, baseline.apples_per_h);
    }
    println!(
        "{:<20} {:>6} {:>11} {:>11} {:>11} {:>12} {:>12} {:>12} {:>6} {:>7} {:>10}",
        "scenario",
        "trials",
        "detect p50",
        "detect p99",
        "detect max",
        "recover p50",
        "recover p99",
        "recover max",
        "lost",
        "double",
        "throughput"
    );
    for r in rows {
        // No single fault to time (the lossy link), no harvest to compare (the stop's presses): a dash.
        let cell = |v: f64| if v.is_finite() { format!("{v:.0} ms") } else { "-".to_owned() };
        let ratio = if r.throughput_ratio.is_finite() { format!("{:.2}", r.throughput_ratio) } else { "-".to_owned() };
        println!(
            "{:<20} {:>6} {:>11} {:>11} {:>11} {:>12} {:>12} {:>12} {:>6} {:>7} {:>10}",
            r.scenario,
            r.trials,
            cell(r.detect_p50_ms),
            cell(r.detect_p99_ms),
            cell(r.detect_max_ms),
            cell(r.recover_p50_ms),
            cell(r.recover_p99_ms),
            cell(r.recover_max_ms),
            r.apples_lost,
            r.double_picks,
            ratio
        );
    }
    for s in Scenario::ALL {
        if rows.iter().any(|r| r.scenario == s.name()) {
            println!("  {}: {}", s.name(), s.measures());
        }
    }
}

/// Waits `delay` after the first pick, injects `scenario`, and measures
/// (detection, recovery) in ms.
fn inject(b: &mut Bank, scenario: Scenario, delay: Duration, rng: &mut impl Rng) -> Result<(f64, f64)> {
    b.wait_for(Duration::from_secs(120), "a first pick", |b| b.coordinator().filter(|s| s.count(AppleStateKind::Picked) >= 1))?;
    std::thread::sleep(delay); // the random moment (the fault's timing, not a synchronisation)
    let busy = |s: &CoordinatorStatusReport| -> Vec<(ArmId, vinebank_msg::AppleId)> {
        s.arms
            .iter()
            .filter(|a| a.alive && matches!(a.phase, ArmPhase::Aim | ArmPhase::Extend | ArmPhase::Grasp | ArmPhase::Detach))
            .filter_map(|a| a.queue.first().map(|&apple| (a.arm, apple)))
            .collect()
    };
    match scenario {
        Scenario::KillAgent | Scenario::StopAgent => {
            let candidates =
                b.wait_for(Duration::from_secs(60), "an arm in a pick", |b| b.coordinator().map(|s| busy(&s)).filter(|v| !v.is_empty()))?;
            let (arm, apple) = candidates[rng.random_range(0..candidates.len())];
            let name = format!("agent {}", arm.0);
            if scenario == Scenario::KillAgent {
                b.signal(&name, Signal::SIGKILL)?;
                let at = Instant::now();
                b.wait_for(Duration::from_secs(30), "the killed arm seen gone", |b| {
                    b.coordinator().filter(|s| s.arms.iter().any(|a| a.arm == arm && !a.alive))
                })?;
                let detect = at.elapsed();
                // Recovered once the apple is no longer the dead arm's: back
                // with the others (another arm takes it when one reaches it,
                // which at a stop may be a dwell away: that wait is the
                // platform's schedule, not the fault's), or final.
                b.wait_for(Duration::from_secs(60), "the killed arm's apple taken back", |b| {
                    b.coordinator().filter(|s| s.apples.iter().any(|e| e.apple == apple && (e.state.is_final() || e.arm != Some(arm))))
                })?;
                b.wait_child(&name); // it stays down
                Ok((ms(detect), ms(at.elapsed())))
            } else {
                b.signal(&name, Signal::SIGSTOP)?;
                let at = Instant::now();
                let seen = b.wait_for(STOP_FOR, "the stopped arm seen silent", |b| {
                    b.coordinator()
                        .filter(|s| s.arms.iter().any(|a| a.arm == arm && a.excluded.as_deref().is_some_and(|w| w.contains("silent"))))
                });
                let detect = at.elapsed();
                std::thread::sleep(STOP_FOR.saturating_sub(at.elapsed()));
                b.signal(&name, Signal::SIGCONT)?;
                seen?;
                let resumed = Instant::now();
                b.wait_for(Duration::from_secs(30), "the resumed arm heard again", |b| {
                    b.coordinator().filter(|s| s.arms.iter().any(|a| a.arm == arm && a.alive && a.excluded.is_none()))
                })?;
                Ok((ms(detect), ms(resumed.elapsed())))
            }
        }
        Scenario::RestartCoordinator => {
            let old = b.coordinator().map(|s| s.epoch_us).unwrap_or_default();
            b.signal("coordinator", Signal::SIGKILL)?;
            let at = Instant::now();
            b.wait_child("coordinator");
            b.spawn_coordinator()?;
            b.wait_for(Duration::from_secs(30), "the new coordinator to answer", |b| b.coordinator().filter(|s| s.epoch_us != old))?;
            let detect = at.elapsed();
            b.wait_for(Duration::from_secs(60), "the new coordinator to give out work", |b| {
                b.coordinator().filter(|s| s.finished || s.arms.iter().any(|a| !a.queue.is_empty()))
            })?;
            Ok((ms(detect), ms(at.elapsed())))
        }
        Scenario::PartitionAgent | Scenario::OneWayLoss => {
            let Layout::ArmApart { arm } = b.layout else { bail!("a partition needs its arm apart") };
            type LinkStep = fn(&Hosts, usize) -> Result<(), vinebank_testbed::hosts::HostsError>;
            let (cut, heal): (LinkStep, LinkStep) =
                if scenario == Scenario::PartitionAgent { (Hosts::cut, Hosts::heal) } else { (Hosts::mute, Hosts::unmute) };
            let arm = ArmId(arm);
            // Its share of the row may be done already: then it is cut off idle.
            if b.wait_for(Duration::from_secs(60), "the arm apart in a pick", |b| {
                b.coordinator().filter(|s| s.finished || busy(s).iter().any(|(a, _)| *a == arm))
            })
            .is_err()
            {
                say!("faults: arm {} got no pick within 60 s: cut off idle", arm.0);
            }
            cut(b.hosts.as_ref().context("the arm's host")?, 0)?;
            let at = Instant::now();
            let seen = b.wait_for(STOP_FOR, "the cut-off arm seen", |b| {
                b.coordinator().filter(|s| s.arms.iter().any(|a| a.arm == arm && (!a.alive || a.excluded.is_some())))
            });
            let detect = at.elapsed();
            std::thread::sleep(STOP_FOR.saturating_sub(at.elapsed()));
            heal(b.hosts.as_ref().context("the arm's host")?, 0)?;
            seen?;
            let healed = Instant::now();
            b.wait_for(Duration::from_secs(30), "the cut-off arm heard again", |b| {
                b.coordinator().filter(|s| s.arms.iter().any(|a| a.arm == arm && a.alive && a.excluded.is_none()))
            })?;
            Ok((ms(detect), ms(healed.elapsed())))
        }
        Scenario::FrozenRouter => router::freeze(b),
        Scenario::RouterFailover => router::fail_over(b),
        // The fault is the whole run; the stop's presses are timed by `presses`.
        Scenario::LossyLink | Scenario::EstopLossyLink => Ok((f64::NAN, f64::NAN)),
        Scenario::StopCoordinator => {
            b.signal("coordinator", Signal::SIGSTOP)?;
            let at = Instant::now();
            let arms = b.arms.clone();
            let tripped = |b: &mut Bank| arms.iter().any(|&a| b.arm(a).is_some_and(|s| s.watchdog_tripped));
            let seen = b.wait_for(STOP_FOR, "an agent's coordinator watchdog", |b| tripped(b).then_some(()));
            if seen.is_err() {
                for &a in &arms {
                    say!("faults: arm {a}: {:?}", b.arm(a).map(|s| (s.watchdog_tripped, s.faults, s.phase)));
                }
            }
            let detect = at.elapsed();
            std::thread::sleep(STOP_FOR.saturating_sub(at.elapsed()));
            b.signal("coordinator", Signal::SIGCONT)?;
            seen?;
            let resumed = Instant::now();
            b.wait_for(Duration::from_secs(30), "every agent's watchdog clear", |b| {
                (!tripped(b) && b.coordinator().is_some()).then_some(())
            })?;
            Ok((ms(detect), ms(resumed.elapsed())))
        }
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
