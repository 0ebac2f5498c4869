//! A run's bank of processes: its own router port (or two), bank name,
//! iceoryx2 prefix and state folder, and for the network scenarios its
//! other host and link; all removed when it is dropped.

use super::{Harvest, Layout};
use crate::tuning::{HARVEST_TIMEOUT, STATUS_TIMEOUT};
use anyhow::{Context as _, Result, bail};
use nix::sys::signal::Signal;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{AppleStateKind, ArmStatusReport, CoordinatorStatusReport};
use vinebank_testbed::tuning::{LOSSY_LEASE_MS, PARTITION_LEASE_MS};
use vinebank_testbed::{DelayRelay, Hosts, Processes, StatusClient, poll_until};

/// A bank of processes of one run: its own router port, bank name,
/// iceoryx2 prefix and state folder, all removed when it is dropped.
pub(super) struct Bank {
    pub(super) dir: PathBuf,
    exe: PathBuf,
    /// The arguments every child gets (`--config`, `--arm-config`).
    common: Vec<String>,
    client_overlay: PathBuf,
    prefix: String,
    pub(super) arms: Vec<u16>,
    /// The children, their logs in `dir`.
    procs: Processes,
    /// The bank (with this run's endpoint) the status client opens.
    bank: BankConfig,
    /// Opened once the router listens.
    status: Option<StatusClient>,
    started: Instant,
    pub(super) layout: Layout,
    /// The other host of a network scenario (agents apart), and its link.
    leaf: Option<Leaf>,
    pub(super) hosts: Option<Hosts>,
    relay: Option<DelayRelay>,
}

/// The processes of a network scenario's other host.
pub(super) struct Leaf {
    /// Its network namespace.
    ns: String,
    /// Its Zenoh overlay (where its router is, the lease).
    overlay: PathBuf,
    /// Its iceoryx2 prefix.
    prefix: String,
    /// The arms whose agents run there.
    arms: Vec<u16>,
}

