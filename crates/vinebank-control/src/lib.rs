//! The arm's local control: pure state machines fed with `dt` and `now`.
//!
//! * [`pid`]: one PID with explicit `dt`, output limits, anti-windup and
//!   derivative on measurement (the copper-rs split: a pure PID, wrapped by tasks).
//! * [`length`]: arm length -> central rope speed.
//! * [`steering`]: pitch and rotation PIDs mapped onto the sector's two
//!   motors, plus the paper's inverse model as switchable feedforward.
//! * [`arm`]: both controllers together behind one `update`, with the rule
//!   that no NaN or infinite value ever leaves it.
//! * [`sequencer`]: the pick sequence idle -> aim -> extend -> grasp ->
//!   detach -> release -> retract, with per-phase timeouts and a typed outcome.
//! * [`from_config`]: the controllers' and the sequence's parameters of an
//!   arm's configuration.
//! * [`tuning`]: the design's tuning constants, each with what it trades.

pub mod arm;
pub mod from_config;
pub mod length;
pub mod pid;
pub mod sequencer;
pub mod steering;
pub mod tuning;

pub use arm::{ArmController, ArmControllerParams, ArmSetpoint, GravityFeedforward};
pub use length::LengthController;
pub use pid::{Pid, PidGains};
pub use sequencer::{
    LoadedPressure, MissReason, PhaseDurations, PhaseSeconds, PhaseTimeouts, PickFault, PickOutcome, PickPhase, PickRecord, PickSequencer,
    SequencerOutput, SequencerParams,
};
pub use steering::{SteeringController, SteeringParams};
