//! `config/bank-*.toml`: the bank, its arms on the platform, the row, the
//! platform's motion and the coordinator's settings.

use crate::arm::{ArmConfig, EMBEDDED_NAME, key_name, parse_toml};
use crate::error::ConfigError;
use crate::tuning::{COLUMN_SPACING_M, DEFAULT_ACCEL_MPS2, ROW_HEIGHTS_M, ROW_TOLERANCE_M};
use crate::validate::Checker;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use vinebank_model::{ArmMount, CatchSurface, Catcher, ReleasePlanner};
use vinebank_scene::{OrchardParams, PlatformMode, PlatformParams, VisionParams};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct BankFile {
    name: String,
    #[serde(default)]
    arm_config: Option<PathBuf>,
    state_rate_hz: f64,
    heartbeat_period_s: f64,
    #[serde(default)]
    arm_overrides: Option<toml::Table>,
    arms: Vec<ArmEntry>,
    orchard: OrchardParams,
    vision: VisionParams,
    platform: PlatformFile,
    coordinator: CoordinatorSettings,
    deploy: DeploySettings,
    #[serde(default)]
    transport: TransportSettings,
    #[serde(default)]
    zenoh: Option<toml::Table>,
    #[serde(default)]
    catcher: Option<CatcherSettings>,
    #[serde(default)]
    operators: Vec<OperatorEntry>,
}

/// `[[operators]]`: one person (or tool) who may release the bank's
/// emergency stops, by the public half of an Ed25519 key (`vinebank
/// operator-key` makes one). No entry: a stop is lifted only by restarting
/// every process of the bank.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct OperatorEntry {
    /// Names the key in each release (and in the audit log).
    name: String,
    /// The public key, 64 hex digits.
    public_key: String,
}

/// The belts the guide and the measurements use: 0.3 m largest drop, each
/// row's belt 0.6 m under its collars, 5 cm short of the canopy face.
pub const BELTS_UNDER_THE_ROWS: CatcherSettings = CatcherSettings { max_drop_m: 0.3, below_collars_m: 0.6, clear_of_canopy_m: 0.05 };

/// `[catcher]`: a padded catching belt under each row of arms, onto which
/// a picked fruit is dropped as soon as it is over the belt within the
/// largest drop (absent: each fruit is reeled back to a catcher under the
/// collar, `sequencer.release_length_m`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatcherSettings {
    /// The highest a fruit may fall onto the padding without bruising, m.
    pub max_drop_m: f64,
    /// Each row's belt lies this far below the row's collars, m.
    pub below_collars_m: f64,
    /// And ends this far short of the canopy face, m (the fruit is out of
    /// the canopy before it is let go).
    pub clear_of_canopy_m: f64,
}

/// Which transport carries the traffic between processes of one host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LocalTransport {
    /// iceoryx2 shared memory; one gateway per host alone speaks Zenoh.
    #[default]
    Iceoryx2,
    /// Zenoh for everything (every process a Zenoh client of the router).
    Zenoh,
}

/// `[transport]`: how processes reach each other.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransportSettings {
    /// Same-host traffic: `"iceoryx2"` (the default) or `"zenoh"`.
    pub local: LocalTransport,
    /// iceoryx2's file prefix: the processes of one host share it, two
    /// hosts (or tests) on one machine take two. The environment variable
    /// `VINEBANK_ICEORYX2_PREFIX` overrides it for one process.
    pub iceoryx2_prefix: String,
    /// The largest message any transport of the bank carries, bytes: Zenoh's
    /// `transport.link.rx.max_message_size` (unless the `[zenoh]` section
    /// sets it) and the iceoryx2 bus's reassembly bound. A larger message is
    /// refused by its sender with an error, and counted by an iceoryx2
    /// reader. Default 16 MiB: a 50,000-apple detections message (the
    /// coordinator's limit) is under 3 MB as JSON.
    pub max_message_bytes: u64,
    /// How long an iceoryx2 reader keeps joining a message whose fragments
    /// stopped coming, ms (unset: the bus's own bound, 5 s). An abandoned
    /// message is counted (`abandoned`).
    pub fragment_max_age_ms: Option<u64>,
    /// Publishers an iceoryx2 reader keeps a sequence number, or a message
    /// being joined, for (unset: the bus's own, 128); the longest unheard
    /// goes first.
    pub publishers_tracked: Option<u32>,
    /// Bytes of samples a Zenoh session's inbox holds before its process
    /// takes them (unset: 64 MiB); past it a sample is dropped and counted
    /// (`inbox_full`), a stop and its release never are. At least
    /// `max_message_bytes`.
    pub inbox_max_bytes: Option<u64>,
    /// Samples a Zenoh session's inbox holds, whatever their size (unset:
    /// 65,536, ten seconds of a 16-arm bank's traffic).
    pub inbox_max_samples: Option<u64>,
}

