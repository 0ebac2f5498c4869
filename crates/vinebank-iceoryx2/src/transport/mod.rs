//! [`Iceoryx2Transport`]: the transport trait over iceoryx2 shared memory.
//!
//! One bank is a handful of iceoryx2 services under `vinebank/<bank>/`:
//!
//! * `bus/latest` and `bus/reliable`: publish-subscribe of byte slices behind
//!   an [`Envelope`](crate::envelope::Envelope). Every endpoint has one
//!   publisher and one subscriber on
//!   each; a subscription is a filter applied on receipt (a bank's topic
//!   set is small and closed, so one bus beats a service per topic and a
//!   wildcard search). `latest` overflows safely (the oldest sample goes,
//!   the publisher never waits); `reliable` does not overflow: a publisher
//!   waits for a full reader, at most [`BACKPRESSURE_LIMIT`](crate::tuning::BACKPRESSURE_LIMIT), then gives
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
//!   [`LIVENESS_CHECK`](crate::tuning::LIVENESS_CHECK)); a SIGKILLed process's nodes are `Dead`, reported
//!   gone and cleaned up (its stale ports too).
//!
//! Messages larger than one sample are cut into fragments on the reliable
//! bus and joined on receipt (the reliable bus delivers in order, without loss).
//!
//! # Layout
//!
//! One owner type, [`Iceoryx2Transport`], whose fields every part reads and
//! writes; each part is an `impl Iceoryx2Transport<S>` block of its own file:
//!
//! * `bus`: the two buses, fragmentation, sequence checks, subscriptions,
//!   and the emergency-stop tap.
//! * `status`: the status services, the queries' answers and the thread of
//!   fixed answers.
//! * `liveness`: alive nodes, and the watcher's `/proc` and node listings.
//! * `wake`: the event services an endpoint sleeps on, and its [`Waker`].
//!
//! This file holds the owner, its opening and drop, the [`Transport`] impl
//! that hands each call to its part (and [`Transport::wait`]'s loop, which
//! turns every part), and the small helpers the parts share. The parts use
//! this file and never one another in a circle: `status` uses `bus`,
//! `liveness` and `wake`; `bus` and `liveness` use `wake`; `wake` uses none.

mod bus;
mod liveness;
mod status;
#[cfg(test)]
pub(crate) mod tests;
mod wake;

pub use bus::BusCounters;
pub(crate) use liveness::remove_dead_nodes;

use crate::envelope::BusClass;
use crate::tuning::LIVENESS_CHECK;
use crate::{BusSettings, Iceoryx2Error};
use bus::{Bus, Partial, open_bus};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use liveness::Watched;
use status::{FixedStatusServer, StatusPort};
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use vinebank_msg::{Topic, TopicFilter};
use vinebank_transport::{LivelinessEvent, PayloadFormat, Peer, Received, SubscriptionId, Transport, TransportError, Waker};
use wake::{LIVENESS_EVENT, open_event};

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
    /// One-line notices for the runner's log (clean-ups after dead processes).
    notices: Vec<String>,
}

/// What iceoryx2 reported at the call `context`, as a transport error.
pub(crate) fn err(context: &'static str, e: impl std::error::Error + Send + Sync + 'static) -> TransportError {
    TransportError::Backend { backend: "iceoryx2", context, source: Box::new(e) }
}

/// Sets iceoryx2's own log to errors only, unless `IOX2_LOG_LEVEL` says
/// otherwise (once per process, at the first endpoint). Its warnings
/// (a dead process's clean-up, a missing config file) are multi-kilobyte
/// dumps of its internal state, several per service after a crash; what
/// they tell, the transport counts itself ([`BusCounters`]).
fn quiet_iceoryx2_log() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Error));
}

fn random_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    h.finish().max(1)
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, Iceoryx2Error> {
    ServiceName::new(name).map_err(|e| Iceoryx2Error::Name { name: name.to_owned(), source: e.into() })
}

pub(crate) fn node_name(name: &str) -> Result<NodeName, Iceoryx2Error> {
    NodeName::new(name).map_err(|e| Iceoryx2Error::Name { name: name.to_owned(), source: e.into() })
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
        quiet_iceoryx2_log();
        let config = settings.iceoryx2_config()?;
        let node = NodeBuilder::new()
            .name(&node_name(&format!("vinebank/{}/endpoint", settings.bank))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(Iceoryx2Error::open("node"))?;
        let id = random_id();
        let latest = open_bus(&node, settings, BusClass::Latest)?;
        let reliable = open_bus(&node, settings, BusClass::Reliable)?;
        let bus_wake = open_event(&node, settings, "bus/wake")?;
        let notifier = bus_wake.notifier_builder().create().map_err(Iceoryx2Error::open("notifier"))?;
        let wake_factory = if wake == "bus/wake" { bus_wake } else { open_event(&node, settings, wake)? };
        let listener = wake_factory.listener_builder().create().map_err(Iceoryx2Error::open("listener"))?;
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
            notices: Vec::new(),
        })
    }

    /// What this endpoint counted.
    #[must_use]
    pub fn counters(&self) -> Arc<BusCounters> {
        Arc::clone(&self.counters)
    }

    /// A status query heard on the bus (where the bus hands it to the
    /// status service): queued for the runner if `peer` is served here.
    fn on_query(&mut self, peer: Peer, query: u64) {
        if self.status_ports.contains_key(&peer) {
            self.asked.push((peer, query));
        }
    }

    fn anything_waiting(&self) -> bool {
        !self.events.is_empty() || !self.asked.is_empty() || self.subs.values().any(|(_, q)| !q.is_empty())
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

impl<S: Service + 'static> Transport for Iceoryx2Transport<S>
where
    Notifier<S>: Send,
    crate::FramePublisher<S>: Send,
    Self: Send,
{
    fn estop_tap(&mut self) -> Result<Option<Box<dyn vinebank_transport::EstopTap>>, TransportError> {
        self.open_estop_tap().map(Some)
    }

    fn state_frame_sink(
        &mut self,
        arm: vinebank_msg::ArmId,
    ) -> Result<Option<Box<dyn vinebank_transport::StateFrameSink>>, TransportError> {
        let publisher = crate::FramePublisher::<S>::open(&self.settings, arm).map_err(|e| err("frames", e))?;
        Ok(Some(Box::new(publisher)))
    }

    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        self.publish_message(topic, payload, format)
    }

    fn hear_only_others(&mut self) -> Result<(), TransportError> {
        Ok(()) // the bus never delivers an endpoint's own samples to it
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
        self.declare_alive_node(peer)
    }

    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        self.undeclare_alive_node(peer)
    }

    fn watch_liveliness(&mut self) -> Result<(), TransportError> {
        self.start_watching()
    }

    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.drain_liveliness(out)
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
            let woken = self.sleep(slice)?;
            if woken.liveness {
                self.check_liveness(true)?;
            }
            if woken.waker {
                return Ok(true); // the runner's own work
            }
            // Traffic: the loop pumps it and returns if any of it is ours.
        }
    }

    fn waker(&mut self) -> Option<Waker> {
        self.make_waker()
    }

    fn take_notices(&mut self) -> Vec<String> {
        if let Some(fixed) = &self.fixed {
            fixed.take_notices(&mut self.notices);
        }
        std::mem::take(&mut self.notices)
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
