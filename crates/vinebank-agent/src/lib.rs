//! One arm's agent, sans-IO (quinn-proto style): messages in through
//! [`Agent::handle`], one control period through [`Agent::step`], messages
//! out through [`Agent::drain_outbox`]. The arm itself is behind
//! [`ArmDriver`]: the simulated plant is one driver, real hardware another.
//! The same code runs in the one-process simulation and in an agent process.

mod agent;
mod driver;
pub mod limits;
pub mod tuning;

pub use agent::{Agent, AgentParams, safety_limits};
pub use driver::ArmDriver;
pub use limits::{LimitBreach, SafetyLimits};