/// [`TransportSettings::max_message_bytes`] when a bank file does not say.
pub const DEFAULT_MAX_MESSAGE_BYTES: u64 = 16 << 20;

impl Default for TransportSettings {
    fn default() -> Self {
        Self {
            local: LocalTransport::default(),
            iceoryx2_prefix: "vinebank_".into(),
            max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
            fragment_max_age_ms: None,
            publishers_tracked: None,
            inbox_max_bytes: None,
            inbox_max_samples: None,
        }
    }
}

/// `[deploy]`: settings of the distributed deployment (agent, coordinator
/// and scene processes).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeploySettings {
    /// With no coordinator heartbeat for this long an agent aborts its pick
    /// and holds retracted, s.
    pub coordinator_watchdog_s: f64,
    /// How often agents refresh their status answers, s (the coordinator
    /// builds its answer when a query waits).
    pub status_period_s: f64,
    /// How often the scene republishes where the apples really are, s.
    pub apple_truth_period_s: f64,
    /// Run each agent's control thread with real-time (FIFO) scheduling
    /// where the process may (root or CAP_SYS_NICE); normal priority otherwise.
    pub realtime_control: bool,
}

/// `[zenoh]`: passed through to Zenoh's own configuration. Keys are Zenoh's
/// (`mode`, `connect.endpoints`, `scouting.multicast.enabled`, ...), except
/// `file`, which names a Zenoh JSON5 file (relative to the bank file) to start from.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohSection {
    /// The bank file the section came from (for errors).
    pub origin: PathBuf,
    /// A Zenoh JSON5 file to start from, resolved.
    pub file: Option<PathBuf>,
    /// The other keys, as written.
    pub settings: toml::Table,
    /// A Zenoh JSON5 file laid over the result, key by key: this process's
    /// own credentials, or the router's access control (`--zenoh-file`;
    /// never read from the bank file, whose section all processes share).
    pub overlay: Option<PathBuf>,
    /// Run off loopback without TLS and credentials (`--insecure`; never
    /// read from the bank file).
    pub insecure: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmEntry {
    id: u16,
    position_m: [f64; 3],
    yaw_deg: f64,
    #[serde(default)]
    elevation_deg: f64,
    #[serde(default)]
    roll_deg: f64,
    #[serde(default)]
    overrides: Option<toml::Table>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlatformFile {
    mode: PlatformMode,
    speed_mps: f64,
    stop_spacing_m: f64,
    dwell_s: f64,
    start_x_m: f64,
    end_x_m: f64,
    odometry_rate_hz: f64,
    #[serde(default = "default_accel_mps2")]
    accel_mps2: f64,
}

/// A drive that takes half a second to reach 0.25 m/s, m/s^2 (when a bank
/// file does not say).
fn default_accel_mps2() -> f64 {
    DEFAULT_ACCEL_MPS2
}

/// `[coordinator]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinatorSettings {
    /// How long a pick takes, for window feasibility, s.
    pub cycle_estimate_s: f64,
    /// An apple must stay in reach this far along the path to be started, m.
    pub min_window_left_m: f64,
    /// Failed attempts after which an apple is given up.
    pub max_failures: u32,
    /// Re-plan after the platform moved this far, m.
    pub replan_distance_m: f64,
    /// How often the coordinator polls and plans, s.
    pub period_s: f64,
    /// The planning policy, one of [`POLICY_NAMES`].
    pub policy: String,
    /// Interference rule: every body two picks at once take (the arm's
    /// sagging body reaching, pulling, carrying) stays this far from the
    /// other's, centre line to centre line, m; 0 turns the rule off.
    pub interference_gap_m: f64,
    /// An arm whose clock is further than this from the coordinator's (as
    /// its heartbeats show) is not planned with, ms. Absent: 50 ms (2.5 cm
    /// of platform travel at 0.5 m/s, half the grasp radius).
    #[serde(default = "default_max_clock_offset_ms")]
    pub max_clock_offset_ms: f64,
    /// A detections message with more apples than this is refused whole
    /// (counted and logged: one vision credential must not queue tens of
    /// millions of window searches). Absent: 50,000, five times the
    /// largest burst the tests and `bench replan` send.
    #[serde(default = "default_max_apples_per_message")]
    pub max_apples_per_message: u32,
    /// Detections waiting for their window search, at most; an apple past
    /// it is refused (counted). Absent: 100,000.
    #[serde(default = "default_max_pending_detections")]
    pub max_pending_detections: u32,
    /// Apples in the book (every state, finished ones included) and
    /// waiting, at most; an apple past it is refused (counted). Absent:
    /// 250,000 (a 40 m row holds a few hundred; a day's rows, thousands).
    #[serde(default = "default_max_book_apples")]
    pub max_book_apples: u32,
}

