//! The command line, as clap sees it.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// vinebank: a bank of soft-growing arms harvesting apples.
#[derive(Debug, Parser)]
#[command(name = "vinebank", version, about)]
pub struct Cli {
    /// Arm configuration (TOML). Default: the compiled-in config/arm.toml
    /// (for `sim`: the bank's arm file; this replaces it, the bank's overrides still apply).
    #[arg(long, global = true, value_name = "FILE")]
    pub arm_config: Option<PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The paper's kinematic model (eq. 1 and 2) and its inverse.
    Model {
        /// Which direction.
        #[command(subcommand)]
        direction: ModelCommand,
    },
    /// Run plant and controllers to one target and report how they settle.
    StepResponse(StepResponseArgs),
    /// Simulate a whole multi-arm harvest in one process.
    Sim(SimArgs),
    /// Benchmarks (simulation speed).
    Bench(BenchArgs),
    /// The paper's specification beside what the simulated arm measures.
    Spec {
        /// JSON on stdout: a list of {name, paper, simulated, unit}.
        #[arg(long)]
        json: bool,
    },
    /// One arm's agent over Zenoh: control loop, state, liveliness, watchdog.
    Agent(AgentArgs),
    /// The coordinator over Zenoh: assigns apples, re-plans on liveliness.
    Coordinator(CoordinatorArgs),
    /// The scene over Zenoh: row, platform and vision of the simulation.
    Scene(SceneArgs),
    /// The bank's Zenoh router (listens where `[zenoh] connect.endpoints` point).
    Router(DeployArgs),
    /// A host's gateway: joins its iceoryx2 processes to the bank's Zenoh (`[transport] local = "iceoryx2"`).
    Gateway(DeployArgs),
    /// Router, scene, coordinator and every agent as child processes; Ctrl-C stops them all.
    Up(UpArgs),
    /// Ask a running bank for the coordinator's (or one arm's) JSON status.
    Status(StatusArgs),
    /// Run the paper's sweeps on a real (or emulated) arm and write its fitted k, sag stiffness and speed law into an arm config.
    Calibrate(CalibrateArgs),
    /// One arm's board, emulated on a pseudo-terminal (the serial protocol, the plant, the tracker), with a real link's faults.
    Emulator(EmulatorArgs),
    /// Engage (or release) the emergency stop of a running bank.
    Estop(EstopArgs),
    /// Inject process faults (on loopback) and, as root, network faults (network namespaces) into banks of processes, N trials each, and print the fault table.
    Faults(FaultsArgs),
    /// Deployment benchmarks: control-loop jitter, state latency, coordinator capacity.
    BenchNet(BenchNetArgs),
    /// Join a running bank as a passive observer and record it for Rerun until Ctrl-C.
    Record(RecordArgs),
    /// The same seeded scenes through every planning policy, against each run's upper bounds.
    PlanBench(PlanBenchArgs),
    /// Re-plan latency of one coordinator core with many apples in view, and a detection burst's intake.
    BenchReplan(BenchReplanArgs),
}

/// `vinebank bench-replan ...`
#[derive(Debug, Args)]
pub struct BenchReplanArgs {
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

/// `vinebank plan-bench ...`
#[derive(Debug, Args)]
pub struct PlanBenchArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// How many scenes (seeds) to run.
    #[arg(long, default_value_t = 5)]
    pub scenes: usize,
    /// The first seed (scenes use consecutive seeds; the default is not one the policies were tuned on).
    #[arg(long, default_value_t = 100)]
    pub first_seed: u64,
    /// One policy, or `all` (greedy, hungarian, lookahead).
    #[arg(long, default_value = "all")]
    pub policy: String,
    /// The table as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also write one Rerun recording holding the first `--rrd-scenes`
    /// scenes of every policy, each under `runs/<policy>-<seed>/`, side by side.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Scenes per policy that go into the recording (the others still run).
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub rrd_scenes: usize,
    /// Frames per simulated second in the recording.
    #[arg(long, default_value_t = 10.0, value_name = "HZ")]
    pub rrd_rate_hz: f64,
}

/// `vinebank coordinator ...`
#[derive(Debug, Args)]
pub struct CoordinatorArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// At exit, write the harvest log (CSV, one row per detected apple) here, and a per-tree summary beside it.
    #[arg(long, value_name = "FILE")]
    pub harvest_log: Option<PathBuf>,
}

