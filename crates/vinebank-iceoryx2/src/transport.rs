//! [`Iceoryx2Transport`]: the transport trait over iceoryx2 shared memory.
//!
//! One bank is a handful of iceoryx2 services under `vinebank/<bank>/`:
//!
//! * `bus/latest` and `bus/reliable`: publish-subscribe of byte slices behind
//!   an [`Envelope`]. Every endpoint has one publisher and one subscriber on
//!   each; a subscription is a filter applied on receipt (a bank's topic
//!   set is small and closed, so one bus beats a service per topic and a
//!   wildcard search). `latest` overflows safely (the oldest sample goes,
//!   the publisher never waits); `reliable` does not overflow: a publisher
//!   waits for a full reader, at most [`BACKPRESSURE_LIMIT`], then gives
//!   that reader up and counts it (a reader hung that long is a fault the
//!   liveness check reports).
//! * `bus/wake`: an event service. A publisher notifies every listener, so
//!   a runner blocks in [`Transport::wait`] instead of polling.
//! * `status/arm/<id>`, `status/coordinator`: the answers of status queries,
//!   which travel on the reliable bus. An answer built on demand is built by
//!   the runner when it calls `answer_status_queries`; a fixed answer (set
//!   with `serve_status`) is given by a small thread of the endpoint with
//!   its own endpoint, so a query is answered even while the runner is
//!   busy, as over Zenoh.
//! * Liveliness: one iceoryx2 node per declared peer, named
//!   `vinebank/<bank>/alive/<peer>`. A watcher lists the nodes (at most every
//!   [`LIVENESS_CHECK`]); a SIGKILLed process's nodes are `Dead`, reported
//!   gone and cleaned up (its stale ports too).
//!
//! Messages larger than one sample are cut into fragments on the reliable
//! bus and joined on receipt (the reliable bus delivers in order, without loss).

use crate::envelope::{BusClass, Envelope, EnvelopeKind, class_of};
use crate::{BusSettings, Iceoryx2Error};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vinebank_msg::{Topic, TopicFilter};
use vinebank_transport::{LivelinessEvent, PayloadFormat, Peer, Received, SubscriptionId, Transport, TransportError, Waker};

/// How long a publisher of must-not-lose traffic waits for a full reader
/// before it gives that reader up (counted in [`BusCounters::undelivered`]).
pub const BACKPRESSURE_LIMIT: Duration = Duration::from_secs(2);
/// How long a reader that held a publisher up for [`BACKPRESSURE_LIMIT`]
/// is waited for, per sample, while it is remembered as hung.
pub const HUNG_READER_PATIENCE: Duration = Duration::from_millis(5);
/// How long a hung reader is remembered after it last held a publisher up.
pub const HUNG_READER_MEMORY: Duration = Duration::from_secs(10);
/// How often a watcher looks at the processes of the peers it saw alive:
/// the bound on how late a SIGKILLed peer is reported gone (plus one
/// runner turn). Cheap: one `/proc` read per peer.
pub const LIVENESS_CHECK: Duration = Duration::from_millis(20);
/// How often a watcher lists every node (new peers, and the resources of
/// dead processes to remove). A declaration or withdrawal wakes watchers
/// for a listing at once; this catches the rest. A listing of a bank's
/// nodes costs milliseconds.
pub const FULL_LIST_PERIOD: Duration = Duration::from_millis(500);
/// How long a server waits for a service that is being created or removed
/// by another process (or was left half made by a SIGKILLed one) before it
/// gives up: iceoryx2's own open-or-create waits only its creation timeout.
pub const SERVICE_SETTLE_LIMIT: Duration = Duration::from_secs(5);

/// A peer seen alive: its process and node.
struct Watched {
    pid: u32,
    node: u128,
}

/// Whether process `pid` runs (exists, and is not a zombie).
fn process_alive(pid: u32) -> bool {
    if pid == 0 {
        return true; // unknown: leave it to the node listing
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // "pid (comm) S ...": the state follows the last ')'.
        Ok(stat) => {
            stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next()).is_none_or(|state| state != 'Z' && state != 'X')
        }
        Err(_) => !std::path::Path::new("/proc/self").exists(), // no /proc: cannot tell here
    }
}
/// The wake event of traffic.
const TRAFFIC_EVENT: EventId = EventId::new(0);
/// The longest a status query waits for its answer without draining its own bus readers.
const STATUS_WAIT_SLICE: Duration = Duration::from_millis(10);
/// The wake event of a peer declared or withdrawn: watchers list the nodes
/// at once instead of at their next check.
const LIVENESS_EVENT: EventId = EventId::new(1);
/// The wake event of a [`Waker`]: the runner has work of its own.
const WAKER_EVENT: EventId = EventId::new(2);

/// What the bus counted: per endpoint, since it was opened.
#[derive(Debug, Default)]
pub struct BusCounters {
    /// Samples received (fragments count one each).
    pub received: AtomicU64,
    /// Samples a publisher's sequence skipped (lost on the way: only the
    /// latest-value bus may lose).
    pub gaps: AtomicU64,
    /// Samples that came twice or out of order (must stay 0).
    pub repeats: AtomicU64,
    /// Samples whose envelope names no topic of ours, or fragments that
    /// did not join: dropped before decoding.
    pub malformed: AtomicU64,
    /// Deliveries given up after [`BACKPRESSURE_LIMIT`].
    pub undelivered: AtomicU64,
}

/// The per-publisher sequence check of one bus class.
#[derive(Default)]
struct SeqCheck {
    last: HashMap<u64, u64>,
}

