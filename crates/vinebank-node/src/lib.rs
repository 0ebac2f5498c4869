//! vinebank's processes: the agent, coordinator and scene cores run on
//! threads against the wall clock, over any [`Transport`].
//!
//! This is the thin edge around the sans-IO cores: it owns the clock, the
//! threads and the channels between them, and nothing else decides. The
//! same `Agent` and `Coordinator` code runs here as in the one-process
//! simulation. The binary chooses the transport (Zenoh) and wires signals
//! to the [`StopFlag`].
//!
//! * [`agent_node`]: the control loop on its own thread at the arm's rate,
//!   never blocked by networking; a network thread feeds it.
//! * [`coordinator_node`]: the coordinator core fed by the transport.
//! * [`gateway_node`]: a host's one Zenoh speaker for its iceoryx2 processes.
//! * [`scene_node`]: the simulated row and platform as a process.
//! * [`timing`]: control-period jitter and re-plan latency statistics.
//! * [`tuning`]: the design's tuning constants, each with what it trades.
//!
//! [`Transport`]: vinebank_transport::Transport

pub mod agent_node;
pub mod calibrate_node;
pub mod clock;
pub mod coordinator_node;
pub mod driver;
pub mod emulator_node;
pub mod gateway_node;
pub mod process;
pub mod scene_node;
pub mod serial_driver;
pub mod timing;
pub mod tuning;

/// Received bytes to messages (the pumps' decoding, re-exported for the view's recorder).
pub use vinebank_pump::inbound;

pub use agent_node::{AgentSummary, run_agent, run_agent_as, run_agent_driven, run_agent_with};
pub use calibrate_node::run_calibration;
pub use clock::{StopFlag, wall_now_s};
pub use coordinator_node::{CoordinatorSummary, run_coordinator, run_coordinator_with};
pub use driver::{DriverSpec, RunnerDriver, SerialSpec};
pub use emulator_node::{EmulatorOptions, EmulatorSummary, run_emulator};
pub use gateway_node::{GatewaySummary, run_gateway};
pub use process::ProcessInfo;
pub use scene_node::{SceneReport, run_scene};
pub use serial_driver::{EncoderTip, SerialArmDriver, TipFeed, TipSource};

/// What stops a node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] vinebank_transport::TransportError),
    /// The bank has no arm with this id.
    #[error("the bank has no arm {0}")]
    NoSuchArm(u16),
    /// The control thread could not be started.
    #[error("the control thread stopped")]
    ControlThreadSpawn(#[source] std::io::Error),
    /// The control thread panicked.
    #[error("the control thread stopped: panicked")]
    ControlThreadPanicked,
    /// The arm's serial port could not be opened.
    #[error("driver: serial port {device}")]
    SerialPort {
        /// The device.
        device: String,
        /// Why.
        #[source]
        source: serialport::Error,
    },
    /// Calibration: the board did not open its link.
    #[error("driver: calibration: the board did not open its link ({state:?})")]
    CalibrationNoLink {
        /// Where the link stood.
        state: vinebank_serial::LinkState,
    },
    /// Calibration: stopped before the sweeps ended.
    #[error("driver: calibration: stopped before the sweeps ended")]
    CalibrationStopped,
    /// Calibration: the emergency stop was pressed; the arm is held where it was.
    #[error("driver: calibration: emergency stop pressed: the arm is held where it was, the sweeps are abandoned")]
    CalibrationEmergencyStop,
    /// Calibration: the sweeps ended without a fit.
    #[error("driver: calibration")]
    Calibration(#[source] vinebank_lab::calibrate::CalibrationError),
    /// The emulator's pseudo-terminal could not be made or set up.
    #[error("driver: emulator: {what}")]
    EmulatorPty {
        /// The step (`pty pair`, `pty timeout`).
        what: &'static str,
        /// Why.
        #[source]
        source: serialport::Error,
    },
    /// The emulator's pseudo-terminal has no name to link to.
    #[error("driver: emulator: pty: the slave side has no name")]
    EmulatorPtyUnnamed,
    /// The emulator's link to its pseudo-terminal would replace a file that is not a link.
    #[error("driver: emulator: {path}: exists and is not a link")]
    EmulatorLinkTaken {
        /// The link's path.
        path: std::path::PathBuf,
    },
    /// The emulator's link to its pseudo-terminal could not be made.
    #[error("driver: emulator: {path}")]
    EmulatorLink {
        /// The link's path.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The coordinator's policy is not one this build knows.
    #[error(transparent)]
    Policy(#[from] vinebank_coordinator::UnknownPolicy),
}
