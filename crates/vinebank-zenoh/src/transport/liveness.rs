//! Liveliness: one Zenoh liveliness token per declared peer, under
//! `vinebank/<bank>/alive/`, and the watcher's liveliness subscriber, whose
//! puts and deletes arrive as peers alive or gone.

use super::{Inbound, ZenohTransport, other};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use vinebank_msg::ArmId;
use vinebank_msg::topic::{alive_arm_key, alive_coordinator_key};
use vinebank_transport::{LivelinessEvent, Peer, TransportError};
use zenoh::Wait;
use zenoh::sample::SampleKind;

pub(super) fn peer_of(bank: &str, key: &str) -> Option<Peer> {
    let rest = key.strip_prefix("vinebank/")?.strip_prefix(bank)?.strip_prefix("/alive/")?;
    if rest == "coordinator" {
        return Some(Peer::Coordinator);
    }
    rest.strip_prefix("arm/")?.parse().ok().map(|id| Peer::Arm(ArmId(id)))
}

impl ZenohTransport {
    fn alive_key(&self, peer: Peer) -> String {
        match peer {
            Peer::Arm(a) => alive_arm_key(&self.bank, a),
            Peer::Coordinator => alive_coordinator_key(&self.bank),
        }
    }

    pub(super) fn declare_alive_token(&mut self, peer: Peer) -> Result<(), TransportError> {
        if !self.tokens.contains_key(&peer) {
            let token = self.session.liveliness().declare_token(self.alive_key(peer)).wait().map_err(other("liveliness token"))?;
            self.tokens.insert(peer, token);
        }
        Ok(())
    }

    pub(super) fn undeclare_alive_token(&mut self, peer: Peer) -> Result<(), TransportError> {
        if let Some(token) = self.tokens.remove(&peer) {
            token.undeclare().wait().map_err(other("undeclare token"))?;
        }
        Ok(())
    }

    pub(super) fn start_watching(&mut self) -> Result<(), TransportError> {
        if self.liveliness.is_some() {
            return Ok(());
        }
        let tx = self.inbox_tx.clone();
        let bank = self.bank.clone();
        let counters = Arc::clone(&self.counters);
        let arrival = Arc::clone(&self.arrival);
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(format!("vinebank/{}/alive/**", self.bank))
            .history(true)
            .callback(move |sample| {
                let Some(peer) = peer_of(&bank, sample.key_expr().as_str()) else {
                    counters.foreign_tokens.fetch_add(1, Ordering::Relaxed);
                    return;
                };
                let event = match sample.kind() {
                    SampleKind::Put => LivelinessEvent::Alive(peer),
                    SampleKind::Delete => LivelinessEvent::Gone(peer),
                };
                let _ = tx.send(Inbound::Live(event));
                if let Some(w) = arrival.get() {
                    w();
                }
            })
            .wait()
            .map_err(other("liveliness subscriber"))?;
        self.liveliness = Some(sub);
        Ok(())
    }

    pub(super) fn drain_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.drain_inbox();
        out.extend(self.events.drain(..));
        Ok(())
    }
}
