//! [`ZenohTransport`]: the transport trait over a Zenoh session.
//!
//! Zenoh calls our callbacks on its own threads; they only copy the sample
//! into one channel (the inbox). `poll` and `wait` read that channel on the
//! runner's thread, so the sans-IO cores never meet a Zenoh thread, and a
//! runner can block in `wait` and wake on the first sample.

use crate::ZenohError;
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use vinebank_msg::topic::{alive_arm_key, alive_coordinator_key, arm_status_key, coordinator_status_key};
use vinebank_msg::{ArmId, Schema, Topic, TopicFilter, TopicKind, schema_of};
use vinebank_transport::{LivelinessEvent, PayloadFormat, Peer, Received, SubscriptionId, Transport, TransportError};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Queryable;
use zenoh::sample::SampleKind;

/// The schema prefix of vinebank's postcard payloads: they travel as
/// `application/octet-stream;vinebank/<Type>/v<version>` (a known encoding
/// id with a schema costs less per sample than a custom encoding string).
pub const SCHEMA_PREFIX: &str = "vinebank/";

/// The Zenoh encoding of an encoded message: its type and wire version.
#[must_use]
pub fn encoding_of(payload: &[u8]) -> Encoding {
    match schema_of(payload) {
        Some(schema) => Encoding::APPLICATION_OCTET_STREAM.with_schema(format!("{SCHEMA_PREFIX}{schema}")),
        None => Encoding::APPLICATION_OCTET_STREAM,
    }
}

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
}

/// A status queryable and the answer it gives.
type StatusServer = (Queryable<()>, Arc<Mutex<Vec<u8>>>);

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
}

impl std::fmt::Debug for ZenohTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohTransport").field("zid", &self.session.zid().to_string()).field("bank", &self.bank).finish_non_exhaustive()
    }
}

fn other(e: impl std::fmt::Display) -> TransportError {
    TransportError::Other(e.to_string())
}

fn sync_key(bank: &str, zid: &str) -> String {
    format!("vinebank/{bank}/_sync/{zid}")
}

