//! vinebank's configuration: `config/arm.toml`, typed and checked.
//!
//! The file is the single source of defaults: [`ArmConfig::embedded_default`]
//! parses the copy of `config/arm.toml` compiled into the binary, so the
//! tools run with no files on disk. Errors say which file, which key, why.

mod arm;
mod bank;
mod edit;
mod error;
#[cfg(test)]
mod invalid_cases;
pub mod tuning;
mod validate;

pub use arm::*;
pub use bank::*;
pub use edit::set_values;
pub use error::ConfigError;
pub use vinebank_scene::{PlatformMode, PlatformParams};

/// The text of `config/arm.toml`, compiled in.
pub const EMBEDDED_ARM_TOML: &str = include_str!("../../../config/arm.toml");

/// The text of `config/bank-4.toml`, compiled in: the default bank.
pub const EMBEDDED_BANK_TOML: &str = include_str!("../../../config/bank-4.toml");
