//! What several commands share: the configs they load ([`context`]), the
//! deployment's transports and signals ([`deploy`]), where a Rerun view
//! goes ([`view`]), the harvest log ([`harvest_log`]) and argument parsers
//! ([`parse`]). Commands use these; nothing here uses a command.

pub mod context;
pub mod deploy;
pub mod harvest_log;
pub mod parse;
pub mod view;

pub use context::Context;
