//! The deployment commands: `agent`, `coordinator`, `scene`, `router`,
//! `up`, `status`, `estop`. Each reads the bank config, opens Zenoh as its
//! `[zenoh]` section says, and runs one node until SIGINT or SIGTERM.

use crate::cli::{AgentArgs, DeployArgs, EstopArgs, SceneArgs, StatusArgs, UpArgs};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{ArmId, CoordinatorStatusReport, EmergencyStop, Message, encode};
use vinebank_node::StopFlag;
use vinebank_transport::{Peer, Transport};
use vinebank_zenoh::{Role, ZenohTransport, zenoh_config};

/// Loads the bank a command names (`--config`, `--arm-config`; the embedded
/// default without either): `sim` and every deployment command.
pub fn load_bank(config: Option<&Path>, arm_config: Option<&Path>) -> Result<BankConfig> {
    Ok(match (config, arm_config) {
        (path, Some(arm)) => BankConfig::load_with_arm(path, arm)?,
        (Some(path), None) => BankConfig::load(path)?,
        (None, None) => BankConfig::embedded_default(),
    })
}

/// Loads the bank of a deployment command, with its `--zenoh-file` (laid
/// over the `[zenoh]` section by every Zenoh session this process opens).
pub fn load_deploy_bank(args: &DeployArgs, arm_config: Option<&Path>) -> Result<BankConfig> {
    let mut bank = load_bank(args.config.as_deref(), arm_config)?;
    if let Some(file) = &args.zenoh_file {
        if !file.is_file() {
            bail!("--zenoh-file {}: no such file", file.display());
        }
        bank.zenoh.overlay = Some(file.clone());
    }
    Ok(bank)
}

/// How long a process keeps trying to reach its router when it opens its
/// Zenoh session (a lost handshake on a radio link is not a reason to exit).
#[derive(Clone, Copy)]
pub enum Patience<'a> {
    /// Until the process is told to stop: every process of the bank that
    /// runs until SIGINT or SIGTERM (agent, gateway, coordinator, scene,
    /// recorder, `up`'s watcher).
    UntilStopped(&'a StopFlag),
    /// A one-shot tool's bound (`status`, `estop`): then it fails, saying
    /// where it tried and why nothing answered.
    Within(Duration),
}

/// How long a one-shot tool (`status`, `estop`) keeps trying to reach the
/// router: long enough for a few lost handshakes on a lossy link.
pub const TOOL_PATIENCE: Duration = Duration::from_secs(15);

/// Opens the bank's Zenoh session as its `[zenoh]` section says, trying
/// again while the router cannot be reached, as `patience` allows; `who`
/// (`agent 1234`, say) names the process in the one line said while it waits.
pub fn open_transport(bank: &BankConfig, who: &str, patience: Patience<'_>) -> Result<ZenohTransport> {
    let config = zenoh_config(&bank.zenoh, Role::AsConfigured)?;
    let mut keep_trying = |waited: Duration| match patience {
        Patience::UntilStopped(stop) => !stop.is_set(),
        Patience::Within(limit) => waited < limit,
    };
    vinebank_zenoh::open_reaching(&config, &bank.name, &mut keep_trying, &mut |line| say!("{who}: {line}"))
        .with_context(|| format!("bank {}", bank.name))
}

/// The bank's iceoryx2 bus settings on this host.
pub fn bus_settings(bank: &BankConfig) -> vinebank_iceoryx2::BusSettings {
    let prefix = std::env::var(vinebank_iceoryx2::PREFIX_ENV).unwrap_or_else(|_| bank.transport.iceoryx2_prefix.clone());
    vinebank_iceoryx2::BusSettings::new(&bank.name).with_prefix(&prefix)
}

/// Opens the bank's iceoryx2 bus on this host.
pub fn open_local_bus(bank: &BankConfig) -> Result<vinebank_iceoryx2::IpcTransport> {
    let settings = bus_settings(bank);
    vinebank_iceoryx2::IpcTransport::open(&settings).with_context(|| format!("bank {} on iceoryx2 prefix {}", bank.name, settings.prefix))
}

