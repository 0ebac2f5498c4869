//! The status service: a queryable per served peer on `status/arm/<id>`
//! or `status/coordinator`, giving a fixed answer from Zenoh's thread or
//! queueing the query in the inbox for its runner to answer, and the asking.

use super::{Inbound, ZenohTransport, other};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use vinebank_msg::topic::{arm_status_key, coordinator_status_key};
use vinebank_transport::{Peer, TransportError};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::query::Queryable;

/// A status queryable and the answer it gives.
pub(super) type StatusServer = (Queryable<()>, Arc<Mutex<Vec<u8>>>);

impl ZenohTransport {
    fn status_key(&self, peer: Peer) -> String {
        match peer {
            Peer::Arm(a) => arm_status_key(&self.bank, a),
            Peer::Coordinator => coordinator_status_key(&self.bank),
        }
    }

    pub(super) fn serve_fixed_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        if let Some((_, slot)) = self.status.get(&peer) {
            *slot.lock().map_err(|_| TransportError::Closed)? = json;
            return Ok(());
        }
        let slot = Arc::new(Mutex::new(json));
        let answer = Arc::clone(&slot);
        // Replies carry the queryable's own key, not the query's (a get on
        // `arm/*/status` would make the reply's key a wildcard, which access
        // control refuses to let an arm answer on).
        let key = self.status_key(peer);
        let reply_key = key.clone();
        let queryable = self
            .session
            .declare_queryable(key)
            .callback(move |q| {
                let body = answer.lock().map(|b| b.clone()).unwrap_or_default();
                let _ = q.reply(reply_key.as_str(), body).encoding(Encoding::APPLICATION_JSON).wait();
            })
            .wait()
            .map_err(other("status queryable"))?;
        self.status.insert(peer, (queryable, slot));
        Ok(())
    }

    pub(super) fn answer_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
        if !self.on_demand.contains_key(&peer) {
            let tx = self.inbox_tx.clone();
            let arrival = Arc::clone(&self.arrival);
            let queryable = self
                .session
                .declare_queryable(self.status_key(peer))
                .callback(move |q| {
                    // The query waits in the inbox (which wakes the runner's
                    // `wait`) until the runner builds its answer.
                    let _ = tx.send(Inbound::Asked(peer, q));
                    if let Some(w) = arrival.get() {
                        w();
                    }
                })
                .wait()
                .map_err(other("status queryable"))?;
            self.on_demand.insert(peer, queryable);
        }
        self.drain_inbox();
        let (mine, others): (Vec<_>, Vec<_>) = std::mem::take(&mut self.asked).into_iter().partition(|(p, _)| *p == peer);
        self.asked = others;
        if mine.is_empty() {
            return Ok(0);
        }
        let body = build();
        let key = self.status_key(peer);
        for (_, q) in &mine {
            // An asker that gave up already is no error of ours. (Keyed as
            // the queryable, not the query: see `serve_status`.)
            let _ = q.reply(key.as_str(), body.clone()).encoding(Encoding::APPLICATION_JSON).wait();
        }
        // Dropping a query ends its reply stream.
        Ok(mine.len())
    }

    pub(super) fn ask_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        let replies = self.session.get(self.status_key(peer)).timeout(timeout).wait().map_err(other("status query"))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                return Ok(Some(sample.payload().to_bytes().into_owned()));
            }
        }
        Ok(None)
    }
}
