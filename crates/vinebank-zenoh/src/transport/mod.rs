//! [`ZenohTransport`]: the transport trait over a Zenoh session.
//!
//! Zenoh calls our callbacks on its own threads; they only copy the sample
//! into one channel (the inbox). `poll` and `wait` read that channel on the
//! runner's thread, so the sans-IO cores never meet a Zenoh thread, and a
//! runner can block in `wait` and wake on the first sample.
//!
//! # Layout
//!
//! One owner type, [`ZenohTransport`], whose fields every part reads and
//! writes; each part is an `impl ZenohTransport` block of its own file:
//!
//! * `bus`: the publishers (congestion and priority per topic), the
//!   payloads' encodings, the subscriptions, and the emergency-stop tap.
//! * `status`: the status queryables, fixed answers and answers built on
//!   demand, and the asking.
//! * `liveness`: the liveliness tokens of the declared peers, and the
//!   watcher's liveliness subscriber.
//! * `wake`: the wait on the inbox, and the waker that ends it from
//!   another thread.
//!
//! This file holds the owner, its opening, barrier and drop, the inbox that
//! every part feeds (its items and their dispatch), the [`Transport`] impl
//! that hands each call to its part, and the small helpers the parts share.
//! The parts use this file and never one another: `bus`, `status`,
//! `liveness` and `wake` use only this file (the tests use `bus` and
//! `liveness` too).

mod bus;
mod liveness;
mod status;
#[cfg(test)]
mod tests;
mod wake;

pub use bus::{SCHEMA_PREFIX, encoding_of};

use crate::ZenohError;
use status::StatusServer;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Duration;
use vinebank_msg::{Schema, Topic, TopicFilter};
use vinebank_transport::{LivelinessEvent, PayloadFormat, Peer, Received, SubscriptionId, Transport, TransportError};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::Queryable;

enum Inbound {
    Data(SubscriptionId, Received),
    Live(LivelinessEvent),
    Wake,
    /// A status query for a peer served on demand, held until its runner answers.
    Asked(Peer, zenoh::query::Query),
}

/// Counters of what the transport dropped before any decoding.
#[derive(Debug, Default)]
pub struct ZenohCounters {
    /// Samples whose key is not one of the bank's topics.
    pub foreign_keys: AtomicU64,
    /// Liveliness tokens that name no peer of ours.
    pub foreign_tokens: AtomicU64,
    /// Data samples dropped because the inbox held
    /// [`INBOX_MAX_BYTES`](crate::tuning::INBOX_MAX_BYTES) or
    /// [`INBOX_MAX_SAMPLES`](crate::tuning::INBOX_MAX_SAMPLES) its runner had not taken yet.
    pub inbox_full: AtomicU64,
    /// Presses the stop tap dropped past [`ESTOP_TAP_DEPTH`](crate::tuning::ESTOP_TAP_DEPTH).
    pub estop_tap_full: AtomicU64,
    /// Data samples and their bytes in the inbox now.
    pub(crate) inbox_samples: AtomicU64,
    pub(crate) inbox_bytes: AtomicU64,
}

/// A vinebank participant on a Zenoh session.
pub struct ZenohTransport {
    session: zenoh::Session,
    bank: String,
    inbox_tx: flume::Sender<Inbound>,
    inbox: flume::Receiver<Inbound>,
    subs: BTreeMap<SubscriptionId, (Subscriber<()>, VecDeque<Received>)>,
    next_sub: u32,
    publishers: HashMap<Topic, Publisher<'static>>,
    encodings: HashMap<Schema, Encoding>,
    tokens: BTreeMap<Peer, LivelinessToken>,
    liveliness: Option<Subscriber<()>>,
    events: VecDeque<LivelinessEvent>,
    status: BTreeMap<Peer, StatusServer>,
    /// Queryables of the peers whose status is built when asked.
    on_demand: BTreeMap<Peer, Queryable<()>>,
    /// Queries waiting for their runner's answer.
    asked: Vec<(Peer, zenoh::query::Query)>,
    _sync: Queryable<()>,
    counters: Arc<ZenohCounters>,
    woken: bool,
    /// Subscriptions hear only other sessions (a gateway must not hear itself).
    others_only: bool,
    /// Called on Zenoh's thread after anything arrives (see `on_arrival`).
    arrival: Arc<std::sync::OnceLock<vinebank_transport::Waker>>,
    /// The inbox's bounds: bytes, samples (see [`Self::set_inbox_bounds`]).
    inbox_bounds: (u64, u64),
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport").field("zid", &self.session.zid().to_string()).field("bank", &self.bank).finish_non_exhaustive()
    }
}

/// What Zenoh reported at the call `context`, as a transport error.
fn other<E: Into<vinebank_transport::BoxError>>(context: &'static str) -> impl FnOnce(E) -> TransportError {
    move |e| TransportError::Backend { backend: "zenoh", context, source: e.into() }
}

fn sync_key(bank: &str, zid: &str) -> String {
    format!("vinebank/{bank}/_sync/{zid}")
}