fn default_max_clock_offset_ms() -> f64 {
    50.0
}

fn default_max_apples_per_message() -> u32 {
    50_000
}

fn default_max_pending_detections() -> u32 {
    100_000
}

fn default_max_book_apples() -> u32 {
    250_000
}

/// The planning policies `[coordinator] policy` and `--policy` accept
/// (`best` is the recommended one; see the coordinator's `policy` module).
pub const POLICY_NAMES: [&str; 4] = ["greedy", "hungarian", "lookahead", "best"];

/// One arm of the bank, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct BankArm {
    /// Its id.
    pub id: u16,
    /// Where it sits.
    pub mount: ArmMount,
    /// Its parameters, overrides applied.
    pub config: ArmConfig,
}

/// A bank, resolved and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct BankConfig {
    /// The bank's name (the Zenoh key prefix later).
    pub name: String,
    /// The arms, by id order.
    pub arms: Vec<BankArm>,
    /// ArmStatus rate, Hz.
    pub state_rate_hz: f64,
    /// Heartbeat period, s.
    pub heartbeat_period_s: f64,
    /// The row.
    pub orchard: OrchardParams,
    /// The vision system.
    pub vision: VisionParams,
    /// The platform's motion.
    pub platform: PlatformParams,
    /// Odometry rate, Hz.
    pub odometry_rate_hz: f64,
    /// Coordinator settings.
    pub coordinator: CoordinatorSettings,
    /// Deployment settings.
    pub deploy: DeploySettings,
    /// Transport settings.
    pub transport: TransportSettings,
    /// Zenoh settings (an empty section when the file has none).
    pub zenoh: ZenohSection,
    /// The catching belts' settings (`None`: the catcher under the collar).
    pub catcher: Option<CatcherSettings>,
    /// Who may release the bank's emergency stops (`[[operators]]`).
    pub operators: vinebank_msg::OperatorKeys,
}

/// Name used in errors for the compiled-in default bank.
pub const EMBEDDED_BANK_NAME: &str = "<embedded config/bank-4.toml>";

impl BankConfig {
    /// The compiled-in default bank (`config/bank-4.toml`).
    ///
    /// # Panics
    /// Never in a released binary: a test parses the embedded file.
    #[must_use]
    pub fn embedded_default() -> Self {
        Self::from_toml_str(crate::EMBEDDED_BANK_TOML, Path::new(EMBEDDED_BANK_NAME))
            .unwrap_or_else(|e| panic!("the embedded config/bank-4.toml is invalid: {e}"))
    }

    /// Reads and checks a bank file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { file: path.to_owned(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Like [`BankConfig::load`] (or the embedded default when `path` is
    /// `None`), but every arm starts from the arm file `arm_path` instead of
    /// the bank's `arm_config`; the bank's overrides still apply.
    pub fn load_with_arm(path: Option<&Path>, arm_path: &Path) -> Result<Self, ConfigError> {
        let (text, file) = match path {
            Some(p) => (std::fs::read_to_string(p).map_err(|source| ConfigError::Read { file: p.to_owned(), source })?, p.to_owned()),
            None => (crate::EMBEDDED_BANK_TOML.to_owned(), PathBuf::from(EMBEDDED_BANK_NAME)),
        };
        let arm_text = std::fs::read_to_string(arm_path).map_err(|source| ConfigError::Read { file: arm_path.to_owned(), source })?;
        Self::parse(&text, &file, Some((arm_text, arm_path.to_owned())))
    }

