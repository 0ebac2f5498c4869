//! One module per command, each owning its clap arguments and its `run`
//! (cargo's `commands/` layout). A command uses `crate::shared`, never
//! another command.

pub mod agent;
pub mod bench;
pub mod calibrate;
pub mod coordinator;
pub mod emulator;
pub mod estop;
pub mod faults;
pub mod gateway;
pub mod keys;
pub mod model;
pub mod operator_key;
pub mod record;
pub mod router;
pub mod scene;
pub mod sim;
pub mod spec;
pub mod status;
pub mod step_response;
pub mod up;