impl SeqCheck {
    /// Records `seq` of `publisher`; false if it is a repeat (drop the sample).
    fn accept(&mut self, publisher: u64, seq: u64, counters: &BusCounters) -> bool {
        let last = self.last.entry(publisher).or_insert(0);
        if seq <= *last {
            counters.repeats.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        if *last != 0 && seq > *last + 1 {
            counters.gaps.fetch_add(seq - *last - 1, Ordering::Relaxed);
        }
        *last = seq;
        true
    }
}

/// A message being joined from its fragments.
struct Partial {
    topic: Topic,
    format: PayloadFormat,
    next: u32,
    fragments: u32,
    bytes: Vec<u8>,
}

struct Bus<S: Service> {
    factory: PubSubFactory<S, [u8], Envelope>,
    publisher: Publisher<S, [u8], Envelope>,
    /// Made by the first subscription that needs it: an endpoint that never
    /// reads a bus must not hold a reader's place (a reliable publisher
    /// would wait for it).
    subscriber: Option<Subscriber<S, [u8], Envelope>>,
    buffer: usize,
    seq: u64,
    check: SeqCheck,
    /// Bytes per sample (fragments beyond it).
    sample_len: usize,
}

/// The status service of one peer.
struct StatusPort<S: Service> {
    publisher: Publisher<S, [u8], u64>,
}

type StatusFactory<S> = PubSubFactory<S, [u8], u64>;

/// A vinebank participant on a host's iceoryx2 bus. `S` is the iceoryx2
/// service type: `ipc_threadsafe::Service` between processes (see
/// [`crate::IpcTransport`]), `local_threadsafe::Service` inside one process.
pub struct Iceoryx2Transport<S: Service> {
    node: Node<S>,
    settings: BusSettings,
    id: u64,
    latest: Bus<S>,
    reliable: Bus<S>,
    wake_factory: iceoryx2::service::port_factory::event::PortFactory<S>,
    notifier: Notifier<S>,
    listener: Listener<S>,
    subs: BTreeMap<SubscriptionId, (TopicFilter, VecDeque<Received>)>,
    next_sub: u32,
    partials: HashMap<u64, Partial>,
    alive_nodes: BTreeMap<Peer, Node<S>>,
    watching: bool,
    seen_alive: BTreeMap<Peer, Watched>,
    /// Nodes of processes seen dead that iceoryx2 may still call alive (zombies).
    dead_nodes: BTreeSet<u128>,
    /// Nodes of dead processes whose resources are still to be removed:
    /// removed on a later turn, so that the removal (tens of milliseconds
    /// on a loaded machine) never delays a `Gone`.
    stale: Vec<iceoryx2::node::DeadNodeView<S>>,
    last_liveness: Option<Instant>,
    last_full_list: Option<Instant>,
    full_list_due: bool,
    events: VecDeque<LivelinessEvent>,
    status_ports: BTreeMap<Peer, StatusPort<S>>,
    /// The thread that gives the answers set with `serve_status`.
    fixed: Option<FixedStatusServer>,
    /// Status queries waiting for their runner: (peer, query id).
    asked: Vec<(Peer, u64)>,
    /// Wakes the threads that give fixed status answers (made by the first query).
    status_notifier: Option<Notifier<S>>,
    /// Tells askers that a status answer went out (`status/answered`; made by the first answer).
    answered_notifier: Option<Notifier<S>>,
    /// Where an asker waits for its answer (made by the first query).
    answered_listener: Option<Listener<S>>,
    counters: Arc<BusCounters>,
}

fn err(context: &str, e: impl std::fmt::Debug) -> TransportError {
    TransportError::Other(format!("iceoryx2 {context}: {e:?}"))
}

fn random_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    h.finish().max(1)
}

impl<S: Service> Iceoryx2Transport<S> {
    /// Opens (creating where needed) the bank's bus under `settings`.
    ///
    /// # Errors
    /// [`Iceoryx2Error`] if a name is invalid or a service cannot be opened
    /// (for example a service of the same name with other limits).
    pub fn open(settings: &BusSettings) -> Result<Self, Iceoryx2Error> {
        Self::open_with(settings, "bus/wake")
    }

    /// Opens an endpoint whose `wait` wakes on the event service `wake`
    /// (`bus/wake`: all traffic; `status/wake`: status queries only, for
    /// the thread that gives fixed answers, which must not wake on every
    /// publication of the bank).
    fn open_with(settings: &BusSettings, wake: &str) -> Result<Self, Iceoryx2Error> {
        let config = settings.iceoryx2_config()?;
        let node = NodeBuilder::new()
            .name(&node_name(&format!("vinebank/{}/endpoint", settings.bank))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| Iceoryx2Error::Open(format!("node: {e:?}")))?;
        let id = random_id();
        let latest = open_bus(&node, settings, BusClass::Latest)?;
        let reliable = open_bus(&node, settings, BusClass::Reliable)?;
        let bus_wake = open_event(&node, settings, "bus/wake")?;
        let notifier = bus_wake.notifier_builder().create().map_err(|e| Iceoryx2Error::Open(format!("notifier: {e:?}")))?;
        let wake_factory = if wake == "bus/wake" { bus_wake } else { open_event(&node, settings, wake)? };
        let listener = wake_factory.listener_builder().create().map_err(|e| Iceoryx2Error::Open(format!("listener: {e:?}")))?;
        Ok(Self {
            node,
            settings: settings.clone(),
            id,
            latest,
            reliable,
            wake_factory,
            notifier,
            listener,
            subs: BTreeMap::new(),
            next_sub: 0,
            partials: HashMap::new(),
            alive_nodes: BTreeMap::new(),
            watching: false,
            seen_alive: BTreeMap::new(),
            dead_nodes: BTreeSet::new(),
            stale: Vec::new(),
            last_liveness: None,
            last_full_list: None,
            full_list_due: false,
            events: VecDeque::new(),
            status_ports: BTreeMap::new(),
            fixed: None,
            asked: Vec::new(),
            status_notifier: None,
            answered_notifier: None,
            answered_listener: None,
            counters: Arc::new(BusCounters::default()),
        })
    }

    /// What this endpoint counted.
    #[must_use]
    pub fn counters(&self) -> Arc<BusCounters> {
        Arc::clone(&self.counters)
    }

    fn bus(&mut self, class: BusClass) -> &mut Bus<S> {
        match class {
            BusClass::Latest => &mut self.latest,
            BusClass::Reliable => &mut self.reliable,
        }
    }