    /// Parses and checks bank TOML; `file` names it in errors and anchors
    /// a relative `arm_config`.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, ConfigError> {
        Self::parse(text, file, None)
    }

    fn parse(text: &str, file: &Path, arm: Option<(String, PathBuf)>) -> Result<Self, ConfigError> {
        let raw: BankFile = parse_toml(text, file)?;
        let invalid = |key: String, reason: String| ConfigError::Invalid { file: file.to_owned(), key, reason };
        let (arm_text, arm_file) = match (arm, &raw.arm_config) {
            (Some(given), _) => given,
            (None, Some(rel)) => {
                let path = file.parent().map_or_else(|| rel.clone(), |d| d.join(rel));
                let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Read { file: path.clone(), source })?;
                (text, path)
            }
            (None, None) => (crate::EMBEDDED_ARM_TOML.to_owned(), PathBuf::from(EMBEDDED_NAME)),
        };
        // The arm file on its own must be valid.
        ArmConfig::from_toml_str(&arm_text, &arm_file)?;
        let base: toml::Table = parse_toml(&arm_text, &arm_file)?;

        let mut c = Checker::default();
        c.rule("name", !raw.name.is_empty() && raw.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_'), || {
            format!("{:?} must be letters, digits, '-' or '_' (it becomes a key expression)", raw.name)
        });
        c.rule("arms", !raw.arms.is_empty(), || "a bank needs at least one arm".into());
        c.within("state_rate_hz", raw.state_rate_hz, 0.1, 1000.0);
        c.positive("heartbeat_period_s", raw.heartbeat_period_s);
        let o = &raw.orchard;
        c.positive("orchard.row_length_m", o.row_length_m);
        c.positive("orchard.tree_spacing_m", o.tree_spacing_m);
        c.non_negative("orchard.canopy_depth_m", o.canopy_depth_m);
        c.positive("orchard.canopy_height_m", o.canopy_height_m);
        c.within("orchard.apples_per_tree", o.apples_per_tree, 0.0, 10_000.0);
        c.rule("orchard.fruit_zone_z_m", o.fruit_zone_z_m[0] <= o.fruit_zone_z_m[1] && o.fruit_zone_z_m[0] >= 0.0, || {
            format!("{:?} must be [low, high] above the ground", o.fruit_zone_z_m)
        });
        c.rule("orchard.apple_diameter_m", o.apple_diameter_m[0] > 0.0 && o.apple_diameter_m[0] <= o.apple_diameter_m[1], || {
            format!("{:?} must be [low, high], positive", o.apple_diameter_m)
        });
        c.rule("orchard.apple_mass_kg", o.apple_mass_kg[0] > 0.0 && o.apple_mass_kg[0] <= o.apple_mass_kg[1], || {
            format!("{:?} must be [low, high], positive", o.apple_mass_kg)
        });
        c.within("orchard.grasp_failure_rate", o.grasp_failure_rate, 0.0, 1.0);
        let v = &raw.vision;
        c.non_negative("vision.position_noise_m", v.position_noise_m);
        c.within("vision.miss_rate", v.miss_rate, 0.0, 1.0);
        c.rule("vision.view_x_m", v.view_x_m[0] < v.view_x_m[1], || format!("{:?} must be [low, high]", v.view_x_m));
        c.positive("vision.period_s", v.period_s);
        let p = &raw.platform;
        c.positive("platform.speed_mps", p.speed_mps);
        c.positive("platform.stop_spacing_m", p.stop_spacing_m);
        c.non_negative("platform.dwell_s", p.dwell_s);
        c.rule("platform.end_x_m", p.end_x_m > p.start_x_m, || format!("{} must be past platform.start_x_m ({})", p.end_x_m, p.start_x_m));
        c.within("platform.odometry_rate_hz", p.odometry_rate_hz, 0.1, 1000.0);
        c.within("platform.accel_mps2", p.accel_mps2, 0.01, 100.0);
        let co = &raw.coordinator;
        c.non_negative("coordinator.cycle_estimate_s", co.cycle_estimate_s);
        c.non_negative("coordinator.min_window_left_m", co.min_window_left_m);
        c.rule("coordinator.max_failures", co.max_failures >= 1, || "must be at least 1".into());
        c.positive("coordinator.replan_distance_m", co.replan_distance_m);
        c.within("coordinator.period_s", co.period_s, 1e-4, 10.0);
        c.rule("coordinator.policy", POLICY_NAMES.contains(&co.policy.as_str()), || {
            format!("unknown policy {:?}: one of {}", co.policy, POLICY_NAMES.join(", "))
        });
        c.within("coordinator.interference_gap_m", co.interference_gap_m, 0.0, 5.0);
        c.positive("coordinator.max_clock_offset_ms", co.max_clock_offset_ms);
        c.rule("coordinator.max_apples_per_message", co.max_apples_per_message >= 1, || "must be at least 1".into());
        c.rule("coordinator.max_pending_detections", co.max_pending_detections >= co.max_apples_per_message, || {
            format!(
                "{} must hold one whole message (coordinator.max_apples_per_message = {})",
                co.max_pending_detections, co.max_apples_per_message
            )
        });
        c.rule("coordinator.max_book_apples", co.max_book_apples >= co.max_pending_detections, || {
            format!("{} must hold what may wait (coordinator.max_pending_detections = {})", co.max_book_apples, co.max_pending_detections)
        });
        let d = &raw.deploy;
        c.within("deploy.coordinator_watchdog_s", d.coordinator_watchdog_s, 0.05, 3600.0);
        c.within("deploy.status_period_s", d.status_period_s, 0.001, 60.0);
        c.within("deploy.apple_truth_period_s", d.apple_truth_period_s, 0.01, 600.0);
        c.rule("transport.max_message_bytes", (64 << 10..=1 << 30).contains(&raw.transport.max_message_bytes), || {
            format!("{} is out of range: 65536 (64 KiB) to 1073741824 (1 GiB)", raw.transport.max_message_bytes)
        });
        let t = &raw.transport;
        if let Some(ms) = t.fragment_max_age_ms {
            c.rule("transport.fragment_max_age_ms", (100..=600_000).contains(&ms), || {
                format!("{ms} is out of range: 100 to 600000 (10 min)")
            });
        }
        if let Some(n) = t.publishers_tracked {
            c.rule("transport.publishers_tracked", (8..=65_536).contains(&n), || format!("{n} is out of range: 8 to 65536"));
        }
        if let Some(b) = t.inbox_max_bytes {
            c.rule("transport.inbox_max_bytes", (t.max_message_bytes..=16 << 30).contains(&b), || {
                format!(
                    "{b} is out of range: max_message_bytes ({}) to 17179869184 (16 GiB), so the largest message fits",
                    t.max_message_bytes
                )
            });
        }
        if let Some(n) = t.inbox_max_samples {
            c.rule("transport.inbox_max_samples", (1024..=1 << 24).contains(&n), || format!("{n} is out of range: 1024 to 16777216"));
        }
        let prefix = &raw.transport.iceoryx2_prefix;
        c.rule(
            "transport.iceoryx2_prefix",
            !prefix.is_empty() && prefix.len() <= 32 && prefix.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-'),
            || format!("{prefix:?} must be 1-32 letters, digits, '_' or '-' (it starts file names)"),
        );
        if let Some(k) = &raw.catcher {
            c.within("catcher.max_drop_m", k.max_drop_m, 0.01, 2.0);
            c.within("catcher.below_collars_m", k.below_collars_m, 0.0, 3.0);
            c.within("catcher.clear_of_canopy_m", k.clear_of_canopy_m, 0.0, 1.0);
        }
        if let Some(z) = &raw.zenoh {
            c.rule("zenoh.file", z.get("file").is_none_or(toml::Value::is_str), || "must be a path string".into());
        }
        let mut ids: Vec<u16> = raw.arms.iter().map(|a| a.id).collect();
        ids.sort_unstable();
        c.rule("arms.id", ids.windows(2).all(|w| w[0] != w[1]), || format!("arm ids must be unique: {ids:?}"));
        for (i, a) in raw.arms.iter().enumerate() {
            let finite = a.position_m.iter().chain([&a.yaw_deg, &a.elevation_deg, &a.roll_deg]).all(|v| v.is_finite());
            c.rule(&format!("arms[{i}]"), finite, || "position and angles must be finite numbers".into());
        }
        c.finish().map_err(|(k, r)| invalid(k, r))?;

        let mut arms = Vec::new();
        for (i, a) in raw.arms.iter().enumerate() {
            let mut table = base.clone();
            if let Some(o) = &raw.arm_overrides {
                merge(&mut table, o);
            }
            if let Some(o) = &a.overrides {
                merge(&mut table, o);
            }
            let label = PathBuf::from(format!("{} (arm {}, arm_config with overrides)", file.display(), a.id));
            let config: ArmConfig = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| ConfigError::Parse {
                file: label.clone(),
                key: match key_name(&e.path().to_string()).as_str() {
                    "." => format!("arms[{i}].overrides"),
                    key => format!("arms[{i}].overrides.{key}"),
                },
                line: None,
                reason: e.into_inner().message().to_owned(),
            })?;
            config.validate().map_err(|(k, r)| ConfigError::Invalid { file: label, key: k, reason: r })?;
            arms.push(BankArm { id: a.id, mount: ArmMount::new(a.position_m, a.yaw_deg, a.elevation_deg, a.roll_deg), config });
        }
        arms.sort_by_key(|a| a.id);
        check_view_covers_the_bank(&raw.vision, &arms).map_err(|reason| invalid("vision.view_x_m".into(), reason))?;
        let rows = row_heights_m(&arms).len();
        if raw.catcher.is_some() && rows > vinebank_model::catcher::MAX_CATCH_SURFACES {
            let reason = format!(
                "the arms stand in {rows} rows (collar heights), one belt each; at most {} are modelled",
                vinebank_model::catcher::MAX_CATCH_SURFACES
            );
            return Err(invalid("catcher".into(), reason));
        }
        let operators = vinebank_msg::OperatorKeys::new(&raw.name, raw.operators.iter().map(|o| (o.name.as_str(), o.public_key.as_str())))
            .map_err(|(i, why)| invalid(format!("operators[{i}].public_key"), why.to_string()))?;
        if let Some(i) = raw.operators.iter().position(|o| o.name.is_empty()) {
            return Err(invalid(format!("operators[{i}].name"), "must not be empty".into()));
        }
        Ok(Self {
            name: raw.name,
            arms,
            state_rate_hz: raw.state_rate_hz,
            heartbeat_period_s: raw.heartbeat_period_s,
            orchard: raw.orchard,
            vision: raw.vision,
            platform: PlatformParams {
                mode: p.mode,
                speed_mps: p.speed_mps,
                stop_spacing_m: p.stop_spacing_m,
                dwell_s: p.dwell_s,
                start_x_m: p.start_x_m,
                end_x_m: p.end_x_m,
                accel_mps2: p.accel_mps2,
            },
            odometry_rate_hz: p.odometry_rate_hz,
            coordinator: raw.coordinator,
            deploy: raw.deploy,
            transport: raw.transport.clone(),
            zenoh: zenoh_section(raw.zenoh.unwrap_or_default(), file, raw.transport.max_message_bytes),
            catcher: raw.catcher,
            operators,
        })
    }

    /// The catching belts, one under each row of arms (arms whose collars
    /// are within a centimetre of one height), each reaching along the row
    /// as far as the row's arms do, and from the row's collars to
    /// `clear_of_canopy_m` short of the canopy face; `None` without
    /// `[catcher]`.
    #[must_use]
    pub fn catcher(&self) -> Option<Catcher> {
        let k = self.catcher?;
        let mut rows: Vec<(f64, Vec<&BankArm>)> = Vec::new();
        for a in &self.arms {
            let z = a.mount.arm_to_platform.translation.vector.z;
            match rows.iter_mut().find(|(rz, _)| (rz - z).abs() <= ROW_TOLERANCE_M) {
                Some((_, arms)) => arms.push(a),
                None => rows.push((z, vec![a])),
            }
        }
        let face_y = self.orchard.canopy_near_y_m - k.clear_of_canopy_m;
        let surfaces: Vec<CatchSurface> = rows
            .iter()
            .map(|(z, arms)| {
                let at = |f: fn(&ArmMount) -> f64| arms.iter().map(move |a| f(&a.mount));
                let reach = arms.iter().map(|a| a.config.geometry.workspace_max_reach_m).fold(0.0, f64::max);
                let x_lo = at(|m| m.arm_to_platform.translation.vector.x).fold(f64::INFINITY, f64::min) - reach;
                let x_hi = at(|m| m.arm_to_platform.translation.vector.x).fold(f64::NEG_INFINITY, f64::max) + reach;
                let y_lo = at(|m| m.arm_to_platform.translation.vector.y).fold(f64::INFINITY, f64::min);
                CatchSurface { z_m: z - k.below_collars_m, x_m: [x_lo, x_hi], y_m: [y_lo, face_y.max(y_lo)] }
            })
            .collect();
        Some(Catcher::new(&surfaces, k.max_drop_m))
    }

    /// Where `arm` lets go of a fruit and which reaches the belts block
    /// (`None` without `[catcher]`).
    #[must_use]
    pub fn release_planner(&self, arm: &BankArm) -> Option<ReleasePlanner> {
        let c = &arm.config;
        Some(ReleasePlanner {
            mount: arm.mount,
            catcher: self.catcher()?,
            workspace: c.workspace(),
            speeds: c.pick_time_model(),
            payload_kg: c.tip.gripper_mass_kg + c.tip.fruit_mass_max_kg,
        })
    }

    /// Looks up one arm by id.
    #[must_use]
    pub fn arm(&self, id: u16) -> Option<&BankArm> {
        self.arms.iter().find(|a| a.id == id)
    }

    /// The default frame with `n` arms: columns 1.1 m apart, two rows (at
    /// 1.25 m and 2.45 m), all facing the canopy; every other setting as in
    /// this bank. Stops are spaced with the bank's width, and the camera's
    /// view reaches at least as far ahead as the front column's reach (a
    /// column whose fruit the camera only sees once it has passed would
    /// only wait).
    #[must_use]
    pub fn with_generated_arms(&self, n: usize) -> Self {
        let mut out = self.clone();
        let template = self.arms.first().map(|a| a.config.clone()).unwrap_or_else(ArmConfig::embedded_default);
        let cols = n.div_ceil(2).max(1);
        let y = self.arms.first().map_or(0.45, |a| a.mount.arm_to_platform.translation.vector.y);
        out.arms = (0..n)
            .map(|i| {
                let col = i % cols;
                let row = i / cols;
                let x = (col as f64 - (cols as f64 - 1.0) / 2.0) * COLUMN_SPACING_M;
                let id = u16::try_from(i).unwrap_or(u16::MAX);
                BankArm { id, mount: ArmMount::new([x, y, ROW_HEIGHTS_M[row.min(1)]], 90.0, 0.0, 0.0), config: template.clone() }
            })
            .collect();
        out.name = format!("bank-{n}");
        out.operators = self.operators.renamed(&out.name);
        out.platform.stop_spacing_m = 0.225 * cols as f64;
        let front_m = out.arms.iter().map(|a| a.mount.arm_to_platform.translation.vector.x).fold(f64::NEG_INFINITY, f64::max);
        let ahead_m = front_m + template.geometry.workspace_max_reach_m;
        out.vision.view_x_m[1] = out.vision.view_x_m[1].max(ahead_m);
        out
    }
}