/// Runs `$run` with the transport a bank process uses on this host:
/// iceoryx2 or Zenoh, as `[transport] local` says (Zenoh: trying to reach
/// the router until `$stop` is set; `$who` names the process).
macro_rules! with_local_transport {
    ($bank:expr, $who:expr, $stop:expr, |$t:ident| $run:expr) => {
        match $bank.transport.local {
            vinebank_config::LocalTransport::Zenoh => {
                let $t = open_transport($bank, $who, Patience::UntilStopped($stop))?;
                $run
            }
            vinebank_config::LocalTransport::Iceoryx2 => {
                let $t = open_local_bus($bank)?;
                $run
            }
        }
    };
}

/// What a process calls its transport in its log lines.
fn transport_name(bank: &BankConfig) -> &'static str {
    match bank.transport.local {
        vinebank_config::LocalTransport::Zenoh => "Zenoh",
        vinebank_config::LocalTransport::Iceoryx2 => "iceoryx2",
    }
}

/// A stop flag set by SIGINT or SIGTERM (a tokio runtime on its own thread).
pub fn stop_on_signals() -> Result<StopFlag> {
    let stop = StopFlag::new();
    let flag = stop.clone();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("signal runtime")?;
    std::thread::Builder::new().name("signals".into()).spawn(move || {
        rt.block_on(async move {
            use tokio::signal::unix::{SignalKind, signal};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else {
                return;
            };
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            flag.stop();
            // A second signal means now: no clean-up.
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            std::process::exit(130);
        });
    })?;
    Ok(stop)
}

/// `vinebank calibrate`
pub fn calibrate(args: &crate::cli::CalibrateArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    if bank.arm(args.arm).is_none() {
        let ids: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
        bail!("bank {} has no arm {} (its arms: {ids:?})", bank.name, args.arm);
    }
    let vinebank_node::DriverSpec::Serial(serial) = &args.driver else {
        bail!("calibration drives a real arm's board: --driver serial:<device>");
    };
    let (text, source) = match arm_config {
        Some(p) => (std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?, p.display().to_string()),
        None => (vinebank_config::EMBEDDED_ARM_TOML.to_owned(), vinebank_config::EMBEDDED_NAME.to_owned()),
    };
    let stop = stop_on_signals()?;
    let pid = std::process::id();
    say!("calibrate {pid}: arm {} on serial:{} (the sweeps take about a minute; the arm moves)", args.arm, serial.device);
    let fit = with_local_transport!(&bank, &format!("calibrate {pid}"), &stop, |t| vinebank_node::run_calibration(
        t,
        &bank,
        args.arm,
        serial,
        &stop,
        &mut |p| {
            say!("calibrate {pid}: {:.0} %", p * 100.0);
        }
    )?);
    let pitch_note = format!("calibrated: {} pitch probes, rms {:.3} deg", fit.pitch_probes, fit.pitch_rms_deg);
    let speed_note = format!("calibrated: {} pressures, R^2 {:.5}", fit.speeds.len(), fit.speed_r2);
    let out = vinebank_config::set_values(
        &text,
        &args.out,
        &[
            ("kinematics.model_k_deg_per_deg", fit.k_deg_per_deg),
            ("gravity.bending_stiffness_nm_per_rad_per_psi", fit.bending_stiffness_nm_per_rad_per_psi),
        ],
        &pitch_note,
    )?;
    let out = vinebank_config::set_values(
        &out,
        &args.out,
        &[
            ("length_drive.extension_speed_per_psi_mps", fit.extension_speed_per_psi_mps),
            ("length_drive.eversion_threshold_psi", fit.eversion_threshold_psi),
        ],
        &speed_note,
    )?;
    let header = format!("# arm {} calibrated by `vinebank calibrate` from {source}\n", args.arm);
    std::fs::write(&args.out, header + &out).with_context(|| format!("{}: cannot write", args.out.display()))?;
    say!(
        "calibrate {pid}: k {:.4} deg/deg, sag stiffness {:.3} N*m/rad/psi (rms {:.3} deg over {} probes); eversion {:.4} m/s/psi above {:.2} psi (R^2 {:.5}); written to {}",
        fit.k_deg_per_deg,
        fit.bending_stiffness_nm_per_rad_per_psi,
        fit.pitch_rms_deg,
        fit.pitch_probes,
        fit.extension_speed_per_psi_mps,
        fit.eversion_threshold_psi,
        fit.speed_r2,
        args.out.display()
    );
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "k_deg_per_deg": fit.k_deg_per_deg,
                "bending_stiffness_nm_per_rad_per_psi": fit.bending_stiffness_nm_per_rad_per_psi,
                "pitch_rms_deg": fit.pitch_rms_deg,
                "pitch_probes": fit.pitch_probes,
                "extension_speed_per_psi_mps": fit.extension_speed_per_psi_mps,
                "eversion_threshold_psi": fit.eversion_threshold_psi,
                "speed_r2": fit.speed_r2,
                "speeds": fit.speeds,
            })
        );
    }
    Ok(())
}