impl ZenohTransport {
    /// Opens a session with `config` and joins bank `bank`.
    pub fn open(config: zenoh::Config, bank: &str) -> Result<Self, ZenohError> {
        let session = zenoh::open(config).wait().map_err(ZenohError::Open)?;
        let zid = session.zid().to_string();
        let sync = session
            .declare_queryable(sync_key(bank, &zid))
            .callback(|q| {
                let _ = q.reply(q.key_expr().clone(), Vec::<u8>::new()).wait();
            })
            .wait()
            .map_err(ZenohError::Open)?;
        let (inbox_tx, inbox) = flume::unbounded();
        Ok(Self {
            session,
            bank: bank.to_owned(),
            inbox_tx,
            inbox,
            subs: BTreeMap::new(),
            next_sub: 0,
            publishers: HashMap::new(),
            encodings: HashMap::new(),
            tokens: BTreeMap::new(),
            liveliness: None,
            events: VecDeque::new(),
            status: BTreeMap::new(),
            on_demand: BTreeMap::new(),
            asked: Vec::new(),
            _sync: sync,
            counters: Arc::default(),
            woken: false,
            others_only: false,
            arrival: Arc::default(),
            inbox_bounds: (crate::tuning::INBOX_MAX_BYTES as u64, crate::tuning::INBOX_MAX_SAMPLES as u64),
        })
    }

    /// Bounds the inbox of the subscriptions made from now on: bytes and
    /// samples not yet taken by the runner (defaults
    /// [`INBOX_MAX_BYTES`](crate::tuning::INBOX_MAX_BYTES) and
    /// [`INBOX_MAX_SAMPLES`](crate::tuning::INBOX_MAX_SAMPLES); the bank's
    /// `[transport] inbox_max_bytes`, `inbox_max_samples`; `None` keeps
    /// the bound as it is). A sample past either is dropped and counted;
    /// the stop and its release never are.
    pub fn set_inbox_bounds(&mut self, max_bytes: Option<u64>, max_samples: Option<u64>) {
        let (bytes, samples) = self.inbox_bounds;
        self.inbox_bounds = (max_bytes.unwrap_or(bytes), max_samples.unwrap_or(samples));
    }

    /// From now on, everything that arrives (a sample, a token change, a
    /// status query) also calls `waker` on Zenoh's thread: a runner that
    /// blocks on another transport (the gateway, on its iceoryx2 bus) wakes
    /// for Zenoh traffic too, instead of polling. Set once; later calls are ignored.
    pub fn on_arrival(&mut self, waker: vinebank_transport::Waker) {
        let _ = self.arrival.set(waker);
    }

    /// This session's Zenoh id.
    #[must_use]
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// The bank this transport speaks for.
    #[must_use]
    pub fn bank(&self) -> &str {
        &self.bank
    }

    /// What was dropped before decoding.
    #[must_use]
    pub fn counters(&self) -> &ZenohCounters {
        &self.counters
    }

    /// Waits until `other` and this session have seen each other's earlier
    /// traffic: a query to `other`'s sync queryable travels behind
    /// everything this session sent it, and the reply behind everything
    /// `other` sent before. Returns whether the reply came within `timeout`.
    /// Until `other` is known here (its queryable declared), a query finds
    /// no route and ends at once: it is asked again until `timeout`.
    pub fn barrier(&self, other_zid: &str, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            let replies = self.session.get(sync_key(&self.bank, other_zid)).timeout(left).wait().map_err(other("barrier"))?;
            while let Ok(reply) = replies.recv() {
                if reply.result().is_ok() {
                    return Ok(true);
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The underlying session, for tools in this crate.
    pub(crate) fn session(&self) -> &zenoh::Session {
        &self.session
    }

    fn dispatch(&mut self, item: Inbound) {
        match item {
            Inbound::Data(sub, r) => {
                self.counters.inbox_samples.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
                self.counters.inbox_bytes.fetch_sub(r.payload.len() as u64, std::sync::atomic::Ordering::Relaxed);
                if let Some((_, q)) = self.subs.get_mut(&sub) {
                    q.push_back(r);
                }
            }
            Inbound::Live(e) => self.events.push_back(e),
            Inbound::Wake => self.woken = true,
            Inbound::Asked(peer, q) => self.asked.push((peer, q)),
        }
    }

    fn drain_inbox(&mut self) {
        while let Ok(item) = self.inbox.try_recv() {
            self.dispatch(item);
        }
    }

    fn anything_waiting(&self) -> bool {
        !self.events.is_empty() || !self.asked.is_empty() || self.subs.values().any(|(_, q)| !q.is_empty())
    }
}

impl Transport for ZenohTransport {
    fn estop_tap(&mut self) -> Result<Option<Box<dyn vinebank_transport::EstopTap>>, TransportError> {
        self.open_estop_tap()
    }

    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        self.publish_message(topic, payload, format)
    }

    fn hear_only_others(&mut self) -> Result<(), TransportError> {
        // Subscriptions made from now on; the gateway calls this first.
        self.others_only = true;
        Ok(())
    }

    fn subscribe(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
        self.add_subscription(filter)
    }

    fn unsubscribe(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        self.remove_subscription(sub)
    }

    fn poll(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        self.drain_subscription(sub, out)
    }

    fn declare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        self.declare_alive_token(peer)
    }

    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        self.undeclare_alive_token(peer)
    }

    fn watch_liveliness(&mut self) -> Result<(), TransportError> {
        self.start_watching()
    }

    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.drain_liveliness(out)
    }

    fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        self.wait_for_arrival(timeout)
    }

    fn waker(&mut self) -> Option<vinebank_transport::Waker> {
        self.make_waker()
    }

    fn serve_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        self.serve_fixed_status(peer, json)
    }

    fn answer_status_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
        self.answer_queries(peer, build)
    }

    fn query_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        self.ask_status(peer, timeout)
    }
}

impl Drop for ZenohTransport {
    fn drop(&mut self) {
        // Tokens, subscribers and queryables go with the session.
        let _ = self.session.close().wait();
    }
}
