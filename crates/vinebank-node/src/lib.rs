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
    /// The control thread died.
    #[error("the control thread stopped: {0}")]
    ControlThread(String),
    /// The arm's driver could not be opened.
    #[error("driver: {0}")]
    Driver(String),
    /// The coordinator's policy is not one this build knows.
    #[error(transparent)]
    Policy(#[from] vinebank_coordinator::UnknownPolicy),
}