impl ZenohTransport {
    /// Opens a session with `config` and joins bank `bank`.
    pub fn open(config: zenoh::Config, bank: &str) -> Result<Self, ZenohError> {
        let session = zenoh::open(config).wait().map_err(|e| ZenohError::Open(e.to_string()))?;
        let zid = session.zid().to_string();
        let sync = session
            .declare_queryable(sync_key(bank, &zid))
            .callback(|q| {
                let _ = q.reply(q.key_expr().clone(), Vec::<u8>::new()).wait();
            })
            .wait()
            .map_err(|e| ZenohError::Open(e.to_string()))?;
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
        })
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
            let replies = self.session.get(sync_key(&self.bank, other_zid)).timeout(left).wait().map_err(other)?;
            while let Ok(reply) = replies.recv() {
                if reply.result().is_ok() {
                    return Ok(true);
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Whether at least one subscriber somewhere matches `topic` (for start-up:
    /// a put before the other side's subscriber is known is lost).
    pub fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        let publisher = self.publisher(topic)?;
        Ok(publisher.matching_status().wait().map_err(other)?.matching())
    }

    /// The underlying session, for tools in this crate.
    pub(crate) fn session(&self) -> &zenoh::Session {
        &self.session
    }

    fn publisher(&mut self, topic: &Topic) -> Result<&Publisher<'static>, TransportError> {
        if !self.publishers.contains_key(topic) {
            // Outcomes, assignments, detections, platform orders and the stop must arrive:
            // they block under congestion. State, heartbeats and odometry
            // are refreshed anyway: drop rather than stall.
            let (congestion, priority, express) = match topic.kind {
                // The stop alone on the highest priority, unbatched: no bulk traffic uses it.
                TopicKind::Estop | TopicKind::EstopRelease => (CongestionControl::Block, Priority::RealTime, true),
                TopicKind::ArmOutcome
                | TopicKind::ArmAssignment
                | TopicKind::Detections
                | TopicKind::SceneApples
                | TopicKind::PlatformCommand => (CongestionControl::Block, Priority::Data, false),
                _ => (CongestionControl::Drop, Priority::Data, false),
            };
            let p = self
                .session
                .declare_publisher(topic.key_expr(&self.bank))
                .congestion_control(congestion)
                .priority(priority)
                .express(express)
                .wait()
                .map_err(other)?;
            self.publishers.insert(*topic, p);
        }
        self.publishers.get(topic).ok_or(TransportError::Closed)
    }

    fn encoding(&mut self, payload: &[u8], format: PayloadFormat) -> Encoding {
        match format {
            PayloadFormat::Json => Encoding::APPLICATION_JSON,
            PayloadFormat::Postcard => match schema_of(payload) {
                Some(schema) => self.encodings.entry(schema).or_insert_with(|| encoding_of(payload)).clone(),
                None => Encoding::APPLICATION_OCTET_STREAM,
            },
        }
    }

    fn dispatch(&mut self, item: Inbound) {
        match item {
            Inbound::Data(sub, r) => {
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

    fn status_key(&self, peer: Peer) -> String {
        match peer {
            Peer::Arm(a) => arm_status_key(&self.bank, a),
            Peer::Coordinator => coordinator_status_key(&self.bank),
        }
    }

    fn alive_key(&self, peer: Peer) -> String {
        match peer {
            Peer::Arm(a) => alive_arm_key(&self.bank, a),
            Peer::Coordinator => alive_coordinator_key(&self.bank),
        }
    }
}

fn peer_of(bank: &str, key: &str) -> Option<Peer> {
    let rest = key.strip_prefix("vinebank/")?.strip_prefix(bank)?.strip_prefix("/alive/")?;
    if rest == "coordinator" {
        return Some(Peer::Coordinator);
    }
    rest.strip_prefix("arm/")?.parse().ok().map(|id| Peer::Arm(ArmId(id)))
}

fn format_of(encoding: &Encoding) -> PayloadFormat {
    if *encoding == Encoding::APPLICATION_JSON {
        return PayloadFormat::Json;
    }
    // Only JSON with a schema (`application/json;...`) is left to find: the
    // cheap comparison above takes the common case without a string.
    let text: Cow<'_, str> = encoding.into();
    if text.starts_with("application/json") { PayloadFormat::Json } else { PayloadFormat::Postcard }
}

/// Emergency stops straight from Zenoh's callback to the control loop: the
/// callback copies the payload into a channel the control thread drains
/// every period; the runner's inbox and thread are not on the way.
struct ZenohEstopTap {
    rx: std::sync::mpsc::Receiver<Vec<u8>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl vinebank_transport::EstopTap for ZenohEstopTap {
    fn poll(&mut self, out: &mut Vec<Vec<u8>>) -> Result<(), TransportError> {
        out.extend(self.rx.try_iter());
        Ok(())
    }
}

impl Transport for ZenohTransport {
    fn estop_tap(&mut self) -> Result<Option<Box<dyn vinebank_transport::EstopTap>>, TransportError> {
        let (tx, rx) = std::sync::mpsc::channel();
        let sub = self
            .session
            .declare_subscriber(Topic::bank(TopicKind::Estop).key_expr(&self.bank))
            .callback(move |sample| {
                let _ = tx.send(sample.payload().to_bytes().into_owned());
            })
            .wait()
            .map_err(other)?;
        Ok(Some(Box::new(ZenohEstopTap { rx, _sub: sub })))
    }

    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        let encoding = self.encoding(payload, format);
        let publisher = self.publisher(topic)?;
        publisher.put(payload.to_vec()).encoding(encoding).wait().map_err(other)
    }

    fn hear_only_others(&mut self) -> Result<(), TransportError> {
        // Subscriptions made from now on; the gateway calls this first.
        self.others_only = true;
        Ok(())
    }

    fn subscribe(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
        let id = SubscriptionId(self.next_sub);
        self.next_sub += 1;
        let tx = self.inbox_tx.clone();
        let bank = self.bank.clone();
        let counters = Arc::clone(&self.counters);
        let arrival = Arc::clone(&self.arrival);
        let sub = self
            .session
            .declare_subscriber(filter.key_expr(&self.bank))
            .allowed_origin(if self.others_only { zenoh::sample::Locality::Remote } else { zenoh::sample::Locality::Any })
            .callback(move |sample| {
                let Some(topic) = Topic::from_key_expr(&bank, sample.key_expr().as_str()) else {
                    counters.foreign_keys.fetch_add(1, Ordering::Relaxed);
                    return;
                };
                let received = Received { topic, payload: sample.payload().to_bytes().into_owned(), format: format_of(sample.encoding()) };
                let _ = tx.send(Inbound::Data(id, received));
                if let Some(w) = arrival.get() {
                    w();
                }
            })
            .wait()
            .map_err(other)?;
        self.subs.insert(id, (sub, VecDeque::new()));
        Ok(id)
    }

    fn unsubscribe(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        let (s, _) = self.subs.remove(&sub).ok_or(TransportError::UnknownSubscription(sub))?;
        s.undeclare().wait().map_err(other)
    }

    fn poll(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        self.drain_inbox();
        let (_, q) = self.subs.get_mut(&sub).ok_or(TransportError::UnknownSubscription(sub))?;
        out.extend(q.drain(..));
        Ok(())
    }

    fn declare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        if !self.tokens.contains_key(&peer) {
            let token = self.session.liveliness().declare_token(self.alive_key(peer)).wait().map_err(other)?;
            self.tokens.insert(peer, token);
        }
        Ok(())
    }

    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        if let Some(token) = self.tokens.remove(&peer) {
            token.undeclare().wait().map_err(other)?;
        }
        Ok(())
    }

    fn watch_liveliness(&mut self) -> Result<(), TransportError> {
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
            .map_err(other)?;
        self.liveliness = Some(sub);
        Ok(())
    }

    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.drain_inbox();
        out.extend(self.events.drain(..));
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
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

    fn waker(&mut self) -> Option<vinebank_transport::Waker> {
        let tx = self.inbox_tx.clone();
        Some(Box::new(move || {
            let _ = tx.send(Inbound::Wake);
        }))
    }

    fn serve_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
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
            .map_err(other)?;
        self.status.insert(peer, (queryable, slot));
        Ok(())
    }

    fn answer_status_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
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
                .map_err(other)?;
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

    fn query_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        let replies = self.session.get(self.status_key(peer)).timeout(timeout).wait().map_err(other)?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                return Ok(Some(sample.payload().to_bytes().into_owned()));
            }
        }
        Ok(None)
    }
}

