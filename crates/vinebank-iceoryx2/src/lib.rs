//! vinebank's iceoryx2 transport: zero-copy traffic between the processes
//! of one host. The only crate that knows iceoryx2.
//!
//! * [`transport`]: [`Iceoryx2Transport`], the transport trait over an
//!   iceoryx2 bus of codec-encoded messages (everything the Zenoh transport
//!   carries, with the same topics).
//! * [`frame`]: the full-rate [`ArmStateFrame`] stream, a fixed `#[repr(C)]`
//!   frame that travels without serialisation, one service per arm.
//! * [`envelope`]: the header of every bus sample.
//! * [`bench`]: frame latency against raw iceoryx2 (`vinebank bench net`).
//! * [`tuning`]: the design's tuning constants, each with what it trades.
//!
//! Every bank's services live under `vinebank/<bank>/`; a host's processes
//! meet under one iceoryx2 `global.prefix` ([`BusSettings::prefix`]), so two
//! simulated hosts on one machine (network namespaces share `/dev/shm`)
//! stay apart by taking two prefixes.

pub mod bench;
pub mod envelope;
mod files;
pub mod frame;
pub mod transport;
pub mod tuning;

pub use files::remove_prefix_files;
pub use frame::{ArmStateFrame, FramePublisher, FrameSubscriber};
pub use transport::{BusCounters, Iceoryx2Transport};

use iceoryx2::prelude::*;
use vinebank_transport::BoxError;

/// The transport between processes of one host.
pub type IpcTransport = Iceoryx2Transport<ipc_threadsafe::Service>;
/// The transport inside one process (tests).
pub type LocalTransport = Iceoryx2Transport<local_threadsafe::Service>;

/// The iceoryx2 prefix vinebank uses unless told otherwise.
pub const DEFAULT_PREFIX: &str = "vinebank_";
/// The environment variable that overrides a bank's `[transport]
/// iceoryx2_prefix` for one process (two simulated hosts on one machine, tests).
pub const PREFIX_ENV: &str = "VINEBANK_ICEORYX2_PREFIX";

/// Where a bank's bus lives and how big it is. Every process of a host must
/// open the bus with the same limits (the first one creates the services;
/// an opener with other limits fails with an error naming the service).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusSettings {
    /// The bank's name: services live under `vinebank/<bank>/`.
    pub bank: String,
    /// iceoryx2's `global.prefix` (a file-name prefix in `/dev/shm` and
    /// `/tmp/iceoryx2`): one per host, or per test.
    pub prefix: String,
    /// Endpoints (processes, or transports in one process) per bank and host.
    pub max_endpoints: usize,
    /// Samples a reader of the latest-value bus holds before the oldest goes.
    pub latest_buffer: usize,
    /// Samples a reader of the reliable bus holds before publishers wait.
    pub reliable_buffer: usize,
    /// Largest message on the latest-value bus (larger ones go reliable).
    pub latest_sample_bytes: usize,
    /// Bytes per reliable sample; larger messages travel in fragments.
    pub reliable_sample_bytes: usize,
    /// The largest message, bytes: a publisher refuses a larger one
    /// ([`vinebank_transport::TransportError::TooLarge`]), a reader refuses
    /// to join one announced larger ([`BusCounters::oversized`]). The bank's
    /// `[transport] max_message_bytes`.
    pub max_message_bytes: usize,
    /// How long a reader keeps joining a message whose fragments stopped
    /// coming (`[transport] fragment_max_age_s`; default
    /// [`tuning::FRAGMENT_MAX_AGE`]). Local to each reader.
    pub fragment_max_age: std::time::Duration,
    /// Publishers a reader keeps a sequence number, or a message being
    /// joined, for (`[transport] publishers_tracked`; default
    /// [`tuning::PUBLISHERS_TRACKED`]). Local to each reader.
    pub publishers_tracked: usize,
}

impl BusSettings {
    /// The defaults for bank `bank`: 32 endpoints, latest buffer 256 samples
    /// of 1 KiB, reliable buffer 64 samples of 4 KiB, messages up to 16 MiB.
    #[must_use]
    pub fn new(bank: &str) -> Self {
        Self {
            bank: bank.to_owned(),
            prefix: DEFAULT_PREFIX.to_owned(),
            max_endpoints: 32,
            latest_buffer: 256,
            reliable_buffer: 64,
            latest_sample_bytes: 1024,
            reliable_sample_bytes: 4096,
            max_message_bytes: 16 << 20,
            fragment_max_age: tuning::FRAGMENT_MAX_AGE,
            publishers_tracked: tuning::PUBLISHERS_TRACKED,
        }
    }

    /// The same settings with other bounds on the messages being joined and
    /// the publishers tracked (at least one).
    #[must_use]
    pub fn with_reader_bounds(mut self, fragment_max_age: std::time::Duration, publishers_tracked: usize) -> Self {
        self.fragment_max_age = fragment_max_age;
        self.publishers_tracked = publishers_tracked.max(1);
        self
    }

    /// The same settings with another message size bound.
    #[must_use]
    pub fn with_max_message_bytes(mut self, bytes: usize) -> Self {
        self.max_message_bytes = bytes;
        self
    }

    /// The same settings under another prefix.
    #[must_use]
    pub fn with_prefix(mut self, prefix: &str) -> Self {
        prefix.clone_into(&mut self.prefix);
        self
    }

    /// The iceoryx2 config these settings name.
    ///
    /// # Errors
    /// [`Iceoryx2Error::Name`] if the prefix is not a valid file name.
    pub fn iceoryx2_config(&self) -> Result<Config, Iceoryx2Error> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| Iceoryx2Error::Name { name: format!("prefix {:?}", self.prefix), source: e.into() })?;
        Ok(config)
    }
}

/// What can go wrong opening the bus.
#[derive(Debug, thiserror::Error)]
pub enum Iceoryx2Error {
    /// A service, node or prefix name iceoryx2 does not accept.
    #[error("iceoryx2 name: {name}")]
    Name {
        /// The name (`prefix "x"`, or the service's or node's name).
        name: String,
        /// Why iceoryx2 refused it.
        #[source]
        source: BoxError,
    },
    /// A node, service or port could not be created or opened.
    #[error("iceoryx2 open: {what}")]
    Open {
        /// What (`node`, `notifier`, a service's name, ...).
        what: String,
        /// What iceoryx2 reported.
        #[source]
        source: BoxError,
    },
}

impl Iceoryx2Error {
    /// A failed open of `what`, as an error (for `map_err`).
    pub(crate) fn open<E: Into<BoxError>>(what: impl Into<String>) -> impl FnOnce(E) -> Self {
        let what = what.into();
        move |e| Self::Open { what, source: e.into() }
    }
}