impl Bank {
    #[allow(clippy::too_many_lines)]
    pub(super) fn start(
        exe: &Path,
        config: Option<&Path>,
        arm_config: Option<&Path>,
        bank: &BankConfig,
        seed: u64,
        run: usize,
        layout: Layout,
    ) -> Result<Self> {
        let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).context("a free port")?.port();
        let dir = std::env::temp_dir().join(format!("vinebank-faults-{}-{run}", std::process::id()));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let client_overlay = dir.join("client.json5");
        let router_overlay = dir.join("router.json5");
        let scouting = serde_json::json!({ "multicast": { "enabled": false } });
        let prefix = format!("vbf{}_{run}_", std::process::id());
        // A network scenario's other host, its link, and its lease.
        let tag = format!("{}{}", std::process::id() % 10_000, run % 1000);
        let (hosts, relay, leaf_arms, lease_ms) = match layout {
            Layout::OneHost | Layout::TwoRouters => (None, None, Vec::new(), None),
            Layout::ArmApart { arm } => (Some(Hosts::around_this_host(&tag, &["p"])?), None, vec![arm], Some(PARTITION_LEASE_MS)),
            Layout::ArmsBehindLink { loss_percent, delay } => {
                let hosts = Hosts::around_this_host(&tag, &["l"])?;
                let at: std::net::SocketAddr = format!("{}:0", Hosts::router_addr(0)).parse()?;
                let relay = DelayRelay::start(at, ([127, 0, 0, 1], port).into(), delay, seed).context("starting the link's relay")?;
                hosts.lose(0, loss_percent).context("packet loss (is nftables installed?)")?;
                (Some(hosts), Some(relay), bank.arms.iter().map(|a| a.id).collect(), Some(LOSSY_LEASE_MS))
            }
        };
        let lease = |mut v: serde_json::Value| {
            if let Some(ms) = lease_ms {
                v["transport"] = serde_json::json!({ "link": { "tx": { "lease": ms } } });
            }
            v.to_string()
        };
        // Two routers: the second's endpoint, after the first's in every client's list.
        let second = match layout {
            Layout::TwoRouters => Some(format!(
                "tcp/127.0.0.1:{}",
                std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).context("a free port")?.port()
            )),
            _ => None,
        };
        let connect: Vec<&String> = std::iter::once(&endpoint).chain(second.as_ref()).collect();
        std::fs::write(&client_overlay, lease(serde_json::json!({ "connect": { "endpoints": connect }, "scouting": scouting })))?;
        let mut listen = vec![endpoint.clone()];
        let leaf = match (&hosts, &relay) {
            (Some(h), r) => {
                let router_side = match r {
                    Some(r) => format!("tcp/{}", r.addr()),
                    None => {
                        let e = format!("tcp/{}:{port}", Hosts::router_addr(0));
                        listen.push(e.clone());
                        e
                    }
                };
                let overlay = dir.join("leaf.json5");
                std::fs::write(&overlay, lease(serde_json::json!({ "connect": { "endpoints": [router_side] }, "scouting": scouting })))?;
                Some(Leaf { ns: h.leaf(0), overlay, prefix: format!("{prefix}leaf_"), arms: leaf_arms })
            }
            (None, _) => None,
        };
        std::fs::write(
            &router_overlay,
            lease(serde_json::json!({ "listen": { "endpoints": listen }, "connect": { "endpoints": [] }, "scouting": scouting })),
        )?;
        let mut common = Vec::new();
        if let Some(c) = config {
            common.extend(["--config".to_owned(), c.display().to_string()]);
        }
        if let Some(a) = arm_config {
            common.extend(["--arm-config".to_owned(), a.display().to_string()]);
        }
        let mut mine = bank.clone();
        mine.zenoh.overlay = Some(client_overlay.clone());
        // A test network (network namespaces, plain TCP), as the testbed's children.
        mine.zenoh.insecure = true;
        let procs = Processes::new(&dir);
        let mut b = Self {
            dir,
            exe: exe.to_owned(),
            common,
            client_overlay,
            procs,
            prefix,
            arms: bank.arms.iter().map(|a| a.id).collect(),
            bank: mine,
            status: None,
            started: Instant::now(),
            layout,
            leaf,
            hosts,
            relay,
        };
        b.spawn("router", &["router"], Some(&router_overlay))?;
        let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
        b.wait_for(Duration::from_secs(10), "the router to listen", |_| std::net::TcpStream::connect(addr).ok())?;
        if let Some(second) = &second {
            let overlay = b.dir.join("router-b.json5");
            let json =
                serde_json::json!({ "listen": { "endpoints": [second] }, "connect": { "endpoints": [endpoint] }, "scouting": scouting });
            std::fs::write(&overlay, json.to_string())?;
            b.spawn("router b", &["router"], Some(&overlay))?;
            let at: std::net::SocketAddr = second.trim_start_matches("tcp/").parse()?;
            b.wait_for(Duration::from_secs(10), "router b to listen", |_| std::net::TcpStream::connect(at).ok())?;
        }
        let session =
            crate::shared::deploy::open_transport(&b.bank, "faults", crate::shared::deploy::Patience::Within(Duration::from_secs(20)))?;
        b.status = Some(StatusClient::new(session, STATUS_TIMEOUT));
        if bank.transport.local == vinebank_config::LocalTransport::Iceoryx2 {
            b.spawn("gateway", &["gateway"], None)?;
            if b.leaf.is_some() {
                b.spawn_where("gateway apart", &["gateway"], None, true)?;
            }
        }
        b.spawn_coordinator()?;
        let report = b.dir.join("scene.json").display().to_string();
        let seed = seed.to_string();
        b.spawn("scene", &["scene", "--seed", &seed, "--report", &report], None)?;
        for a in b.arms.clone() {
            let id = a.to_string();
            let apart = b.leaf.as_ref().is_some_and(|l| l.arms.contains(&a));
            b.spawn_where(&format!("agent {a}"), &["agent", "--arm", &id, "--seed", &seed], None, apart)?;
        }
        b.started = Instant::now();
        Ok(b)
    }

    pub(super) fn spawn_coordinator(&mut self) -> Result<()> {
        self.spawn("coordinator", &["coordinator"], None)
    }

    pub(super) fn spawn(&mut self, name: &str, sub: &[&str], overlay: Option<&Path>) -> Result<()> {
        self.spawn_where(name, sub, overlay, false)
    }

    /// Starts a child on this host, or (`apart`) on the other host of a
    /// network scenario, with that host's overlay and iceoryx2 prefix.
    pub(super) fn spawn_where(&mut self, name: &str, sub: &[&str], overlay: Option<&Path>, apart: bool) -> Result<()> {
        let (mut cmd, default_overlay, prefix) = match self.leaf.as_ref().filter(|_| apart) {
            Some(l) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", &l.ns]).arg(&self.exe);
                (c, l.overlay.clone(), l.prefix.clone())
            }
            None => (Command::new(&self.exe), self.client_overlay.clone(), self.prefix.clone()),
        };
        cmd.args(sub).args(&self.common).arg("--zenoh-file").arg(overlay.unwrap_or(&default_overlay));
        self.procs.start(name, cmd, &prefix)?;
        Ok(())
    }

    pub(super) fn signal(&self, name: &str, signal: Signal) -> Result<()> {
        Ok(self.procs.signal(name, signal)?)
    }

    /// Reaps a child that was killed.
    pub(super) fn wait_child(&mut self, name: &str) {
        self.procs.reap(name);
    }

    pub(super) fn coordinator(&mut self) -> Option<CoordinatorStatusReport> {
        self.status.as_mut()?.coordinator()
    }

    pub(super) fn arm(&mut self, arm: u16) -> Option<ArmStatusReport> {
        self.status.as_mut()?.arm(arm)
    }

    /// Polls `check` every 20 ms until it gives a value.
    pub(super) fn wait_for<T>(&mut self, timeout: Duration, what: &str, mut check: impl FnMut(&mut Self) -> Option<T>) -> Result<T> {
        match poll_until(timeout, Duration::from_millis(20), || check(self)) {
            Some(v) => Ok(v),
            None => bail!("no {what} within {:.0} s (logs in {})", timeout.as_secs_f64(), self.dir.display()),
        }
    }

    /// Waits for the harvest to finish (or time out) and reads the book.
    pub(super) fn finish(mut self) -> Result<Harvest> {
        let end = self.wait_for(HARVEST_TIMEOUT, "finished harvest", |b| b.coordinator().filter(|s| s.finished)).or_else(|e| {
            say!("faults: {e:#}");
            self.coordinator().context("the coordinator's book at the timeout")
        })?;
        let elapsed_h = self.started.elapsed().as_secs_f64() / 3600.0;
        let lost = end.apples.iter().filter(|a| !a.state.is_final()).count() + end.apples_pending;
        self.terminate("scene");
        let report: vinebank_sim::SceneReport = std::fs::read_to_string(self.dir.join("scene.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .context("the scene's report")?;
        let double_picks = report.double_picks;
        // Picked apples from the catcher's side (the scene hears every
        // pick report): a restarted coordinator's book holds only the
        // apples it has heard of since.
        let picked = report.picked_by.len();
        let mut failures = BTreeMap::new();
        for a in end.apples.iter().filter(|a| a.state == AppleStateKind::Failed) {
            *failures.entry(a.reason.clone().unwrap_or_default()).or_insert(0) += 1;
        }
        let states = end.apples_by_state.into_iter().filter(|(_, n)| *n > 0).collect();
        Ok(Harvest { states, picked, lost, double_picks, apples_per_h: picked as f64 / elapsed_h, failures })
    }

    /// Runs `vinebank estop` (a press, or with `key` a release) against
    /// this bank, as an operator on the bank's side of the link would.
    pub(super) fn estop(&self, audit: &Path, key: Option<&Path>) -> Result<()> {
        let mut cmd = Command::new(&self.exe);
        // --insecure: the scenario's network is a test network (plain TCP), as its children's.
        cmd.arg("estop").arg("--insecure").args(&self.common).arg("--zenoh-file").arg(&self.client_overlay).arg("--audit-log").arg(audit);
        if let Some(k) = key {
            cmd.arg("--release").arg("--key").arg(k);
        }
        let out = cmd.output().context("running vinebank estop")?;
        if !out.status.success() {
            bail!("vinebank estop{}: {}", if key.is_some() { " --release" } else { "" }, String::from_utf8_lossy(&out.stderr));
        }
        Ok(())
    }

    /// SIGTERM, then SIGKILL after 5 s.
    pub(super) fn terminate(&mut self, name: &str) {
        let _ = self.procs.terminate(name, Duration::from_secs(5));
    }
}

impl Drop for Bank {
    fn drop(&mut self) {
        let mut names: Vec<String> = self.procs.names().into_iter().filter(|n| n.starts_with("agent")).collect();
        names.extend(["scene", "coordinator", "gateway apart", "gateway", "router", "router b"].map(str::to_owned));
        for n in names {
            self.terminate(&n);
        }
        // Whatever is left is killed, the prefixes' shared memory removed.
        self.procs = Processes::new(&self.dir);
        self.relay = None;
        self.hosts = None; // the namespaces and their links go
        // VINEBANK_FAULTS_KEEP=1 keeps each run's logs.
        if std::env::var_os("VINEBANK_FAULTS_KEEP").is_none() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