impl Drop for ZenohTransport {
    fn drop(&mut self) {
        // Tokens, subscribers and queryables go with the session.
        let _ = self.session.close().wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{free_port, loopback_config};
    use vinebank_transport::conformance::{self, Harness};

    /// Sessions on loopback, each listening on a free port and connected to
    /// every earlier one (peers do not relay since Zenoh 1.9: a full mesh).
    struct Loopback {
        ports: Vec<u16>,
        bank: String,
    }

    impl Harness for Loopback {
        type Endpoint = ZenohTransport;
        fn endpoint(&mut self) -> ZenohTransport {
            let port = free_port().expect("free port");
            let t = ZenohTransport::open(loopback_config(port, &self.ports).expect("config"), &self.bank).expect("open");
            self.ports.push(port);
            t
        }
        fn settle(&mut self, endpoints: &mut [&mut ZenohTransport]) {
            if endpoints.len() == 1 {
                // Nobody to meet: give a departure or late sample time to arrive.
                let _ = endpoints[0].wait(Duration::from_millis(200));
                return;
            }
            for i in 0..endpoints.len() {
                for j in 0..endpoints.len() {
                    if i != j {
                        let zid = endpoints[j].zid();
                        assert!(endpoints[i].barrier(&zid, Duration::from_secs(5)).expect("barrier"), "no barrier reply from {zid}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_zenoh_transport_passes_the_conformance_suite() {
        let mut n = 0;
        conformance::run_all(&mut || {
            n += 1;
            Loopback { ports: Vec::new(), bank: format!("conformance-{}-{n}", std::process::id()) }
        });
    }

    #[test]
    fn a_status_served_on_demand_is_built_once_per_turn_with_queries() {
        let mut h = Loopback { ports: Vec::new(), bank: format!("on-demand-{}", std::process::id()) };
        let mut server = h.endpoint();
        let mut asker = h.endpoint();
        let peer = Peer::Coordinator;
        let mut builds = 0;
        assert_eq!(server.answer_status_queries(peer, &mut || -> Vec<u8> { panic!("built though nobody asked") }).expect("serve"), 0);
        h.settle(&mut [&mut server, &mut asker]);
        std::thread::scope(|scope| {
            let asking = scope.spawn(move || {
                let a = asker.query_status(peer, Duration::from_secs(10)).expect("query");
                let b = asker.query_status(peer, Duration::from_secs(10)).expect("query");
                (a, b)
            });
            let mut answered = 0;
            while answered < 2 {
                // The runner's turn: it sleeps until the query arrives.
                server.wait(Duration::from_secs(10)).expect("wait");
                answered += server
                    .answer_status_queries(peer, &mut || {
                        builds += 1;
                        format!("{{\"build\":{builds}}}").into_bytes()
                    })
                    .expect("answer");
            }
            let (a, b) = asking.join().expect("asker");
            assert_eq!(a.as_deref(), Some(&b"{\"build\":1}"[..]), "built when asked");
            assert_eq!(b.as_deref(), Some(&b"{\"build\":2}"[..]), "a later query gets a later build");
        });
        assert_eq!(builds, 2, "one build per turn with queries, none without");
    }

    #[test]
    fn a_waker_ends_a_wait_early() {
        let port = free_port().expect("port");
        let mut t = ZenohTransport::open(loopback_config(port, &[]).expect("config"), "waker").expect("open");
        let wake = t.waker().expect("zenoh can block");
        let waker = std::thread::spawn(wake);
        let started = std::time::Instant::now();
        let got = t.wait(Duration::from_secs(30)).expect("wait");
        waker.join().expect("waker thread");
        assert!(!got, "woken, but no traffic waits");
        assert!(started.elapsed() < Duration::from_secs(10), "the wait was not ended by the waker");
    }

    #[test]
    fn payloads_are_tagged_with_type_and_version() {
        let m =
            vinebank_msg::Message::Heartbeat(vinebank_msg::Heartbeat { arm: None, seq: 1, time_s: 0.0, epoch: 1, starts: 1, stop: None });
        let tag = encoding_of(&vinebank_msg::encode(&m)).to_string();
        assert_eq!(tag, format!("application/octet-stream;vinebank/Heartbeat/v{}", vinebank_msg::WIRE_VERSION));
        assert_eq!(format_of(&Encoding::APPLICATION_JSON), PayloadFormat::Json);
        assert_eq!(format_of(&Encoding::from("application/json;utf-8")), PayloadFormat::Json);
        assert_eq!(format_of(&encoding_of(&vinebank_msg::encode(&m))), PayloadFormat::Postcard);
    }

    #[test]
    fn liveliness_keys_name_peers_of_this_bank_only() {
        assert_eq!(peer_of("b", "vinebank/b/alive/arm/3"), Some(Peer::Arm(ArmId(3))));
        assert_eq!(peer_of("b", "vinebank/b/alive/coordinator"), Some(Peer::Coordinator));
        assert_eq!(peer_of("b", "vinebank/c/alive/arm/3"), None);
        assert_eq!(peer_of("b", "vinebank/b/alive/arm/x"), None);
    }

    #[test]
    fn samples_on_foreign_keys_are_counted_and_dropped() {
        let (pa, pb) = (free_port().expect("port"), free_port().expect("port"));
        let bank = format!("foreign-{}", std::process::id());
        let mut a = ZenohTransport::open(loopback_config(pa, &[]).expect("config"), &bank).expect("open");
        let mut b = ZenohTransport::open(loopback_config(pb, &[pa]).expect("config"), &bank).expect("open");
        // A subscription to every arm's state also matches keys like `arm/x/state`.
        let s = b.subscribe(TopicFilter::all(TopicKind::ArmState)).expect("subscribe");
        assert!(a.barrier(&b.zid(), Duration::from_secs(5)).expect("barrier"));
        a.session().put(format!("vinebank/{bank}/arm/x/state"), vec![1u8]).wait().expect("put");
        a.publish(&Topic::arm(TopicKind::ArmState, ArmId(1)), &[2]).expect("publish");
        assert!(a.barrier(&b.zid(), Duration::from_secs(5)).expect("barrier"));
        let mut got = Vec::new();
        b.poll(s, &mut got).expect("poll");
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(b.counters().foreign_keys.load(Ordering::Relaxed), 1);
    }
}
