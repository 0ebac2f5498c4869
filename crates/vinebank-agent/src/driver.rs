//! The boundary between an agent and its arm.

use vinebank_model::{ArmCommand, ArmSensors};

/// An arm the agent can read and command, once per control period.
pub trait ArmDriver {
    /// The sensors now.
    fn sensors(&mut self) -> ArmSensors;
    /// The command for this period (always finite: the controller guarantees it).
    fn command(&mut self, cmd: &ArmCommand);
}