    fn send(&mut self, class: BusClass, mut envelope: Envelope, payload: &[u8]) -> Result<(), TransportError> {
        let chunk = self.bus(class).sample_len.max(1);
        let fragments = payload.len().div_ceil(chunk).max(1);
        envelope.fragments = u32::try_from(fragments).map_err(|_| err("send", "message too large"))?;
        envelope.publisher = self.id;
        for i in 0..fragments {
            let piece = &payload[(i * chunk).min(payload.len())..((i + 1) * chunk).min(payload.len())];
            if class == BusClass::Reliable {
                // Our own reader hears our samples too: keep it drained, or a
                // burst longer than its buffer would make us wait for ourselves.
                self.pump_bus(class)?;
            }
            let counters = Arc::clone(&self.counters);
            let bus = self.bus(class);
            bus.seq += 1;
            envelope.seq = bus.seq;
            envelope.fragment = i as u32;
            let mut sample = bus.publisher.loan_slice_uninit(piece.len()).map_err(|e| err("loan", e))?;
            *sample.user_header_mut() = envelope;
            let sample = sample.write_from_slice(piece);
            if sample.send().is_err() {
                counters.undelivered.fetch_add(1, Ordering::Relaxed);
            }
            if fragments > 1 {
                // Readers must drain a long message while it is being sent,
                // or a full reader would hold us back until it next wakes.
                let _ = self.notifier.notify_with_custom_event_id(TRAFFIC_EVENT);
            }
        }
        let _ = self.notifier.notify_with_custom_event_id(TRAFFIC_EVENT);
        Ok(())
    }

    /// Receives everything waiting on both buses into the subscriptions'
    /// queues; status queries for peers served here are answered or queued.
    fn pump(&mut self) -> Result<(), TransportError> {
        self.pump_bus(BusClass::Reliable)?;
        self.pump_bus(BusClass::Latest)
    }

    /// Starts reading `class` (idempotent).
    fn read_bus(&mut self, class: BusClass) -> Result<(), TransportError> {
        let bus = self.bus(class);
        if bus.subscriber.is_none() {
            bus.subscriber = Some(bus.factory.subscriber_builder().buffer_size(bus.buffer).create().map_err(|e| err("subscriber", e))?);
        }
        Ok(())
    }