/// The camera must see every fruit before the front column can reach it:
/// its view ahead ends no shorter than the front collar plus its reach (a
/// column whose fruit the camera sees only once it has passed would only
/// wait). Says by how much it falls short, and what would do.
fn check_view_covers_the_bank(vision: &VisionParams, arms: &[BankArm]) -> Result<(), String> {
    let front = arms
        .iter()
        .map(|a| (a.id, a.mount.arm_to_platform.translation.vector.x, a.config.geometry.workspace_max_reach_m))
        .max_by(|a, b| (a.1 + a.2).total_cmp(&(b.1 + b.2)));
    match front {
        Some((id, x, reach)) if vision.view_x_m[1] < x + reach - 1e-9 => Err(format!(
            "{:?} ends {:.2} m short of the front column's reach (arm {id} at x = {x} m reaches to {:.2} m): fruit there is in reach before the camera sees it; make its high end at least {:.2}",
            vision.view_x_m,
            x + reach - vision.view_x_m[1],
            x + reach,
            x + reach
        )),
        _ => Ok(()),
    }
}

/// The distinct collar heights of `arms` (within [`ROW_TOLERANCE_M`]), m.
fn row_heights_m(arms: &[BankArm]) -> Vec<f64> {
    let mut rows: Vec<f64> = Vec::new();
    for a in arms {
        let z = a.mount.arm_to_platform.translation.vector.z;
        if !rows.iter().any(|r| (r - z).abs() <= ROW_TOLERANCE_M) {
            rows.push(z);
        }
    }
    rows
}

