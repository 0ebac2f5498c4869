//! vinebank over Zenoh: the only crate that knows Zenoh.
//!
//! * [`transport`]: [`ZenohTransport`], the transport trait on a Zenoh
//!   session; it passes the same conformance suite as the in-process bus.
//! * [`config`]: the bank config's `[zenoh]` section, passed through to
//!   Zenoh's own configuration.
//! * [`router`]: a `vinebank` process as the bank's Zenoh router.
//! * [`exposure`]: secure off loopback (TLS and credentials, or `--insecure`).
//! * [`keys`]: a secure bank's certificates and credentials (`vinebank keys`).
//! * [`reach`]: opening a session that keeps trying to reach its router.
//! * [`refusals`]: counting what Zenoh drops and tells only at trace level.
//! * [`bench`]: state latency through the transport against raw Zenoh.
//! * [`tuning`]: the design's tuning constants, each with what it trades.

pub mod bench;
pub mod config;
mod endpoints;
pub mod exposure;
pub mod keys;
pub mod reach;
pub mod refusals;
pub mod router;
pub mod transport;
pub mod tuning;

pub use config::{Role, connect_endpoints, free_port, loopback_config, loopback_section, zenoh_config};
pub use endpoints::endpoint_host;
pub use reach::open_reaching;
pub use refusals::{RefusalWatch, install_refusal_watch, zenoh_refusals};
pub use router::Router;
pub use transport::{SCHEMA_PREFIX, ZenohTransport, encoding_of};

/// What can go wrong setting up Zenoh.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// A `[zenoh]` key Zenoh (or the file's reader) refused.
    #[error("{file}: key `{key}`")]
    Config {
        /// The bank (or Zenoh) file.
        file: String,
        /// The key.
        key: String,
        /// Zenoh's (or the reader's) reason.
        #[source]
        source: vinebank_transport::BoxError,
    },
    /// A `[zenoh]` section that breaks a rule of ours.
    #[error("{file}: key `{key}`: {reason}")]
    ConfigRule {
        /// The bank (or Zenoh) file.
        file: String,
        /// The key.
        key: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// A bank that reaches beyond this host without encryption and
    /// authentication (and was not started with `--insecure`).
    #[error("{file}: key `{key}`: {reason}")]
    Exposed {
        /// The bank file.
        file: String,
        /// The key (dotted, as in the bank file's `[zenoh]` section).
        key: String,
        /// What is missing, and how to run anyway.
        reason: String,
    },
    /// The session did not open (nothing listening where it must connect, a port taken, ...).
    #[error("cannot open the Zenoh session")]
    Open(#[source] zenoh::Error),
    /// No router answered while the caller was willing to wait.
    #[error("cannot reach the router at {endpoints}: {reason} ({tries} tries in {waited_s:.1} s)")]
    Unreachable {
        /// Where it tried.
        endpoints: String,
        /// Why, as the operating system says (refused, timed out, no route).
        reason: String,
        /// How many opens failed.
        tries: u32,
        /// How long it tried, s.
        waited_s: f64,
    },
    /// The latency bench could not set up its sessions.
    #[error("the Zenoh bench: {context}")]
    Bench {
        /// The step that failed.
        context: &'static str,
        /// Why.
        #[source]
        source: vinebank_transport::BoxError,
    },
    /// The latency bench's two sessions did not see each other in time.
    #[error("the two bench sessions did not see each other within {waited_s} s")]
    BenchUnmatched {
        /// How long they were given, s.
        waited_s: u64,
    },
}
