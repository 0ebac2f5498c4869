//! A Zenoh client of a bank that asks its processes for their status, as
//! `vinebank status` does.

use std::time::Duration;
use vinebank_msg::{ArmId, ArmStatusReport, CoordinatorStatusReport};
use vinebank_transport::{Peer, Transport};
use vinebank_zenoh::ZenohTransport;

/// A status client: one session, one query timeout.
pub struct StatusClient {
    transport: ZenohTransport,
    timeout: Duration,
}

impl StatusClient {
    /// Asks over `transport`, giving each query `timeout` to be answered.
    #[must_use]
    pub fn new(transport: ZenohTransport, timeout: Duration) -> Self {
        Self { transport, timeout }
    }

    /// The coordinator's status, if it answers in time with a report.
    pub fn coordinator(&mut self) -> Option<CoordinatorStatusReport> {
        self.ask(Peer::Coordinator)
    }

    /// Arm `arm`'s status, if its agent answers in time with a report.
    pub fn arm(&mut self, arm: u16) -> Option<ArmStatusReport> {
        self.ask(Peer::Arm(ArmId(arm)))
    }

    /// The session itself, for a test's own traffic.
    pub fn transport(&mut self) -> &mut ZenohTransport {
        &mut self.transport
    }

    fn ask<T: serde::de::DeserializeOwned>(&mut self, peer: Peer) -> Option<T> {
        let json = self.transport.query_status(peer, self.timeout).ok()??;
        vinebank_msg::status_from_json(&json).ok()
    }
}