/// Merges `over` into `base`, table by table.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The `[zenoh]` section, with `transport.link.rx.max_message_size` set
/// to the bank's `max_message_bytes` unless the section sets it (Zenoh's
/// own default is 1 GiB: one message could take that much memory of every
/// process it reaches before anything of vinebank sees it).
fn zenoh_section(mut settings: toml::Table, origin: &Path, max_message_bytes: u64) -> ZenohSection {
    let rx = ["transport", "link", "rx"]
        .into_iter()
        .try_fold(&mut settings, |table, key| table.entry(key).or_insert_with(|| toml::Value::Table(toml::Table::new())).as_table_mut());
    // (A `transport` that is not a table is Zenoh's to refuse.)
    if let Some(rx) = rx
        && rx.get("max_message_size").is_none()
    {
        rx.insert("max_message_size".into(), toml::Value::Integer(i64::try_from(max_message_bytes).unwrap_or(i64::MAX)));
    }
    let file = settings
        .remove("file")
        .and_then(|v| v.as_str().map(PathBuf::from))
        .map(|rel| if rel.is_absolute() { rel } else { origin.parent().map_or_else(|| rel.clone(), |d| d.join(&rel)) });
    ZenohSection { origin: origin.to_owned(), file, settings, overlay: None, insecure: false }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_banks_are_valid() {
        let b = BankConfig::embedded_default();
        assert_eq!(b.arms.len(), 4);
        assert_eq!(b.arms[0].config.tip.gripper_mass_kg, 0.45, "arm_overrides applied");
        let eight = BankConfig::from_toml_str(include_str!("../../../config/bank-8.toml"), Path::new("bank-8.toml")).unwrap();
        assert_eq!(eight.arms.len(), 8);
    }

    #[test]
    fn generated_layouts_have_n_arms_with_unique_ids() {
        let b = BankConfig::embedded_default().with_generated_arms(16);
        assert_eq!(b.arms.len(), 16);
        // The front column (x = 3.85 m) reaches further ahead than the default view.
        let reach = b.arms[0].config.geometry.workspace_max_reach_m;
        assert!(b.vision.view_x_m[1] >= 3.85 + reach - 1e-9, "the camera sees the front column's fruit: {:?}", b.vision.view_x_m);
        let four = BankConfig::embedded_default().with_generated_arms(4);
        assert_eq!(four.vision.view_x_m[1], BankConfig::embedded_default().vision.view_x_m[1].max(0.55 + reach), "never narrower");
        let mut ids: Vec<u16> = b.arms.iter().map(|a| a.id).collect();
        ids.dedup();
        assert_eq!(ids.len(), 16);
    }

    #[test]
    fn a_bad_override_names_the_arm_and_key() {
        let text = crate::EMBEDDED_BANK_TOML.replacen("id = 2\n", "id = 2\noverrides = { pressure = { operating_psi = 50.0 } }\n", 1);
        let e = BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("arm 2") && msg.contains("pressure.operating_psi"), "{msg}");
        let text = crate::EMBEDDED_BANK_TOML.replacen("id = 2\n", "id = 2\noverrides = { pressure = { operating_pzi = 5.0 } }\n", 1);
        let msg = BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err().to_string();
        assert!(msg.contains("operating_pzi"), "{msg}");
    }

    #[test]
    fn duplicate_ids_and_unknown_keys_are_errors() {
        let text = crate::EMBEDDED_BANK_TOML.replacen("id = 1\n", "id = 0\n", 1);
        assert_eq!(BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err().key(), Some("arms.id"));
        let text = crate::EMBEDDED_BANK_TOML.replacen("[vision]\n", "[vision]\nzoom = 2\n", 1);
        let msg = BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err().to_string();
        assert!(msg.contains("zoom"), "{msg}");
    }

    #[test]
    fn the_transport_section_is_read_and_checked() {
        let b = BankConfig::embedded_default();
        assert_eq!(b.transport, TransportSettings::default());
        let text = format!("{}\n[transport]\nlocal = \"iceoryx2\"\niceoryx2_prefix = \"host_a\"\n", crate::EMBEDDED_BANK_TOML);
        let b = BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap();
        assert_eq!(b.transport.local, LocalTransport::Iceoryx2);
        assert_eq!(b.transport.iceoryx2_prefix, "host_a");
        let bad = format!("{}\n[transport]\niceoryx2_prefix = \"a/b\"\n", crate::EMBEDDED_BANK_TOML);
        assert_eq!(BankConfig::from_toml_str(&bad, Path::new("b.toml")).unwrap_err().key(), Some("transport.iceoryx2_prefix"));
        let zenoh_rx = |b: &BankConfig| b.zenoh.settings["transport"]["link"]["rx"]["max_message_size"].as_integer();
        assert_eq!(zenoh_rx(&b), Some(16 << 20), "Zenoh's message bound is the bank's");
        let small = format!("{}\n[transport]\nmax_message_bytes = 1048576\n", crate::EMBEDDED_BANK_TOML);
        assert_eq!(zenoh_rx(&BankConfig::from_toml_str(&small, Path::new("b.toml")).unwrap()), Some(1 << 20));
        let huge = format!("{}\n[transport]\nmax_message_bytes = 2000000000\n", crate::EMBEDDED_BANK_TOML);
        let e = BankConfig::from_toml_str(&huge, Path::new("b.toml")).unwrap_err();
        assert_eq!(e.key(), Some("transport.max_message_bytes"), "{e}");
        assert!(e.to_string().contains("b.toml") && e.to_string().contains("out of range"), "{e}");
        let unknown = format!("{}\n[transport]\nlocal = \"carrier-pigeon\"\n", crate::EMBEDDED_BANK_TOML);
        assert!(BankConfig::from_toml_str(&unknown, Path::new("b.toml")).is_err());
    }

    #[test]
    fn deploy_and_zenoh_sections_are_read_and_checked() {
        let b = BankConfig::embedded_default();
        assert_eq!(b.deploy.coordinator_watchdog_s, 2.0);
        assert_eq!(b.zenoh.settings.get("mode").and_then(|v| v.as_str()), Some("client"));
        let text = crate::EMBEDDED_BANK_TOML.replacen("coordinator_watchdog_s = 2.0", "coordinator_watchdog_s = -1.0", 1);
        assert_eq!(BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err().key(), Some("deploy.coordinator_watchdog_s"));
        let text = crate::EMBEDDED_BANK_TOML.replacen("[zenoh]\n", "[zenoh]\nfile = \"z.json5\"\n", 1);
        let b = BankConfig::from_toml_str(&text, Path::new("/etc/vinebank/b.toml")).unwrap();
        assert_eq!(b.zenoh.file.as_deref(), Some(Path::new("/etc/vinebank/z.json5")), "relative to the bank file");
        assert!(b.zenoh.settings.get("file").is_none(), "file is ours, not Zenoh's");
        let text = crate::EMBEDDED_BANK_TOML.replacen("[zenoh]\n", "[zenoh]\nfile = 3\n", 1);
        assert_eq!(BankConfig::from_toml_str(&text, Path::new("b.toml")).unwrap_err().key(), Some("zenoh.file"));
    }
}