    fn pump_bus(&mut self, class: BusClass) -> Result<(), TransportError> {
        loop {
            let counters = &self.counters;
            let bus = match class {
                BusClass::Latest => &mut self.latest,
                BusClass::Reliable => &mut self.reliable,
            };
            let Some(subscriber) = bus.subscriber.as_ref() else { return Ok(()) };
            let Some(sample) = subscriber.receive().map_err(|e| err("receive", e))? else { return Ok(()) };
            let envelope = *sample.user_header();
            if envelope.publisher == self.id {
                continue; // our own publication
            }
            counters.received.fetch_add(1, Ordering::Relaxed);
            if !bus.check.accept(envelope.publisher, envelope.seq, counters) {
                continue;
            }
            let bytes: Vec<u8> = sample.payload().to_vec();
            drop(sample);
            if envelope.kind == EnvelopeKind::StatusQuery as u32 {
                if let Some(peer) = envelope.peer() {
                    self.on_query(peer, envelope.query);
                }
                continue;
            }
            let (Some(topic), Some(format)) = (envelope.topic(), envelope.payload_format()) else {
                self.counters.malformed.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            let whole = if envelope.fragments <= 1 { Some(bytes) } else { self.join(envelope, topic, format, &bytes) };
            if let Some(payload) = whole {
                for (filter, queue) in self.subs.values_mut() {
                    if filter.matches(&topic) {
                        queue.push_back(Received { topic, payload: payload.clone(), format });
                    }
                }
            }
        }
    }

    fn join(&mut self, e: Envelope, topic: Topic, format: PayloadFormat, bytes: &[u8]) -> Option<Vec<u8>> {
        if e.fragment == 0 {
            if self.partials.remove(&e.publisher).is_some() {
                self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
            self.partials.insert(e.publisher, Partial { topic, format, next: 0, fragments: e.fragments, bytes: Vec::new() });
        }
        let Some(p) = self.partials.get_mut(&e.publisher) else {
            self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        if p.next != e.fragment || p.fragments != e.fragments || p.topic != topic || p.format != format {
            self.partials.remove(&e.publisher);
            self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        p.bytes.extend_from_slice(bytes);
        p.next += 1;
        if p.next == p.fragments { self.partials.remove(&e.publisher).map(|p| p.bytes) } else { None }
    }

    fn on_query(&mut self, peer: Peer, query: u64) {
        if self.status_ports.contains_key(&peer) {
            self.asked.push((peer, query));
        }
    }

    /// The builder of `peer`'s status service, with the settings every
    /// participant must agree on.
    fn status_builder(&self, peer: Peer) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<[u8], u64, S>, TransportError> {
        Ok(self
            .node
            .service_builder(&service_name(&status_service(&self.settings.bank, peer)).map_err(|e| err("status name", e))?)
            .publish_subscribe::<[u8]>()
            .user_header::<u64>()
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .enable_safe_overflow(true)
            .max_publishers(2)
            .max_subscribers(self.settings.max_endpoints)
            .max_nodes(self.settings.max_endpoints * 2))
    }

    /// Opens (or creates) `peer`'s status service for its server. A service
    /// that another process is creating or removing at this very moment, or
    /// that a SIGKILLed creator left half made, is waited for (the dead are
    /// cleaned up between tries) up to [`SERVICE_SETTLE_LIMIT`].
    fn status_factory(&self, peer: Peer) -> Result<StatusFactory<S>, TransportError> {
        let t0 = Instant::now();
        loop {
            match self.status_builder(peer)?.open_or_create() {
                Ok(f) => return Ok(f),
                Err(
                    e @ (PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        PublishSubscribeOpenError::HangsInCreation | PublishSubscribeOpenError::IsMarkedForDestruction,
                    )
                    | PublishSubscribeOpenOrCreateError::SystemInFlux),
                ) => {
                    if t0.elapsed() >= SERVICE_SETTLE_LIMIT {
                        return Err(err("status service", e));
                    }
                    remove_dead_nodes::<S>(self.node.config());
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => return Err(err("status service", e)),
            }
        }
    }

    fn status_port(&mut self, peer: Peer) -> Result<&mut StatusPort<S>, TransportError> {
        if !self.status_ports.contains_key(&peer) {
            let factory = self.status_factory(peer)?;
            let publisher = factory
                .publisher_builder()
                .initial_max_slice_len(16 * 1024)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .create()
                .map_err(|e| err("status publisher", e))?;
            self.status_ports.insert(peer, StatusPort { publisher });
        }
        Ok(self.status_ports.get_mut(&peer).expect("inserted above"))
    }

    fn publish_status(&mut self, peer: Peer, query: u64, json: &[u8]) -> Result<(), TransportError> {
        let port = self.status_port(peer)?;
        let mut sample = port.publisher.loan_slice_uninit(json.len()).map_err(|e| err("status loan", e))?;
        *sample.user_header_mut() = query;
        sample.write_from_slice(json).send().map_err(|e| err("status send", e))?;
        if self.answered_notifier.is_none() {
            let factory = open_event(&self.node, &self.settings, "status/answered").map_err(|e| err("status/answered", e))?;
            self.answered_notifier = Some(factory.notifier_builder().create().map_err(|e| err("answer notifier", e))?);
        }
        if let Some(n) = &self.answered_notifier {
            let _ = n.notify_with_custom_event_id(TRAFFIC_EVENT);
        }
        Ok(())
    }

    fn check_liveness(&mut self, force: bool) -> Result<(), TransportError> {
        if !self.watching {
            return Ok(());
        }
        self.full_list_due |= force;
        if !self.events.is_empty() {
            // Whatever is found out now can wait until the runner has heard
            // what is already known: a full listing (tens of milliseconds in
            // a debug build) must not hold a `Gone` back.
            return Ok(());
        }
        if !self.stale.is_empty() {
            for view in self.stale.drain(..) {
                // A dead process's ports stay in the services until someone
                // removes them; a reader that died must not hold back publishers.
                self.dead_nodes.remove(&view.id().value());
                let _ = view.try_remove_stale_resources();
            }
        }
        let now = Instant::now();
        let full_due = self.full_list_due || self.last_full_list.is_none_or(|t| now.duration_since(t) >= FULL_LIST_PERIOD);
        if full_due {
            return self.list_nodes();
        }
        if self.last_liveness.is_some_and(|t| now.duration_since(t) < LIVENESS_CHECK) {
            return Ok(());
        }
        // Between full listings (which cost milliseconds for a bank's
        // nodes), look only at the processes of the peers seen alive: a
        // SIGKILLed process is gone from /proc (or a zombie) at once.
        let mut died = Vec::new();
        for (peer, w) in &self.seen_alive {
            if !process_alive(w.pid) {
                died.push(*peer);
            }
        }
        for peer in died {
            if let Some(w) = self.seen_alive.remove(&peer) {
                self.dead_nodes.insert(w.node);
                self.events.push_back(LivelinessEvent::Gone(peer));
                self.full_list_due = true; // clean up after it at the next turn
            }
        }
        self.last_liveness = Some(Instant::now());
        Ok(())
    }

    /// Lists the nodes: who is alive, who is new, and what the dead left behind.
    fn list_nodes(&mut self) -> Result<(), TransportError> {
        let prefix = format!("vinebank/{}/alive/", self.settings.bank);
        let mut alive: BTreeMap<Peer, Watched> = BTreeMap::new();
        let mut dead = Vec::new();
        let dead_nodes = &self.dead_nodes;
        Node::<S>::list(self.node.config(), |state| {
            match state {
                NodeState::Alive(view) => {
                    let node = view.id().value();
                    if let Some(d) = view.details().as_ref()
                        && let Some(peer) = peer_of_name(d.name().as_str(), &prefix)
                        && !dead_nodes.contains(&node)
                    {
                        let pid = u32::try_from(d.process_id().value()).unwrap_or(0);
                        // A zombie still holds its node's locks: iceoryx2 calls it alive.
                        if process_alive(pid) {
                            alive.insert(peer, Watched { pid, node });
                        }
                    }
                }
                NodeState::Dead(view) => dead.push(view),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err("node list", e))?;
        for gone in self.seen_alive.keys().filter(|p| !alive.contains_key(p)) {
            self.events.push_back(LivelinessEvent::Gone(*gone));
        }
        for new in alive.keys().filter(|p| !self.seen_alive.contains_key(p)) {
            self.events.push_back(LivelinessEvent::Alive(*new));
        }
        self.seen_alive = alive;
        // Removed at the next turn with nothing to report (see `stale`).
        self.stale = dead;
        self.full_list_due = false;
        self.last_full_list = Some(Instant::now());
        self.last_liveness = self.last_full_list;
        Ok(())
    }

    fn anything_waiting(&self) -> bool {
        !self.events.is_empty() || !self.asked.is_empty() || self.subs.values().any(|(_, q)| !q.is_empty())
    }
}

/// Removes what SIGKILLed processes left behind under `config`'s prefix.
pub(crate) fn remove_dead_nodes<S: Service>(config: &Config) {
    let mut dead = Vec::new();
    let _ = Node::<S>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
}

fn peer_of_name(name: &str, prefix: &str) -> Option<Peer> {
    match name.strip_prefix(prefix)? {
        "coordinator" => Some(Peer::Coordinator),
        rest => rest.strip_prefix("arm/")?.parse().ok().map(|a| Peer::Arm(vinebank_msg::ArmId(a))),
    }
}

fn alive_name(bank: &str, peer: Peer) -> String {
    match peer {
        Peer::Arm(a) => format!("vinebank/{bank}/alive/arm/{}", a.0),
        Peer::Coordinator => format!("vinebank/{bank}/alive/coordinator"),
    }
}

fn status_service(bank: &str, peer: Peer) -> String {
    match peer {
        Peer::Arm(a) => format!("vinebank/{bank}/status/arm/{}", a.0),
        Peer::Coordinator => format!("vinebank/{bank}/status/coordinator"),
    }
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, Iceoryx2Error> {
    ServiceName::new(name).map_err(|e| Iceoryx2Error::Name(format!("{name}: {e:?}")))
}

pub(crate) fn node_name(name: &str) -> Result<NodeName, Iceoryx2Error> {
    NodeName::new(name).map_err(|e| Iceoryx2Error::Name(format!("{name}: {e:?}")))
}

fn open_event<S: Service>(
    node: &Node<S>,
    settings: &BusSettings,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, Iceoryx2Error> {
    let full = format!("vinebank/{}/{name}", settings.bank);
    node.service_builder(&service_name(&full)?)
        .event()
        .max_notifiers(settings.max_endpoints * 2)
        .max_listeners(settings.max_endpoints * 2)
        .max_nodes(settings.max_endpoints * 2)
        .open_or_create()
        .map_err(|e| Iceoryx2Error::Open(format!("{full}: {e:?}")))
}

fn open_bus<S: Service>(node: &Node<S>, settings: &BusSettings, class: BusClass) -> Result<Bus<S>, Iceoryx2Error> {
    let (name, overflow, buffer, sample_len) = match class {
        BusClass::Latest => ("latest", true, settings.latest_buffer, settings.latest_sample_bytes),
        BusClass::Reliable => ("reliable", false, settings.reliable_buffer, settings.reliable_sample_bytes),
    };
    let full = format!("vinebank/{}/bus/{name}", settings.bank);
    let factory = node
        .service_builder(&service_name(&full)?)
        .publish_subscribe::<[u8]>()
        .user_header::<Envelope>()
        .enable_safe_overflow(overflow)
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .max_publishers(settings.max_endpoints)
        .max_subscribers(settings.max_endpoints)
        .max_nodes(settings.max_endpoints * 2)
        .open_or_create()
        .map_err(|e| Iceoryx2Error::Open(format!("{full}: {e:?}")))?;
    let publisher = factory
        .publisher_builder()
        .initial_max_slice_len(sample_len)
        .allocation_strategy(AllocationStrategy::Static)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(hung_reader_aware_backpressure())
        .create()
        .map_err(|e| Iceoryx2Error::Open(format!("{full} publisher: {e:?}")))?;
    Ok(Bus { factory, publisher, subscriber: None, buffer, seq: 0, check: SeqCheck::default(), sample_len })
}

/// The reliable publisher's backpressure handler: a full reader is waited
/// for up to [`BACKPRESSURE_LIMIT`]; a reader that has already made this
/// publisher wait that long (a hung, SIGSTOPped process) is remembered for
/// [`HUNG_READER_MEMORY`] and gets only [`HUNG_READER_PATIENCE`] per sample,
/// so one frozen process does not stall every publisher of the host for
/// seconds per message (the faults command's stop-coordinator scenario
/// found it: the gateway stood still while the coordinator was stopped).
fn hung_reader_aware_backpressure() -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send {
    let hung: Mutex<HashMap<u128, Instant>> = Mutex::new(HashMap::new());
    move |info: &BackpressureInfo| {
        let mut hung = hung.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let now = Instant::now();
        hung.retain(|_, at| now.duration_since(*at) < HUNG_READER_MEMORY);
        let patience = if hung.contains_key(&info.receiver_port_id) { HUNG_READER_PATIENCE } else { BACKPRESSURE_LIMIT };
        if info.elapsed_time >= patience {
            hung.insert(info.receiver_port_id, now);
            BackpressureAction::DiscardDataAndFail
        } else {
            BackpressureAction::Retry
        }
    }
}

/// Emergency stops for the control loop: an endpoint of its own on the
/// bus, subscribed to the stop alone, polled by the control thread every
/// period (iceoryx2 has no callbacks; the runner's endpoint is not touched).
struct Iceoryx2EstopTap<S: Service> {
    endpoint: Iceoryx2Transport<S>,
    sub: SubscriptionId,
    rx: Vec<vinebank_transport::Received>,
}

impl<S: Service + 'static> vinebank_transport::EstopTap for Iceoryx2EstopTap<S>
where
    Iceoryx2Transport<S>: Send + Transport,
{
    fn poll(&mut self, out: &mut Vec<Vec<u8>>) -> Result<(), TransportError> {
        self.rx.clear();
        self.endpoint.poll(self.sub, &mut self.rx)?;
        out.extend(self.rx.drain(..).map(|r| r.payload));
        Ok(())
    }
}

impl<S: Service + 'static> Transport for Iceoryx2Transport<S>
where
    Notifier<S>: Send,
    crate::FramePublisher<S>: Send,
    Self: Send,
{
    fn estop_tap(&mut self) -> Result<Option<Box<dyn vinebank_transport::EstopTap>>, TransportError> {
        let mut endpoint = Self::open(&self.settings).map_err(|e| err("estop tap", e))?;
        let sub = endpoint.subscribe(TopicFilter::all(vinebank_msg::TopicKind::Estop))?;
        Ok(Some(Box::new(Iceoryx2EstopTap { endpoint, sub, rx: Vec::new() })))
    }

    fn state_frame_sink(
        &mut self,
        arm: vinebank_msg::ArmId,
    ) -> Result<Option<Box<dyn vinebank_transport::StateFrameSink>>, TransportError> {
        let publisher = crate::FramePublisher::<S>::open(&self.settings, arm).map_err(|e| err("frames", e))?;
        Ok(Some(Box::new(publisher)))
    }

    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        let mut class = class_of(topic.kind);
        if class == BusClass::Latest && payload.len() > self.latest.sample_len {
            class = BusClass::Reliable; // only the reliable bus joins fragments
        }
        self.send(class, Envelope::message(topic, format), payload)
    }

    fn hear_only_others(&mut self) -> Result<(), TransportError> {
        Ok(()) // the bus never delivers an endpoint's own samples to it
    }

    fn subscribe(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
        self.read_bus(BusClass::Reliable)?;
        if class_of(filter.kind) == BusClass::Latest {
            self.read_bus(BusClass::Latest)?;
        }
        self.pump()?; // what came before the subscription is not for it
        let id = SubscriptionId(self.next_sub);
        self.next_sub += 1;
        self.subs.insert(id, (filter, VecDeque::new()));
        Ok(id)
    }

    fn unsubscribe(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        self.subs.remove(&sub).map(|_| ()).ok_or(TransportError::UnknownSubscription(sub))
    }

    fn poll(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        if !self.subs.contains_key(&sub) {
            return Err(TransportError::UnknownSubscription(sub));
        }
        self.pump()?;
        let (_, queue) = self.subs.get_mut(&sub).expect("checked above");
        out.extend(queue.drain(..));
        Ok(())
    }

    fn declare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        if self.alive_nodes.contains_key(&peer) {
            return Ok(());
        }
        let node = NodeBuilder::new()
            .name(&node_name(&alive_name(&self.settings.bank, peer)).map_err(|e| err("alive name", e))?)
            .config(self.node.config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| err("alive node", e))?;
        self.alive_nodes.insert(peer, node);
        let _ = self.notifier.notify_with_custom_event_id(LIVENESS_EVENT);
        Ok(())
    }

    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        self.alive_nodes.remove(&peer);
        let _ = self.notifier.notify_with_custom_event_id(LIVENESS_EVENT);
        Ok(())
    }

    fn watch_liveliness(&mut self) -> Result<(), TransportError> {
        self.watching = true;
        self.check_liveness(true)
    }

    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.check_liveness(false)?;
        out.extend(self.events.drain(..));
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            self.pump()?;
            self.check_liveness(false)?;
            if self.anything_waiting() {
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            let mut slice = deadline - now;
            if self.watching {
                slice = slice.min(LIVENESS_CHECK);
            }
            let (mut waker, mut liveness) = (false, false);
            match self.listener.timed_wait(
                |a| {
                    waker |= a.id == WAKER_EVENT;
                    liveness |= a.id == LIVENESS_EVENT;
                },
                slice,
            ) {
                // A signal (SIGTERM to stop, SIGCHLD) ends the wait early: look again.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(err("wait", e)),
            }
            if liveness {
                self.check_liveness(true)?;
            }
            if waker {
                return Ok(true); // the runner's own work
            }
            // Traffic: the loop pumps it and returns if any of it is ours.
        }
    }

    fn waker(&mut self) -> Option<Waker> {
        let notifier = self.wake_factory.notifier_builder().create().ok()?;
        let me = self.listener.id();
        let mut key: Option<ListenerKey> = None;
        notifier.for_each_listener(|mono, details| {
            if details.listener_id == me {
                key = Some(mono.listener_key());
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        let key = key?;
        let notifier = Mutex::new(notifier);
        Some(Box::new(move || {
            if let Ok(n) = notifier.lock() {
                let _ = n.notify_single_listener_with_custom_event_id(&key, WAKER_EVENT);
            }
        }))
    }

    fn serve_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        if self.fixed.is_none() {
            self.fixed = Some(FixedStatusServer::start::<S>(self.settings.clone())?);
        }
        self.fixed.as_mut().expect("started above").serve(peer, json)
    }

    fn answer_status_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
        if !self.status_ports.contains_key(&peer) {
            self.read_bus(BusClass::Reliable)?; // the queries come on it
            self.status_port(peer)?;
        }
        self.pump()?;
        let mine: Vec<u64> = self.asked.iter().filter(|(p, _)| *p == peer).map(|(_, q)| *q).collect();
        if mine.is_empty() {
            return Ok(0);
        }
        self.asked.retain(|(p, _)| *p != peer);
        let json = build();
        for q in &mine {
            self.publish_status(peer, *q, &json)?;
        }
        Ok(mine.len())
    }

    fn query_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        let deadline = Instant::now() + timeout;
        // Open only: an asker that created the service of a peer that is
        // not there would remove it again a moment later, and a restarting
        // server would meet that churn as a service forever in creation.
        let factory = match self.status_builder(peer)?.open() {
            Ok(f) => f,
            Err(
                PublishSubscribeOpenError::DoesNotExist
                | PublishSubscribeOpenError::HangsInCreation
                | PublishSubscribeOpenError::IsMarkedForDestruction,
            ) => return Ok(None), // nobody serves it (yet, or any more)
            Err(e) => return Err(err("status service", e)),
        };
        if factory.dynamic_config().number_of_publishers() == 0 {
            return Ok(None); // nobody serves it
        }
        let subscriber = factory.subscriber_builder().create().map_err(|e| err("status subscriber", e))?;
        if self.answered_listener.is_none() {
            // Before the query goes out, so its answer's notification cannot be missed.
            let factory = open_event(&self.node, &self.settings, "status/answered").map_err(|e| err("status/answered", e))?;
            self.answered_listener = Some(factory.listener_builder().create().map_err(|e| err("answer listener", e))?);
        }
        let query = random_id();
        let e = Envelope::status_query(peer, query);
        self.send(BusClass::Reliable, e, &[])?;
        if self.status_notifier.is_none() {
            let factory = open_event(&self.node, &self.settings, "status/wake").map_err(|e| err("status/wake", e))?;
            self.status_notifier = Some(factory.notifier_builder().create().map_err(|e| err("status notifier", e))?);
        }
        if let Some(n) = &self.status_notifier {
            let _ = n.notify_with_custom_event_id(TRAFFIC_EVENT);
        }
        loop {
            while let Some(sample) = subscriber.receive().map_err(|e| err("status receive", e))? {
                let answers = *sample.user_header();
                if answers == query {
                    return Ok(Some(sample.payload().to_vec()));
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            // Wait for an answer's notification (anyone's: the loop checks
            // the query id), in slices, so that this endpoint's own bus
            // readers stay drained meanwhile (a full reliable reader would
            // hold its publishers back).
            let slice = (deadline - now).min(STATUS_WAIT_SLICE);
            if let Some(listener) = &self.answered_listener {
                match listener.timed_wait(|_| {}, slice) {
                    Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                    Err(e) => return Err(err("status wait", e)),
                }
            }
            self.pump()?;
        }
    }
}

/// The thread that answers status queries with fixed answers: an endpoint
/// of its own that answers on demand from the latest answer set.
struct FixedStatusServer {
    answers: Arc<Mutex<BTreeMap<Peer, Vec<u8>>>>,
    new_peer: std::sync::mpsc::Sender<Peer>,
    ready: std::sync::mpsc::Receiver<Result<(), TransportError>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    waker: Option<Waker>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl FixedStatusServer {
    fn start<S: Service + 'static>(settings: BusSettings) -> Result<Self, TransportError>
    where
        Notifier<S>: Send,
        crate::FramePublisher<S>: Send,
        Iceoryx2Transport<S>: Send,
    {
        let answers: Arc<Mutex<BTreeMap<Peer, Vec<u8>>>> = Arc::default();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (new_peer, peers) = std::sync::mpsc::channel::<Peer>();
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let (waker_tx, waker_rx) = std::sync::mpsc::channel();
        let (a, st) = (Arc::clone(&answers), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("iceoryx2-status".into())
            .spawn(move || {
                let mut endpoint = match Iceoryx2Transport::<S>::open_with(&settings, "status/wake") {
                    Ok(e) => e,
                    Err(e) => {
                        let _ = waker_tx.send(None);
                        let _ = ready_tx.send(Err(err("status server", e)));
                        return;
                    }
                };
                let _ = waker_tx.send(endpoint.waker());
                let mut served: Vec<Peer> = Vec::new();
                while !st.load(Ordering::Relaxed) {
                    while let Ok(peer) = peers.try_recv() {
                        // The first call opens the peer's status publisher.
                        let r = endpoint.answer_status_queries(peer, &mut Vec::new).map(|_| ());
                        served.push(peer);
                        let _ = ready_tx.send(r);
                    }
                    for &peer in &served {
                        let _ = endpoint.answer_status_queries(peer, &mut || {
                            a.lock().map(|m| m.get(&peer).cloned().unwrap_or_default()).unwrap_or_default()
                        });
                    }
                    let _ = endpoint.wait(Duration::from_millis(200));
                }
            })
            .map_err(|e| err("status thread", e))?;
        let waker = waker_rx.recv().ok().flatten();
        Ok(Self { answers, new_peer, ready, stop, waker, thread: Some(thread) })
    }

    fn serve(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        let first = self.answers.lock().map_err(|_| err("status", "poisoned"))?.insert(peer, json).is_none();
        if first {
            self.new_peer.send(peer).map_err(|_| TransportError::Closed)?;
            if let Some(w) = &self.waker {
                w();
            }
            self.ready.recv().map_err(|_| TransportError::Closed)??;
        }
        Ok(())
    }
}

impl Drop for FixedStatusServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(w) = &self.waker {
            w();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl<S: Service> Drop for Iceoryx2Transport<S> {
    fn drop(&mut self) {
        // Tell the watchers at once that the alive nodes go.
        if !self.alive_nodes.is_empty() {
            self.alive_nodes.clear();
            let _ = self.notifier.notify_with_custom_event_id(LIVENESS_EVENT);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{IpcTransport, LocalTransport};
    use std::sync::atomic::AtomicU32;
    use vinebank_msg::{ArmId, TopicKind};
    use vinebank_transport::conformance::{self, Harness};

    static N: AtomicU32 = AtomicU32::new(0);

    /// Settings of a bus no other test meets; its files go with it.
    pub(crate) struct Isolated(BusSettings);

    impl std::ops::Deref for Isolated {
        type Target = BusSettings;
        fn deref(&self) -> &BusSettings {
            &self.0
        }
    }

    impl Drop for Isolated {
        fn drop(&mut self) {
            let _ = crate::remove_prefix_files(&self.0.prefix);
        }
    }

    pub(crate) fn isolated(name: &str) -> Isolated {
        let n = N.fetch_add(1, Ordering::Relaxed);
        Isolated(BusSettings::new(&format!("{name}-{n}")).with_prefix(&format!("vbt{}_{n}_", std::process::id())))
    }

    struct Bank<S> {
        settings: BusSettings,
        _s: std::marker::PhantomData<S>,
    }

    impl<S> Drop for Bank<S> {
        fn drop(&mut self) {
            let _ = crate::remove_prefix_files(&self.settings.prefix);
        }
    }

    impl<S: Service + 'static> Harness for Bank<S>
    where
        Notifier<S>: Send,
        crate::FramePublisher<S>: Send,
        Iceoryx2Transport<S>: Send,
    {
        type Endpoint = Iceoryx2Transport<S>;
        fn endpoint(&mut self) -> Self::Endpoint {
            Iceoryx2Transport::open(&self.settings).expect("open")
        }
        fn settle(&mut self, endpoints: &mut [&mut Self::Endpoint]) {
            // Shared memory delivers at once; what takes time is the
            // liveness check, which runs at most every LIVENESS_CHECK.
            for e in endpoints {
                let _ = e.wait(LIVENESS_CHECK + Duration::from_millis(5));
            }
        }
    }

    #[test]
    fn the_local_service_passes_the_conformance_suite() {
        conformance::run_all(&mut || Bank::<local_threadsafe::Service> {
            settings: isolated("conf-local").0.clone(),
            _s: std::marker::PhantomData,
        });
    }

    #[test]
    fn the_ipc_service_passes_the_conformance_suite() {
        conformance::run_all(&mut || Bank::<ipc_threadsafe::Service> {
            settings: isolated("conf-ipc").0.clone(),
            _s: std::marker::PhantomData,
        });
    }

    #[test]
    fn a_process_is_alive_until_it_exits_and_a_zombie_counts_as_dead() {
        assert!(process_alive(std::process::id()));
        let mut child = std::process::Command::new("true").spawn().expect("spawn true");
        let pid = child.id();
        // Not reaped yet: once it has exited it is a zombie, which holds its
        // iceoryx2 locks but is dead.
        let t0 = Instant::now();
        while process_alive(pid) {
            assert!(t0.elapsed() < Duration::from_secs(5), "the child never exited");
            std::thread::yield_now();
        }
        child.wait().expect("reap");
        assert!(!process_alive(pid), "reaped: gone");
    }

    #[test]
    fn a_message_larger_than_a_sample_arrives_whole() {
        let settings = isolated("fragments");
        let mut a = LocalTransport::open(&settings).unwrap();
        let mut b = LocalTransport::open(&settings).unwrap();
        let sub = b.subscribe(TopicFilter::all(TopicKind::Detections)).unwrap();
        let big: Vec<u8> = (0..settings.reliable_sample_bytes * 5 + 17).map(|i| (i * 7 % 251) as u8).collect();
        a.publish(&Topic::bank(TopicKind::Detections), &big).unwrap();
        // A latest-value topic too large for its bus goes reliable, whole.
        let state = Topic::arm(TopicKind::ArmState, ArmId(1));
        let sub_state = b.subscribe(TopicFilter::all(TopicKind::ArmState)).unwrap();
        a.publish(&state, &big[..settings.latest_sample_bytes * 3]).unwrap();
        let mut got = Vec::new();
        b.poll(sub, &mut got).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].payload, big);
        let mut got = Vec::new();
        b.poll(sub_state, &mut got).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].payload, &big[..settings.latest_sample_bytes * 3]);
        let c = b.counters();
        assert_eq!(c.malformed.load(Ordering::Relaxed), 0);
        assert_eq!(c.repeats.load(Ordering::Relaxed), 0);
        assert_eq!(c.gaps.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn a_slow_reader_of_latest_values_loses_the_oldest_and_counts_them_but_never_the_reliable_ones() {
        let settings = isolated("overflow");
        let mut a = LocalTransport::open(&settings).unwrap();
        let mut b = LocalTransport::open(&settings).unwrap();
        let s_state = b.subscribe(TopicFilter::all(TopicKind::ArmState)).unwrap();
        let s_out = b.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
        // One first, so the reader knows where this publisher's sequence starts.
        a.publish(&Topic::arm(TopicKind::ArmState, ArmId(0)), &u32::MAX.to_le_bytes()).unwrap();
        b.poll(s_state, &mut Vec::new()).unwrap();
        let n = settings.latest_buffer * 3;
        for i in 0..n {
            a.publish(&Topic::arm(TopicKind::ArmState, ArmId(0)), &(i as u32).to_le_bytes()).unwrap();
        }
        // Fewer than the reader's buffer: a reliable publisher never waits here.
        for i in 0..settings.reliable_buffer {
            a.publish(&Topic::arm(TopicKind::ArmOutcome, ArmId(0)), &(i as u32).to_le_bytes()).unwrap();
        }
        let mut got = Vec::new();
        b.poll(s_state, &mut got).unwrap();
        let seen: Vec<u32> = got.iter().map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap())).collect();
        assert_eq!(seen.len(), settings.latest_buffer, "the buffer's worth survives");
        assert_eq!(*seen.last().unwrap(), (n - 1) as u32, "the newest survives");
        assert!(seen.windows(2).all(|w| w[1] == w[0] + 1), "in order, no repeats: {seen:?}");
        assert_eq!(b.counters().gaps.load(Ordering::Relaxed), (n - settings.latest_buffer) as u64);
        let mut got = Vec::new();
        b.poll(s_out, &mut got).unwrap();
        assert_eq!(got.len(), settings.reliable_buffer, "every outcome");
    }

    #[test]
    fn a_full_reliable_reader_makes_the_publisher_wait_until_it_reads() {
        let settings = isolated("backpressure");
        let mut a = IpcTransport::open(&settings).unwrap();
        let mut b = IpcTransport::open(&settings).unwrap();
        let sub = b.subscribe(TopicFilter::all(TopicKind::ArmAssignment)).unwrap();
        let total = settings.reliable_buffer * 4;
        let topic = Topic::arm(TopicKind::ArmAssignment, ArmId(2));
        let writer = std::thread::spawn(move || {
            for i in 0..total {
                a.publish(&topic, &(i as u32).to_le_bytes()).unwrap();
            }
            a.counters().undelivered.load(Ordering::Relaxed)
        });
        let mut seen = Vec::new();
        while seen.len() < total {
            let mut got = Vec::new();
            b.wait(Duration::from_millis(100)).unwrap();
            b.poll(sub, &mut got).unwrap();
            seen.extend(got.iter().map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap())));
        }
        assert_eq!(writer.join().unwrap(), 0, "nothing given up");
        assert_eq!(seen, (0..total as u32).collect::<Vec<_>>(), "all, in order, once");
    }

    #[test]
    fn a_waker_from_another_thread_ends_a_wait() {
        let settings = isolated("waker");
        let mut a = IpcTransport::open(&settings).unwrap();
        let waker = a.waker().expect("a waker");
        let t0 = Instant::now();
        let th = std::thread::spawn(waker);
        a.wait(Duration::from_secs(10)).unwrap();
        th.join().unwrap();
        assert!(t0.elapsed() < Duration::from_secs(5), "woken, not timed out: {:?}", t0.elapsed());
    }

    #[test]
    fn a_status_built_on_demand_answers_a_query_from_another_thread() {
        let settings = isolated("on-demand");
        let mut server = IpcTransport::open(&settings).unwrap();
        let peer = Peer::Coordinator;
        // Serving starts with the first call.
        let mut builds = 0;
        assert_eq!(server.answer_status_queries(peer, &mut || unreachable!()).unwrap(), 0);
        let asker_settings = settings.clone();
        let asker = std::thread::spawn(move || {
            let mut asker = IpcTransport::open(&asker_settings).unwrap();
            asker.query_status(peer, Duration::from_secs(5)).unwrap()
        });
        let t0 = Instant::now();
        while builds == 0 && t0.elapsed() < Duration::from_secs(5) {
            server.wait(Duration::from_millis(50)).unwrap();
            server
                .answer_status_queries(peer, &mut || {
                    builds += 1;
                    br#"{"built":1}"#.to_vec()
                })
                .unwrap();
        }
        assert_eq!(builds, 1, "built once, when asked");
        assert_eq!(asker.join().unwrap().as_deref(), Some(&br#"{"built":1}"#[..]));
    }
}
