//! A bank of `vinebank` processes for tests: its own router on a free
//! loopback port, a config copied from a fixture with that port, its own
//! iceoryx2 prefix (the processes of one "host" meet there; a gateway joins
//! them to Zenoh), children killed and their files removed when the test
//! ends, and a Zenoh client to ask them for status.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use vinebank_msg::{AppleStateKind, ArmStatusReport, CoordinatorStatusReport};
use vinebank_testbed::{Processes, StatusClient, poll_until};
use vinebank_zenoh::{ZenohTransport, free_port, loopback_section, zenoh_config};

/// A running bank of processes.
pub struct Deployment {
    /// The children (dropped before the folder their logs are in).
    procs: Processes,
    dir: tempfile::TempDir,
    config: PathBuf,
    bank: String,
    port: u16,
    client: Option<StatusClient>,
    /// The iceoryx2 prefix of the test's one host (others get their own).
    prefix: String,
    /// Credentials of the test's own client (a secure bank's), if any.
    credentials: Option<PathBuf>,
    /// The link's protocol: `tcp`, or `tls` after [`Deployment::use_tls`].
    link: &'static str,
}

/// The environment variable that gives a process its iceoryx2 prefix.
pub use vinebank_iceoryx2::PREFIX_ENV;

/// The test operator's key file in a deployment's temp dir.
const OPERATOR_KEY: &str = "operator.key";

impl Deployment {
    /// A bank from `config/<fixture>` on a router port of its own,
    /// with `patch` (TOML text) appended to the config.
    ///
    /// # Panics
    /// If the fixture cannot be read or the temp dir made.
    #[must_use]
    pub fn new(fixture: &str, patch: &str) -> Self {
        let port = free_port().expect("a free port");
        let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../config").join(fixture)).expect("fixture");
        let bank = format!("t{}-{port}", std::process::id());
        // The bank's own name (the first top-level `name = ...` line) becomes the test's.
        let text = text.replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"));
        let text = match text.lines().find(|l| l.starts_with("name = \"")) {
            Some(line) => text.replacen(line, &format!("name = \"{bank}\""), 1),
            None => text,
        };
        let dir = tempfile::tempdir().expect("temp dir");
        let config = dir.path().join("bank.toml");
        // The test's operator: its key in the temp dir, its public half in the config.
        let operator = vinebank_msg::samples::operator_secret();
        std::fs::write(dir.path().join(OPERATOR_KEY), operator.to_hex()).expect("write the operator key");
        let operators = format!("[[operators]]\nname = \"test-operator\"\npublic_key = \"{}\"\n", operator.public_hex());
        std::fs::write(&config, format!("{text}\n{patch}\n\n{operators}")).expect("write config");
        let prefix = format!("vbt{}_{port}_", std::process::id());
        // A `vinebank up` started by the test itself shares the prefix:
        // its files go at the end too.
        let mut procs = Processes::new(dir.path());
        procs.clean_prefix_at_end(&prefix);
        Self { procs, dir, config, bank, port, client: None, prefix, credentials: None, link: "tcp" }
    }

    /// The iceoryx2 prefix of the deployment's (first) host.
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Whether the bank's processes talk over iceoryx2 (and need a gateway).
    #[must_use]
    pub fn local_is_iceoryx2(&self) -> bool {
        vinebank_config::BankConfig::load(&self.config).is_ok_and(|b| b.transport.local == vinebank_config::LocalTransport::Iceoryx2)
    }

    /// The config file the processes read.
    #[must_use]
    pub fn config(&self) -> &Path {
        &self.config
    }

    /// The bank's name (unique to this deployment).
    #[must_use]
    pub fn bank(&self) -> &str {
        &self.bank
    }

    /// The router's port.
    #[must_use]
    pub fn port(&self) -> u16 {
        self.port
    }

    /// A file in the deployment's temp dir.
    #[must_use]
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Starts `vinebank <args> --config <config>` as `name`, its stderr to `<name>.log`.
    ///
    /// # Panics
    /// If the process cannot start.
    pub fn spawn(&mut self, name: &str, args: &[&str]) {
        let config = self.config.clone();
        self.spawn_with(name, args, &[], &config);
    }

    /// As [`Self::spawn`], prefixed with a wrapper command (e.g. `ip netns
    /// exec NS`) and reading another config file.
    ///
    /// # Panics
    /// If the process cannot start.
    pub fn spawn_with(&mut self, name: &str, args: &[&str], wrapper: &[&str], config: &Path) {
        let prefix = self.prefix.clone();
        self.spawn_on(name, args, wrapper, config, &prefix);
    }

