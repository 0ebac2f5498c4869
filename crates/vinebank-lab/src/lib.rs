//! Experiments on the simulated arm, pure and deterministic.
//!
//! * [`rig`]: plant + controllers (+ pick sequencer) stepped together at the
//!   control rate: the closed loop every experiment and the benchmark run.
//! * [`step_response`]: the paper's position-control test (Fig. 10).
//! * [`spec`]: every figure of the paper's specification, measured by running
//!   the plant (never copied from the paper).
//! * [`fit`]: small fitting helpers.
//! * [`tuning`]: the design's tuning constants, each with what it trades.

pub mod calibrate;
pub mod fit;
pub mod rig;
pub mod spec;
pub mod step_response;
pub mod tuning;

pub use rig::ArmRig;
pub use step_response::{StepResponse, StepResponseOptions, TrajectorySample};