/// The bank config every deployment command reads.
#[derive(Debug, Args)]
pub struct DeployArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// A Zenoh JSON5 file laid over the bank's `[zenoh]` section: this
    /// process's credentials, or the router's access control (see
    /// `config/secure/`).
    #[arg(long, value_name = "FILE")]
    pub zenoh_file: Option<PathBuf>,
}

/// `vinebank agent ...`
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm of the bank.
    #[arg(long)]
    pub arm: u16,
    /// The arm driver: `sim` (the simulated arm), or
    /// `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]` (a real arm's
    /// board, or the firmware emulator's pty; default 921600 baud, 200 Hz
    /// link rate, 100 ms watchdog). See docs/serial-protocol.md.
    #[arg(long, default_value = "sim", value_parser = parse_driver)]
    pub driver: vinebank_node::DriverSpec,
    /// Noise seed of the simulated arm.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn parse_driver(s: &str) -> Result<vinebank_node::DriverSpec, String> {
    s.parse()
}

/// `vinebank calibrate ...`
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The bank (for the arm's mount and config, and the bus its tracker uses).
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm.
    #[arg(long)]
    pub arm: u16,
    /// The arm's board: `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]`.
    #[arg(long, value_parser = parse_driver)]
    pub driver: vinebank_node::DriverSpec,
    /// Where to write the calibrated arm config (the input arm config with
    /// the fitted values in place).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Print the fit as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `vinebank emulator ...`
#[derive(Debug, Args)]
pub struct EmulatorArgs {
    /// The bank (for the arm's plant, and the bus its scene and tracker use).
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm's board.
    #[arg(long)]
    pub arm: u16,
    /// Path to link to the pseudo-terminal the board answers on (the
    /// agent's `--driver serial:PATH`).
    #[arg(long, value_name = "PATH")]
    pub pty: PathBuf,
    /// The board's watchdog: no valid frame for this long and it holds, ms.
    #[arg(long, default_value_t = 100)]
    pub watchdog_ms: u16,
    /// Probability that each byte, either way, is lost.
    #[arg(long, default_value_t = 0.0)]
    pub drop_bytes: f64,
    /// Probability that each byte, either way, has a bit flipped.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt_bytes: f64,
    /// The board stalls (no frames in or out) at this time after start, s...
    #[arg(long, value_name = "S")]
    pub stall_at: Option<f64>,
    /// ...for this long, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub stall_for: f64,
    /// The board restarts at this time after start, s.
    #[arg(long, value_name = "S")]
    pub reset_at: Option<f64>,
    /// The board's hardware stop is pressed at this time after start, s...
    #[arg(long, value_name = "S")]
    pub estop_at: Option<f64>,
    /// ...for this long, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub estop_for: f64,
    /// Play no tracker: the agent then estimates its tip from the encoders.
    #[arg(long)]
    pub no_tracker: bool,
    /// The protocol version the board's frames carry (another one tests a mismatch).
    #[arg(long, default_value_t = vinebank_serial::PROTOCOL_VERSION)]
    pub protocol_version: u8,
    /// Plant noise and fault draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `vinebank scene ...`
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Row seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// At exit, write what the scene saw (every pick report) as JSON.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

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
    pub scenario: Vec<crate::faults_cmd::Scenario>,
    /// Seed of the scene and of the fault moments.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The fault comes at a random moment up to this long after the first pick, s.
    #[arg(long, default_value_t = 8.0)]
    pub spread_s: f64,
    /// JSON on stdout: a list of {scenario, trials, detect_p50_ms, detect_max_ms,
    /// recover_p50_ms, recover_max_ms, apples_lost, double_picks, throughput_ratio}.
    #[arg(long)]
    pub json: bool,
}

/// `vinebank status ...`
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// One arm's status instead of the coordinator's.
    #[arg(long)]
    pub arm: Option<u16>,
    /// How long to wait for an answer, ms.
    #[arg(long, default_value_t = 3000)]
    pub timeout_ms: u64,
}

/// `vinebank estop ...`
#[derive(Debug, Args)]
pub struct EstopArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Release the stop instead of engaging it.
    #[arg(long)]
    pub release: bool,
    /// Why (logged by the arms).
    #[arg(long, default_value = "operator")]
    pub reason: String,
}