    /// As [`Self::spawn_with`], on a host of its own: iceoryx2 prefix `prefix`.
    ///
    /// # Panics
    /// If the process cannot start.
    pub fn spawn_on(&mut self, name: &str, args: &[&str], wrapper: &[&str], config: &Path, prefix: &str) {
        self.spawn_full(name, args, wrapper, config, prefix, &[]);
    }

    /// As [`Self::spawn`], with extra environment variables (a skewed clock, say).
    ///
    /// # Panics
    /// If the process cannot start.
    pub fn spawn_env(&mut self, name: &str, args: &[&str], env: &[(&str, &str)]) {
        let (config, prefix) = (self.config.clone(), self.prefix.clone());
        self.spawn_full(name, args, &[], &config, &prefix, env);
    }

    fn spawn_full(&mut self, name: &str, args: &[&str], wrapper: &[&str], config: &Path, prefix: &str, env: &[(&str, &str)]) {
        let bin = crate::vinebank_bin();
        let mut cmd = if let Some((first, rest)) = wrapper.split_first() {
            let mut c = Command::new(first);
            c.args(rest).arg(&bin);
            c
        } else {
            Command::new(&bin)
        };
        cmd.args(args).arg("--config").arg(config).envs(env.iter().copied());
        self.procs.start(name, cmd, prefix).unwrap_or_else(|e| panic!("{}", crate::error_chain(&e)));
    }

