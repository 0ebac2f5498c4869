//! `vinebank up`: every process of the bank on this host (router, gateway,
//! coordinator, scene, one agent per arm) as child processes, kept running
//! by [`vinebank_supervisor`]; Ctrl-C stops them all.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport, stop_on_signals};
use anyhow::{Context as _, Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::CoordinatorStatusReport;
use vinebank_node::StopFlag;
use vinebank_supervisor::tuning::STOP_GRACE;
use vinebank_supervisor::{ChildSpec, RestartPolicy, Supervisor};
use vinebank_transport::{Peer, Transport};

/// `vinebank up ...`
#[derive(Debug, Args)]
pub struct UpArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Row seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop everything once the coordinator says the harvest is finished.
    #[arg(long)]
    pub exit_when_done: bool,
    /// Do not start a router (one is already running, e.g. `zenohd`).
    #[arg(long)]
    pub no_router: bool,
    /// Pass to the scene: write its report here at exit.
    #[arg(long, value_name = "FILE")]
    pub scene_report: Option<PathBuf>,
    /// Pass to the coordinator: write the harvest log (CSV) here at exit, and a per-tree summary beside it.
    #[arg(long, value_name = "FILE")]
    pub harvest_log: Option<PathBuf>,
    /// Stop every process when one dies (without it, a dead process is restarted).
    #[arg(long)]
    pub no_restart: bool,
    /// Restarts of one process before `up` gives it up (an agent then stays
    /// down and the other arms go on; any other process then stops the bank).
    #[arg(long, default_value_t = 5)]
    pub restart_limit: u32,
    /// A directory of Zenoh credential files, one per process: each child
    /// gets `--zenoh-file DIR/<name>.json5` where it exists (`router`,
    /// `gateway`, `coordinator`, `scene`, `agent-<id>`; `up`'s own session
    /// takes `operator`). See `config/secure/`.
    #[arg(long, value_name = "DIR")]
    pub credentials_dir: Option<PathBuf>,
}

/// The order children stop in: agents first (they send their last words),
/// then scene and coordinator, the gateway, the router last.
const AGENT_RANK: u8 = 0;
const MIDDLE_RANK: u8 = 1;
const GATEWAY_RANK: u8 = 2;
const ROUTER_RANK: u8 = 3;

/// `vinebank up`
pub fn run(ctx: &Context, args: &UpArgs) -> Result<()> {
    let mut bank = ctx.deploy_bank(&args.deploy)?;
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
    let config_args: Vec<PathBuf> = args.deploy.config.iter().cloned().collect();
    let launch = |name: &str, sub: &[String]| -> std::io::Result<std::process::Child> {
        let mut cmd = Command::new(&exe);
        if let Some(a) = ctx.arm_config_path() {
            cmd.arg("--arm-config").arg(a);
        }
        if ctx.is_insecure() {
            cmd.arg("--insecure");
        }
        cmd.args(sub);
        for c in &config_args {
            cmd.arg("--config").arg(c);
        }
        if let Some(file) = credentials(name).or_else(|| args.deploy.zenoh_file.clone()) {
            cmd.arg("--zenoh-file").arg(file);
        }
        cmd.spawn()
    };
    let policy = RestartPolicy { restart: !args.no_restart, limit: args.restart_limit };
    let mut sup = Supervisor::new(policy, &launch)?;
    let child = |name: &str, args: Vec<String>, stop_rank: u8| ChildSpec {
        name: name.to_owned(),
        args,
        stop_rank,
        expendable: stop_rank == AGENT_RANK,
    };
    let result = (|| -> Result<()> {
        if !args.no_router {
            sup.start(child("router", vec!["router".into()], ROUTER_RANK))?;
            wait_for_router(&bank)?;
        }
        if bank.transport.local == vinebank_config::LocalTransport::Iceoryx2 {
            sup.start(child("gateway", vec!["gateway".into()], GATEWAY_RANK))?;
        }
        let mut coordinator = vec!["coordinator".to_owned()];
        if let Some(h) = &args.harvest_log {
            coordinator.push("--harvest-log".into());
            coordinator.push(h.display().to_string());
        }
        sup.start(child("coordinator", coordinator, MIDDLE_RANK))?;
        let mut scene = vec!["scene".to_owned(), "--seed".to_owned(), args.seed.to_string()];
        if let Some(r) = &args.scene_report {
            scene.push("--report".into());
            scene.push(r.display().to_string());
        }
        sup.start(child("scene", scene, MIDDLE_RANK))?;
        for a in &bank.arms {
            let sub = vec!["agent".to_owned(), "--arm".to_owned(), a.id.to_string(), "--seed".to_owned(), args.seed.to_string()];
            sup.start(child(&format!("agent {}", a.id), sub, AGENT_RANK))?;
        }
        say!("up: {} processes for bank {}; Ctrl-C stops them all", sup.len(), bank.name);
        watch(&bank, &stop, &mut sup, args.exit_when_done)
    })();
    sup.stop_all(STOP_GRACE, &mut |e| say!("up: {e}"));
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

/// Keeps the children running and says how the harvest goes, until the
/// stop flag is set (or the harvest is finished, with `exit_when_done`).
fn watch(bank: &BankConfig, stop: &StopFlag, sup: &mut Supervisor<'_>, exit_when_done: bool) -> Result<()> {
    let mut t = open_transport(bank, "up", Patience::UntilStopped(stop))?;
    let mut next_query = Instant::now();
    let mut last_print = Instant::now();
    while !stop.is_set() {
        sup.turn(&|| stop.is_set(), &mut |e| say!("up: {e}"))?;
        if Instant::now() >= next_query {
            next_query = Instant::now() + Duration::from_secs(1);
            if let Some(json) = t.query_status(Peer::Coordinator, Duration::from_millis(500))?
                && let Ok(s) = vinebank_msg::status_from_json::<CoordinatorStatusReport>(&json)
            {
                if last_print.elapsed() >= Duration::from_secs(5) {
                    last_print = Instant::now();
                    let alive = s.arms.iter().filter(|a| a.alive).count();
                    say!(
                        "up: x {:.2} m, arms alive {alive}/{}, apples {}, restarts {}",
                        s.platform_x_m,
                        s.arms.len(),
                        serde_json::to_string(&s.apples_by_state)?,
                        sup.restarts()
                    );
                }
                if exit_when_done && s.finished {
                    say!("up: the harvest is finished: apples {}", serde_json::to_string(&s.apples_by_state)?);
                    return Ok(());
                }
            }
        }
        // Woken by a child's exit (reaped by the next turn), or every 100 ms.
        sup.wait(Duration::from_millis(100));
    }
    Ok(())
}