/// `vinebank emulator`
pub fn emulator(args: &crate::cli::EmulatorArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    if bank.arm(args.arm).is_none() {
        let ids: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
        bail!("bank {} has no arm {} (its arms: {ids:?})", bank.name, args.arm);
    }
    for (name, p) in [("--drop-bytes", args.drop_bytes), ("--corrupt-bytes", args.corrupt_bytes)] {
        if !(0.0..=1.0).contains(&p) {
            bail!("{name} {p}: a probability is between 0 and 1");
        }
    }
    let stop = stop_on_signals()?;
    let faults = vinebank_sim::EmulatorFaults {
        drop_byte_probability: args.drop_bytes,
        corrupt_byte_probability: args.corrupt_bytes,
        stall: args.stall_at.map(|at| (at, args.stall_for)),
        reset_at_s: args.reset_at,
        estop: args.estop_at.map(|at| (at, args.estop_for)),
        protocol_version: args.protocol_version,
    };
    let opts = vinebank_node::EmulatorOptions {
        arm: args.arm,
        pty_link: args.pty.clone(),
        watchdog_ms: args.watchdog_ms,
        faults,
        seed: args.seed,
        tracker: !args.no_tracker,
    };
    let pid = std::process::id();
    let s = with_local_transport!(&bank, &format!("emulator {pid}"), &stop, |t| vinebank_node::run_emulator(
        t,
        &bank,
        &opts,
        &stop,
        &mut |pty| {
            say!(
                "emulator {pid}: arm {} board on {} (pty {}), protocol version {}, watchdog {} ms",
                args.arm,
                args.pty.display(),
                pty.display(),
                args.protocol_version,
                args.watchdog_ms
            );
        }
    )?);
    say!(
        "emulator {pid}: arm {} stopped: {} frames in, {} corrupt frames dropped, {} bytes dropped, {} corrupted, {} resets, {} tip samples",
        args.arm,
        s.counts.frames_in,
        s.counts.corrupt_frames_in,
        s.counts.bytes_dropped,
        s.counts.bytes_corrupted,
        s.counts.resets,
        s.tip_samples
    );
    Ok(())
}

/// `vinebank agent`
pub fn agent(args: &AgentArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    if bank.arm(args.arm).is_none() {
        let ids: Vec<u16> = bank.arms.iter().map(|a| a.id).collect();
        bail!("bank {} has no arm {} (its arms: {ids:?})", bank.name, args.arm);
    }
    let stop = stop_on_signals()?;
    let info = vinebank_node::ProcessInfo::started(&bank.name, &format!("agent-{}", args.arm));
    say!(
        "agent {}: arm {} of bank {} up ({} Hz control, {}; start {}, wire version {})",
        std::process::id(),
        args.arm,
        bank.name,
        match &args.driver {
            vinebank_node::DriverSpec::Serial(serial) => serial.rate_hz,
            vinebank_node::DriverSpec::Sim => control_rate_hz(&bank, args.arm),
        },
        transport_name(&bank),
        info.starts,
        vinebank_msg::WIRE_VERSION
    );
    if let vinebank_node::DriverSpec::Serial(serial) = &args.driver {
        say!(
            "agent {}: arm {} on serial:{} ({} baud, {} Hz link, controllers at the link rate)",
            std::process::id(),
            args.arm,
            serial.device,
            serial.baud,
            serial.rate_hz
        );
    }
    let s = with_local_transport!(&bank, &format!("agent {}", std::process::id()), &stop, |t| vinebank_node::run_agent_driven(
        t,
        &bank,
        args.arm,
        &args.driver,
        args.seed,
        &stop,
        &info
    )?);
    say!(
        "agent {}: arm {} stopped: {} picks; control period jitter p50 {:.0} us, p99 {:.0} us, max {:.0} us over {} periods ({} scheduling); {} overruns; {} malformed",
        std::process::id(),
        args.arm,
        s.picks,
        s.timing.jitter_p50_us,
        s.timing.jitter_p99_us,
        s.timing.jitter_max_us,
        s.timing.ticks,
        if s.realtime { "real-time" } else { "normal" },
        s.timing.overruns,
        s.malformed
    );
    Ok(())
}