    /// The process id of child `name`, if it was started.
    #[must_use]
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.procs.pid(name)
    }

    /// Starts the router and waits until it accepts connections.
    ///
    /// # Panics
    /// If it does not listen within 20 s.
    pub fn start_router(&mut self) {
        self.spawn("router", &["router"]);
        let addr: std::net::SocketAddr = format!("127.0.0.1:{}", self.port).parse().expect("address");
        wait_until(Duration::from_secs(20), "the router listens", || std::net::TcpStream::connect(addr).is_ok().then_some(()));
        if self.local_is_iceoryx2() {
            self.spawn("gateway", &["gateway"]);
        }
    }

    /// Router and a coordinator with no scene or agents; returns its first status.
    pub fn start_coordinator_alone(&mut self) -> CoordinatorStatusReport {
        self.start_router();
        self.spawn("coordinator", &["coordinator"]);
        self.wait_for_coordinator(Duration::from_secs(20), "the coordinator", |s| Some(s.clone()))
    }

    /// Router, coordinator (harvest log to `harvest.csv` at exit), scene
    /// (report to `scene.json`) and every arm's agent.
    pub fn start_all(&mut self, arms: &[u16]) {
        self.start_router();
        self.start_bank(arms);
    }

    /// Starts the coordinator, the scene and the agents of `arms` (the
    /// router, and the gateway where one is needed, must be running).
    pub fn start_bank(&mut self, arms: &[u16]) {
        let log = self.file("harvest.csv").display().to_string();
        self.spawn("coordinator", &["coordinator", "--harvest-log", &log]);
        let report = self.file("scene.json").display().to_string();
        self.spawn("scene", &["scene", "--report", &report]);
        for a in arms {
            let id = a.to_string();
            self.spawn(&format!("agent {a}"), &["agent", "--arm", &id]);
        }
    }

    /// Starts arm `arm` as a real arm would run: its board emulated on a
    /// pty (`vinebank emulator`, with `emulator_args`, as `emulator <arm>`)
    /// and its agent on that pty (`--driver serial:<pty><driver_settings>`,
    /// as `agent <arm>`). Returns the pty link's path.
    ///
    /// # Panics
    /// If the emulator does not make its pty within 20 s.
    pub fn start_serial_arm(&mut self, arm: u16, emulator_args: &[&str], driver_settings: &str) -> PathBuf {
        let id = arm.to_string();
        let pty = self.file(&format!("arm-{arm}.tty"));
        let pty_s = pty.display().to_string();
        let mut args = vec!["emulator", "--arm", &id, "--pty", &pty_s];
        args.extend_from_slice(emulator_args);
        self.spawn(&format!("emulator {arm}"), &args);
        wait_until(Duration::from_secs(20), "the emulator's pty", || std::fs::symlink_metadata(&pty).is_ok().then_some(()));
        let driver = format!("serial:{pty_s}{driver_settings}");
        self.spawn(&format!("agent {arm}"), &["agent", "--arm", &id, "--driver", &driver]);
        pty
    }

    /// The scene's report (`scene.json`, written when the scene stops).
    ///
    /// # Panics
    /// If it is missing or not a scene report.
    #[must_use]
    pub fn scene_report(&self) -> vinebank_sim::SceneReport {
        let text = std::fs::read_to_string(self.file("scene.json")).unwrap_or_else(|e| panic!("scene report: {e}\n{}", self.logs()));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("scene report JSON: {e}\n{text}"))
    }

    /// The bookkeeping guarantees of a finished harvest: every apple in a
    /// final state, each picked apple picked once (by the scene's count),
    /// by the arm the coordinator's book names. The scene must have stopped.
    ///
    /// # Panics
    /// If one does not hold.
    pub fn check_book(&self, s: &CoordinatorStatusReport) {
        for a in &s.apples {
            assert!(a.state.is_final(), "apple {} ends {}: {s:?}", a.apple.0, a.state);
        }
        let r = self.scene_report();
        assert_eq!(r.double_picks, 0, "{r:?}");
        for (apple, arms) in &r.picked_by {
            assert_eq!(arms.len(), 1, "apple {apple} picked more than once: {r:?}");
        }
        for a in s.apples.iter().filter(|a| a.state == AppleStateKind::Picked) {
            let by =
                r.picked_by.get(&a.apple.0).unwrap_or_else(|| panic!("apple {} picked in the book, not in the scene: {r:?}", a.apple.0))[0];
            assert_eq!(Some(by), a.arm.map(|x| x.0), "apple {}", a.apple.0);
        }
    }

    /// Waits for a child to exit by itself; its status, or None after `timeout`.
    ///
    /// # Panics
    /// If there is no such child.
    pub fn wait_exit(&mut self, name: &str, timeout: Duration) -> Option<std::process::ExitStatus> {
        assert!(self.procs.has(name), "no child {name}");
        self.procs.wait_exit(name, timeout)
    }

    /// SIGKILLs a child (no clean-up: a crash).
    ///
    /// # Panics
    /// If there is no such child.
    pub fn kill(&mut self, name: &str) {
        assert!(self.procs.kill(name), "no child {name}");
    }

    /// SIGTERMs a child and waits for it; returns whether it exited cleanly.
    ///
    /// # Panics
    /// If there is no such child.
    pub fn terminate(&mut self, name: &str) -> bool {
        self.procs.terminate(name, Duration::from_secs(20)).unwrap_or_else(|| panic!("no child {name}"))
    }

    /// The child's log so far.
    #[must_use]
    pub fn log(&self, name: &str) -> String {
        self.procs.log(name)
    }

    /// Every log, for failure messages.
    #[must_use]
    pub fn logs(&self) -> String {
        self.procs.logs()
    }

    /// The last `lines` lines of every log, for failure messages.
    #[must_use]
    pub fn log_tails(&self, lines: usize) -> String {
        self.procs.log_tails(lines)
    }

    fn client(&mut self) -> &mut StatusClient {
        if self.client.is_none() {
            let credentials = self.credentials.clone();
            let session = self.open_client(credentials.as_deref()).expect("open a client session");
            self.client = Some(StatusClient::new(session, Duration::from_millis(500)));
        }
        self.client.as_mut().expect("just opened")
    }

    /// From now on the test's own client (status queries, test traffic)
    /// lays the Zenoh file `file` over its loopback section: credentials,
    /// or more routers to fail over to (call before the first query).
    pub fn use_client_overlay(&mut self, file: &Path) {
        self.credentials = Some(file.to_owned());
        self.client = None;
    }

    /// From now on the bank's processes (and the test's own client) reach
    /// the router over TLS on the same loopback port: the config's
    /// endpoint becomes `tls/127.0.0.1:PORT` (call before starting any).
    ///
    /// # Panics
    /// If the config cannot be rewritten.
    pub fn use_tls(&mut self) {
        let text = std::fs::read_to_string(&self.config).expect("read config");
        let tcp = format!("tcp/127.0.0.1:{}", self.port);
        assert!(text.contains(&tcp), "the config names no {tcp}");
        std::fs::write(&self.config, text.replace(&tcp, &format!("tls/127.0.0.1:{}", self.port))).expect("write config");
        self.link = "tls";
        self.client = None;
    }

    /// Another client session of this bank, with the credentials file
    /// `credentials` laid over the loopback section (none: no credentials).
    ///
    /// # Errors
    /// Zenoh's, as text, if the session cannot be opened (refused, say).
    pub fn open_client(&self, credentials: Option<&Path>) -> Result<ZenohTransport, String> {
        self.open_client_over(self.link, credentials)
    }

    /// As [`Self::open_client`], over the link protocol `link` (`tcp`,
    /// `tls`) whatever the bank's.
    ///
    /// # Errors
    /// Zenoh's, as text, if the session cannot be opened (refused, say).
    pub fn open_client_over(&self, link: &str, credentials: Option<&Path>) -> Result<ZenohTransport, String> {
        let mut section = loopback_section(self.port);
        let endpoint = toml::Value::Array(vec![format!("{link}/127.0.0.1:{}", self.port).into()]);
        if let Some(connect) = section.settings.get_mut("connect").and_then(toml::Value::as_table_mut) {
            connect.insert("endpoints".into(), endpoint);
        }
        section.overlay = credentials.map(Path::to_owned);
        let config = zenoh_config(&section, vinebank_zenoh::Role::AsConfigured).map_err(|e| crate::error_chain(&e))?;
        ZenohTransport::open(config, &self.bank).map_err(|e| crate::error_chain(&e))
    }

    /// A Zenoh client of this bank (for publishing test traffic).
    pub fn transport(&mut self) -> &mut ZenohTransport {
        self.client().transport()
    }

    /// The test operator's signing key (its public half is in the config).
    #[must_use]
    pub fn operator_key(&self) -> PathBuf {
        self.dir.path().join(OPERATOR_KEY)
    }

    /// The audit log `vinebank estop` writes in this deployment.
    #[must_use]
    pub fn audit_log(&self) -> PathBuf {
        self.dir.path().join("estop-audit.jsonl")
    }

    /// `vinebank estop [--release --key KEY]` against this bank, as an
    /// operator runs it (not run yet: add arguments, then `output()`).
    #[must_use]
    pub fn estop_command(&self, release: bool) -> Command {
        let mut cmd = Command::new(crate::vinebank_bin());
        cmd.arg("estop").arg("--audit-log").arg(self.audit_log());
        if release {
            cmd.arg("--release").arg("--key").arg(self.operator_key());
        }
        cmd.arg("--config").arg(&self.config);
        cmd
    }

    /// `vinebank estop [--release]` against this bank, as an operator runs it.
    ///
    /// # Panics
    /// If the command fails.
    pub fn estop(&self, release: bool) {
        let out = self.estop_command(release).output().expect("run estop");
        assert!(out.status.success(), "estop: {}", String::from_utf8_lossy(&out.stderr));
    }

    /// The coordinator's status, if it answers.
    pub fn coordinator_status(&mut self) -> Option<CoordinatorStatusReport> {
        self.client().coordinator()
    }

    /// One arm's status, if its agent answers.
    pub fn arm_status(&mut self, arm: u16) -> Option<ArmStatusReport> {
        self.client().arm(arm)
    }

    /// Waits (asking the coordinator every 100 ms) until `f` of its status gives a value.
    ///
    /// # Panics
    /// On timeout, with every log.
    pub fn wait_for_coordinator<T>(
        &mut self,
        timeout: Duration,
        what: &str,
        mut f: impl FnMut(&CoordinatorStatusReport) -> Option<T>,
    ) -> T {
        let deadline = Instant::now() + timeout;
        let mut last = None;
        loop {
            if let Some(s) = self.coordinator_status() {
                if let Some(v) = f(&s) {
                    return v;
                }
                last = Some(s);
            }
            if Instant::now() > deadline {
                panic!("timed out waiting for {what}; last status: {last:?}\n{}", self.logs());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        // A test that failed says what its processes said (the temp dir goes with it).
        if std::thread::panicking() {
            eprintln!("the deployment's logs (last 60 lines of each):\n{}", self.log_tails(60));
        }
        self.client = None;
        // The children go with `procs`, killed, their shared memory removed.
    }
}

pub use vinebank_testbed::{signal, stop_within};

/// A `vinebank up` under test: stopped with its children if the test fails
/// half-way (SIGINT, then SIGKILL to its process group: start it with
/// `process_group(0)` so that whatever is left of it goes with it).
pub struct UpGuard(pub Child);

impl Drop for UpGuard {
    fn drop(&mut self) {
        signal(&self.0, nix::sys::signal::Signal::SIGINT);
        stop_within(&mut self.0, Duration::from_secs(20));
        if let Ok(pid) = i32::try_from(self.0.id()) {
            let group = nix::unistd::Pid::from_raw(pid);
            let _ = nix::sys::signal::killpg(group, nix::sys::signal::Signal::SIGKILL);
            // The bank's files are removed after this: wait (a while) until
            // no process of the group is left to make one.
            let _ = poll_until(Duration::from_secs(5), Duration::from_millis(20), || {
                nix::sys::signal::killpg(group, None).is_err().then_some(())
            });
        }
    }
}

/// Polls `f` every 50 ms until it gives a value.
///
/// # Panics
/// On timeout.
pub fn wait_until<T>(timeout: Duration, what: &str, f: impl FnMut() -> Option<T>) -> T {
    poll_until(timeout, Duration::from_millis(50), f).unwrap_or_else(|| panic!("timed out waiting until {what}"))
}