/// `vinebank bench-net ...`
#[derive(Debug, Args)]
pub struct BenchNetArgs {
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

/// `vinebank model ...`
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Motor angles -> pitch, rotation, sector. Prints JSON.
    Forward {
        /// Motor angles 1,2,3 in degrees (one must be 0).
        #[arg(long, value_name = "A,B,C", value_parser = triple, allow_hyphen_values = true)]
        phi_deg: [f64; 3],
        /// Model coefficient (default: from the arm config).
        #[arg(long, allow_hyphen_values = true)]
        k: Option<f64>,
    },
    /// Pitch and rotation -> motor angles of the sector's two motors. Prints JSON.
    Inverse {
        /// Pitch alpha, degrees (0..90).
        #[arg(long, allow_hyphen_values = true)]
        pitch_deg: f64,
        /// Rotation theta, degrees.
        #[arg(long, allow_hyphen_values = true)]
        rotation_deg: f64,
        /// Model coefficient (default: from the arm config).
        #[arg(long, allow_hyphen_values = true)]
        k: Option<f64>,
    },
}

/// `vinebank sim ...`
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Bank configuration (TOML). Default: the compiled-in config/bank-4.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Without --config: lay N arms out on the default frame.
    #[arg(long, value_name = "N")]
    pub arms: Option<usize>,
    /// Scene and noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this much simulated time (default: when the platform has passed the row).
    #[arg(long, allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Platform driving speed, m/s (default: from the config).
    #[arg(long)]
    pub platform_speed_mps: Option<f64>,
    /// Planning policy: greedy, hungarian, lookahead or best (default: the config's `[coordinator] policy`).
    #[arg(long, value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(vinebank_config::POLICY_NAMES))]
    pub policy: Option<String>,
    /// Pace the simulation to the wall clock (for watching it live).
    #[arg(long)]
    pub realtime: bool,
    /// Write the report as JSON.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Write the harvest log (CSV, one row per detected apple) here, and a per-tree summary beside it (`<stem>-trees.csv`).
    #[arg(long, value_name = "FILE")]
    pub harvest_log: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Where the Rerun view goes (none: no recording).
    #[command(flatten)]
    pub view: ViewArgs,
}

/// Where a Rerun recording goes (`sim` and `record`).
#[derive(Debug, Args, Clone)]
pub struct ViewArgs {
    /// Write a Rerun recording (.rrd); open it with `rerun FILE`.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Start a Rerun viewer here and stream to it (needs `rerun` on the PATH).
    #[arg(long, conflicts_with_all = ["rrd", "connect"])]
    pub spawn: bool,
    /// Stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL", conflicts_with = "rrd")]
    pub connect: Option<String>,
    /// Frames per second of the view (bodies, targets, plots), in simulated time for `sim`.
    #[arg(long, default_value_t = 30.0)]
    pub view_rate_hz: f64,
}

/// `vinebank record ...`
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Where the recording goes (--rrd, --connect or --spawn).
    #[command(flatten)]
    pub view: ViewArgs,
    /// Seconds between flushes of the recording to its sink (the file is valid up to the last one).
    #[arg(long, default_value_t = 1.0)]
    pub flush_s: f64,
    /// Stop once the coordinator says the harvest is finished.
    #[arg(long)]
    pub exit_when_done: bool,
}

/// `vinebank bench ...`
#[derive(Debug, Args)]
pub struct BenchArgs {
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

/// `vinebank step-response ...`
#[derive(Debug, Args)]
pub struct StepResponseArgs {
    /// Target in the arm frame, metres.
    #[arg(long, value_name = "X,Y,Z", value_parser = triple, allow_hyphen_values = true)]
    pub target: [f64; 3],
    /// PID alone, without the model feedforward (same gains).
    #[arg(long)]
    pub no_feedforward: bool,
    /// Arm pressure, psi (default: the operating pressure).
    #[arg(long)]
    pub pressure_psi: Option<f64>,
    /// How long to run, seconds.
    #[arg(long, default_value_t = 6.0)]
    pub duration_s: f64,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (every 10 ms) as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

/// Parses `A,B,C` into three finite numbers.
fn triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got {}", parts.len()));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.parse::<f64>().map_err(|_| format!("{p:?} is not a number"))?;
        if !o.is_finite() {
            return Err(format!("{p:?} is not a finite number"));
        }
    }
    Ok(out)
}