fn control_rate_hz(bank: &BankConfig, arm: u16) -> f64 {
    bank.arm(arm).map_or(0.0, |a| 1.0 / a.config.control_period_s())
}

/// `vinebank coordinator`
pub fn coordinator(args: &crate::cli::CoordinatorArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    let stop = stop_on_signals()?;
    let info = vinebank_node::ProcessInfo::started(&bank.name, "coordinator");
    say!(
        "coordinator {}: bank {} with {} arms up ({}; start {}, epoch {}, wire version {})",
        std::process::id(),
        bank.name,
        bank.arms.len(),
        transport_name(&bank),
        info.starts,
        info.epoch_us,
        vinebank_msg::WIRE_VERSION
    );
    let pid = std::process::id();
    let mut on_finished = |rows: &[vinebank_coordinator::harvest_log::HarvestRow]| {
        if let Some(path) = &args.harvest_log {
            match crate::harvest_log::write(path, rows, &bank) {
                Ok(_) => say!("coordinator {pid}: harvest finished: log written to {}", path.display()),
                Err(e) => say!("coordinator {pid}: harvest finished, but the log could not be written: {e:#}"),
            }
        }
    };
    let s = with_local_transport!(&bank, &format!("coordinator {pid}"), &stop, |t| vinebank_node::run_coordinator_with(
        t,
        &bank,
        &stop,
        &info,
        &mut on_finished
    )?);
    let st = &s.status;
    say!(
        "coordinator {}: stopped: apples {}; {} re-plans (p50 {:.0} us, max {:.0} us); {} malformed messages",
        std::process::id(),
        serde_json::to_string(&st.apples_by_state)?,
        st.replans,
        st.replan_p50_us,
        st.replan_max_us,
        st.malformed_messages
    );
    if let Some(path) = &args.harvest_log {
        let trees = crate::harvest_log::write(path, &s.harvest, &bank)?;
        say!("coordinator {}: harvest log {} (per tree: {})", std::process::id(), path.display(), trees.display());
    }
    Ok(())
}

