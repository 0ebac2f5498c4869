//! Waking: the runner's wait on the inbox (which every Zenoh callback
//! feeds), and the waker another thread of the runner ends a wait with.

use super::{Inbound, ZenohTransport};
use std::time::Duration;
use vinebank_transport::TransportError;

impl ZenohTransport {
    pub(super) fn wait_for_arrival(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        self.woken = false;
        self.drain_inbox();
        if self.anything_waiting() || std::mem::take(&mut self.woken) {
            return Ok(self.anything_waiting());
        }
        match self.inbox.recv_timeout(timeout) {
            Ok(item) => {
                self.dispatch(item);
                self.drain_inbox();
                self.woken = false;
                Ok(self.anything_waiting())
            }
            Err(flume::RecvTimeoutError::Timeout) => Ok(false),
            // We hold a sender ourselves: the channel cannot disconnect.
            Err(flume::RecvTimeoutError::Disconnected) => Err(TransportError::Closed),
        }
    }

    pub(super) fn make_waker(&mut self) -> Option<vinebank_transport::Waker> {
        let tx = self.inbox_tx.clone();
        Some(Box::new(move || {
            let _ = tx.send(Inbound::Wake);
        }))
    }
}