/// `vinebank scene`
pub fn scene(args: &SceneArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    let stop = stop_on_signals()?;
    say!("scene {}: bank {} row (seed {}) up ({})", std::process::id(), bank.name, args.seed, transport_name(&bank));
    let r = with_local_transport!(&bank, &format!("scene {}", std::process::id()), &stop, |t| vinebank_node::run_scene(
        t, &bank, args.seed, &stop
    )?);
    say!(
        "scene {}: stopped at x {:.2} m: {} apples picked, {} double picks, {} external apples",
        std::process::id(),
        r.platform_x_m,
        r.picked_by.len(),
        r.double_picks,
        r.apples_external
    );
    if let Some(path) = &args.report {
        std::fs::write(path, serde_json::to_vec_pretty(&r)?).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// `vinebank router`
pub fn router(args: &DeployArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(args, arm_config)?;
    let stop = stop_on_signals()?;
    let router = vinebank_zenoh::Router::start(&bank.zenoh)?;
    say!("router {}: bank {} routing as {}", std::process::id(), bank.name, router.zid());
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(router);
    say!("router {}: stopped", std::process::id());
    Ok(())
}

/// `vinebank gateway`
pub fn gateway(args: &DeployArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(args, arm_config)?;
    let stop = stop_on_signals()?;
    let mut local = open_local_bus(&bank)?;
    let mut remote = open_transport(&bank, &format!("gateway {}", std::process::id()), Patience::UntilStopped(&stop))?;
    // Zenoh's arrivals wake the gateway's wait on the bus: it never polls.
    let turn = match local.waker() {
        Some(w) => {
            remote.on_arrival(w);
            vinebank_node::gateway_node::GATEWAY_IDLE
        }
        None => vinebank_node::gateway_node::GATEWAY_TURN,
    };
    say!("gateway {}: bank {} iceoryx2 prefix {} <-> Zenoh", std::process::id(), bank.name, bus_settings(&bank).prefix);
    let s = vinebank_node::run_gateway(local, remote, &stop, turn)?;
    say!(
        "gateway {}: stopped: {} messages to Zenoh, {} from Zenoh, {} status answers",
        std::process::id(),
        s.to_remote,
        s.to_local,
        s.status_answers
    );
    Ok(())
}

/// `vinebank status`
pub fn status(args: &StatusArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    let mut t = open_transport(&bank, "status", Patience::Within(TOOL_PATIENCE))?;
    let (peer, who) = match args.arm {
        Some(a) => (Peer::Arm(ArmId(a)), format!("arm {a}")),
        None => (Peer::Coordinator, "the coordinator".to_owned()),
    };
    let timeout = Duration::from_millis(args.timeout_ms);
    let Some(json) = t.query_status(peer, timeout)? else {
        bail!("no answer from {who} of bank {} within {} ms (is it running, and is the router reachable?)", bank.name, args.timeout_ms);
    };
    let value: serde_json::Value = serde_json::from_slice(&json).context("the status answer is not JSON")?;
    println!("{}", serde_json::to_string_pretty(&value)?);
    Ok(())
}

/// `vinebank estop`
pub fn estop(args: &EstopArgs, arm_config: Option<&Path>) -> Result<()> {
    let bank = load_deploy_bank(&args.deploy, arm_config)?;
    let mut t = open_transport(&bank, "estop", Patience::Within(TOOL_PATIENCE))?;
    let issued_s = vinebank_node::wall_now_s();
    let m = Message::EmergencyStop(EmergencyStop { engaged: !args.release, reason: args.reason.clone(), issued_s });
    // A put before the arms' subscriptions are known here would be lost.
    let deadline = Instant::now() + Duration::from_secs(3);
    while !t.has_subscribers(&m.topic())? {
        if Instant::now() > deadline {
            bail!("no arm of bank {} listens for the emergency stop", bank.name);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    t.publish(&m.topic(), &encode(&m))?;
    say!("emergency stop {}", if args.release { "released" } else { "engaged" });
    Ok(())
}

/// A child process of `vinebank up`.
struct Node {
    name: String,
    child: Child,
    /// Its subcommand and arguments, to start it again.
    args: Vec<String>,
    /// Restarts so far.
    restarts: u32,
    /// When it is due to be started again (it died; `None` while it runs).
    restart_at: Option<Instant>,
    /// Given up on: it died more often than the restart limit allows.
    given_up: bool,
}

/// The first restart's delay; each further one doubles it, up to [`RESTART_BACKOFF_MAX`].
const RESTART_BACKOFF: Duration = Duration::from_millis(500);
/// The longest delay before a restart.
const RESTART_BACKOFF_MAX: Duration = Duration::from_secs(10);

/// How long `up` waits before the `n`-th restart (1-based) of a process.
fn restart_delay(n: u32) -> Duration {
    RESTART_BACKOFF.saturating_mul(1u32 << n.saturating_sub(1).min(10)).min(RESTART_BACKOFF_MAX)
}

/// `vinebank up`
pub fn up(args: &UpArgs, arm_config: Option<&Path>) -> Result<()> {
    let mut bank = load_deploy_bank(&args.deploy, arm_config)?;
    // Each child's credentials, by its name (`agent 2` -> `agent-2.json5`).
    let credentials = |name: &str| -> Option<PathBuf> {
        let file = args.credentials_dir.as_ref()?.join(format!("{}.json5", name.replace(' ', "-")));
        file.is_file().then_some(file)
    };
    if let Some(own) = credentials("operator") {
        bank.zenoh.overlay = Some(own);
    }
    let stop = stop_on_signals()?;
    let exe = std::env::current_exe().context("finding the vinebank binary")?;
    let common = |cmd: &mut Command| {
        if let Some(a) = arm_config {
            cmd.arg("--arm-config").arg(a);
        }
    };
    let config_args: Vec<PathBuf> = args.deploy.config.iter().cloned().collect();
    let start = |name: &str, sub: &[String]| -> Result<Child> {
        let mut cmd = Command::new(&exe);
        common(&mut cmd);
        cmd.args(sub);
        for c in &config_args {
            cmd.arg("--config").arg(c);
        }
        if let Some(file) = credentials(name).or_else(|| args.deploy.zenoh_file.clone()) {
            cmd.arg("--zenoh-file").arg(file);
        }
        cmd.spawn().with_context(|| format!("starting {name}"))
    };
    let spawn = |name: String, sub: &[String]| -> Result<Node> {
        let child = start(&name, sub)?;
        Ok(Node { name, child, args: sub.to_vec(), restarts: 0, restart_at: None, given_up: false })
    };
    let children = child_exits()?;
    let mut nodes: Vec<Node> = Vec::new();
    let result = (|| -> Result<()> {
        if !args.no_router {
            nodes.push(spawn("router".into(), &["router".into()])?);
            wait_for_router(&bank)?;
        }
        if bank.transport.local == vinebank_config::LocalTransport::Iceoryx2 {
            nodes.push(spawn("gateway".into(), &["gateway".into()])?);
        }
        let mut coordinator = vec!["coordinator".to_owned()];
        if let Some(h) = &args.harvest_log {
            coordinator.push("--harvest-log".into());
            coordinator.push(h.display().to_string());
        }
        nodes.push(spawn("coordinator".into(), &coordinator)?);
        let mut scene = vec!["scene".to_owned(), "--seed".to_owned(), args.seed.to_string()];
        if let Some(r) = &args.scene_report {
            scene.push("--report".into());
            scene.push(r.display().to_string());
        }
        nodes.push(spawn("scene".into(), &scene)?);
        for a in &bank.arms {
            let sub = ["agent".to_owned(), "--arm".to_owned(), a.id.to_string(), "--seed".to_owned(), args.seed.to_string()];
            nodes.push(spawn(format!("agent {}", a.id), &sub)?);
        }
        say!("up: {} processes for bank {}; Ctrl-C stops them all", nodes.len(), bank.name);
        let supervision = Supervision { restart: !args.no_restart, limit: args.restart_limit, start: &start };
        watch(&bank, &stop, &mut nodes, args.exit_when_done, &children, &supervision)
    })();
    // Agents first (they send their last words), then scene and
    // coordinator, the router last; whoever does not stop in time is killed.
    let (agents, rest): (Vec<&mut Node>, Vec<&mut Node>) = nodes.iter_mut().partition(|n| n.name.starts_with("agent"));
    let (router, rest): (Vec<&mut Node>, Vec<&mut Node>) = rest.into_iter().partition(|n| n.name == "router");
    let (gateway, middle): (Vec<&mut Node>, Vec<&mut Node>) = rest.into_iter().partition(|n| n.name == "gateway");
    for group in [agents, middle, gateway, router] {
        stop_group(group);
    }
    say!("up: stopped");
    result
}

fn wait_for_router(bank: &BankConfig) -> Result<()> {
    let addrs = router_addresses(bank);
    let deadline = Instant::now() + Duration::from_secs(10);
    for addr in addrs {
        while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
            if Instant::now() > deadline {
                bail!("the router did not start listening on {addr}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    Ok(())
}

/// The TCP addresses the bank connects to (where the router listens).
fn router_addresses(bank: &BankConfig) -> Vec<std::net::SocketAddr> {
    vinebank_zenoh::connect_endpoints(&bank.zenoh)
        .unwrap_or_default()
        .iter()
        .filter_map(|e| e.strip_prefix("tcp/"))
        .filter_map(|a| a.split('#').next())
        .filter_map(|a| a.parse().ok())
        .collect()
}

/// A message per SIGCHLD (a tokio runtime on its own thread): `up` reaps a
/// child the moment it exits, since an unreaped zombie keeps its iceoryx2
/// resources locked.
fn child_exits() -> Result<std::sync::mpsc::Receiver<()>> {
    let (tx, rx) = std::sync::mpsc::channel();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().context("SIGCHLD runtime")?;
    let mut sigchld = rt.block_on(async { tokio::signal::unix::signal(tokio::signal::unix::SignalKind::child()) }).context("SIGCHLD")?;
    std::thread::Builder::new().name("sigchld".into()).spawn(move || {
        rt.block_on(async move {
            while sigchld.recv().await.is_some() {
                if tx.send(()).is_err() {
                    return;
                }
            }
        });
    })?;
    Ok(rx)
}

/// How `up` treats a child that dies.
struct Supervision<'a> {
    /// Restart it (false: stop the bank, as `--no-restart` asks).
    restart: bool,
    /// Restarts of one process before it is given up.
    limit: u32,
    /// Starts a process again: its name and arguments.
    start: &'a dyn Fn(&str, &[String]) -> Result<Child>,
}

/// A child exited: schedule its restart, or say why not.
fn child_exited(n: &mut Node, status: std::process::ExitStatus, sup: &Supervision<'_>) -> Result<()> {
    if !sup.restart {
        bail!("{} exited ({status}); stopping the others", n.name);
    }
    if n.restarts >= sup.limit {
        n.given_up = true;
        if n.name.starts_with("agent") {
            say!("up: {} exited ({status}) after {} restarts, the limit: left down; the other arms go on", n.name, n.restarts);
            return Ok(());
        }
        bail!("{} exited ({status}) after {} restarts, the limit; stopping the others", n.name, n.restarts);
    }
    let delay = restart_delay(n.restarts + 1);
    say!("up: {} exited ({status}); restart {} of {} in {:.1} s", n.name, n.restarts + 1, sup.limit, delay.as_secs_f64());
    n.restart_at = Some(Instant::now() + delay);
    Ok(())
}

fn watch(
    bank: &BankConfig,
    stop: &StopFlag,
    nodes: &mut [Node],
    exit_when_done: bool,
    children: &std::sync::mpsc::Receiver<()>,
    sup: &Supervision<'_>,
) -> Result<()> {
    let mut t = open_transport(bank, "up", Patience::UntilStopped(stop))?;
    let mut next_query = Instant::now();
    let mut last_print = Instant::now();
    while !stop.is_set() {
        for n in nodes.iter_mut() {
            if n.given_up {
                continue;
            }
            if let Some(at) = n.restart_at {
                if Instant::now() >= at {
                    n.child = (sup.start)(&n.name, &n.args)?;
                    n.restarts += 1;
                    n.restart_at = None;
                    say!("up: {} restarted (pid {}, restart {} of {})", n.name, n.child.id(), n.restarts, sup.limit);
                }
                continue;
            }
            if let Ok(Some(status)) = n.child.try_wait() {
                if stop.is_set() {
                    break; // a Ctrl-C reached the children too: they stop, not die
                }
                child_exited(n, status, sup)?;
            }
        }
        if Instant::now() >= next_query {
            next_query = Instant::now() + Duration::from_secs(1);
            if let Some(json) = t.query_status(Peer::Coordinator, Duration::from_millis(500))?
                && let Ok(s) = vinebank_msg::status_from_json::<CoordinatorStatusReport>(&json)
            {
                if last_print.elapsed() >= Duration::from_secs(5) {
                    last_print = Instant::now();
                    let alive = s.arms.iter().filter(|a| a.alive).count();
                    let restarts: u32 = nodes.iter().map(|n| n.restarts).sum();
                    say!(
                        "up: x {:.2} m, arms alive {alive}/{}, apples {}, restarts {restarts}",
                        s.platform_x_m,
                        s.arms.len(),
                        serde_json::to_string(&s.apples_by_state)?
                    );
                }
                if exit_when_done && s.finished {
                    say!("up: the harvest is finished: apples {}", serde_json::to_string(&s.apples_by_state)?);
                    return Ok(());
                }
            }
        }
        // Woken by a child's exit (reaped by try_wait above), or every 100 ms.
        let _ = children.recv_timeout(Duration::from_millis(100));
    }
    Ok(())
}

/// How long a child may take to stop after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(5);

fn stop_group(mut group: Vec<&mut Node>) {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    for n in &mut group {
        // (Not a child already reaped: its pid may be another process's now.)
        if matches!(n.child.try_wait(), Ok(None))
            && let Ok(pid) = i32::try_from(n.child.id())
        {
            let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + STOP_GRACE;
    for n in &mut group {
        while matches!(n.child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if matches!(n.child.try_wait(), Ok(None)) {
            say!("up: {} did not stop within {} s: killed", n.name, STOP_GRACE.as_secs());
            let _ = n.child.kill();
            let _ = n.child.wait();
        }
    }
}
