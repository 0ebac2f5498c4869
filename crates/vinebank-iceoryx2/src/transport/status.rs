//! The status service: `status/arm/<id>` and `status/coordinator`, whose
//! queries travel on the reliable bus and whose answers come back on the
//! peer's own service; answers built on demand by the runner, fixed answers
//! given by a thread of their own (`FixedStatusServer`), and the asking.

use super::liveness::remove_dead_nodes;
use super::wake::{TRAFFIC_EVENT, open_event};
use super::{Iceoryx2Transport, err, random_id, service_name};
use crate::BusSettings;
use crate::envelope::{BusClass, Envelope};
use crate::tuning::{HALF_MADE_AFTER, SERVICE_SETTLE_LIMIT, STATUS_SERVICE_CHECK, STATUS_WAIT_SLICE};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::service_hash::ServiceHash;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vinebank_transport::{Peer, Transport, TransportError, Waker};

/// The status service of one peer.
pub(super) struct StatusPort<S: Service> {
    publisher: Publisher<S, [u8], u64>,
    /// When the server last made sure an asker can find this publisher.
    checked: Instant,
}

type StatusFactory<S> = PubSubFactory<S, [u8], u64>;

fn status_service(bank: &str, peer: Peer) -> String {
    match peer {
        Peer::Arm(a) => format!("vinebank/{bank}/status/arm/{}", a.0),
        Peer::Coordinator => format!("vinebank/{bank}/status/coordinator"),
    }
}

/// The builder of `peer`'s status service on `node`, with the settings
/// every participant must agree on.
pub(super) fn status_builder_on<S: Service>(
    node: &Node<S>,
    settings: &BusSettings,
    peer: Peer,
) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<[u8], u64, S>, TransportError> {
    Ok(node
        .service_builder(&service_name(&status_service(&settings.bank, peer)).map_err(|e| err("status name", e))?)
        .publish_subscribe::<[u8]>()
        .user_header::<u64>()
        .history_size(0)
        .subscriber_max_buffer_size(4)
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(settings.max_endpoints)
        .max_nodes(settings.max_endpoints * 2))
}

impl<S: Service> Iceoryx2Transport<S> {
    /// The builder of `peer`'s status service for this endpoint.
    fn status_builder(&self, peer: Peer) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<[u8], u64, S>, TransportError> {
        status_builder_on(&self.node, &self.settings, peer)
    }

    /// Opens (or creates) `peer`'s status service for its server. A service
    /// that another process is creating or removing at this very moment, or
    /// that a SIGKILLed creator left half made, is waited for (the dead are
    /// cleaned up between tries) up to [`SERVICE_SETTLE_LIMIT`](crate::tuning::SERVICE_SETTLE_LIMIT);
    /// one still hanging in creation after [`HALF_MADE_AFTER`] is removed
    /// if what is left of it can never open (see [`Self::remove_half_made_status`]).
    fn status_factory(&mut self, peer: Peer) -> Result<StatusFactory<S>, TransportError> {
        let t0 = Instant::now();
        let mut removed_once = false; // then the limit holds: no endless remove and retry
        loop {
            match self.status_builder(peer)?.open_or_create() {
                Ok(f) => return Ok(f),
                Err(
                    e @ (PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        PublishSubscribeOpenError::HangsInCreation | PublishSubscribeOpenError::IsMarkedForDestruction,
                    )
                    | PublishSubscribeOpenOrCreateError::SystemInFlux),
                ) => {
                    let hangs = matches!(
                        e,
                        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(PublishSubscribeOpenError::HangsInCreation)
                    );
                    if hangs && !removed_once && t0.elapsed() >= HALF_MADE_AFTER && self.remove_half_made_status(peer)? {
                        removed_once = true;
                        continue;
                    }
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

    /// Removes what is left of `peer`'s status service if it can never
    /// open: a static config whose dynamic config is gone or was never
    /// finalised (no process can be in such a service: every user is
    /// registered in the dynamic config), or a static config never
    /// finalised (its creator died creating it: iceoryx2 reads it as
    /// absent, yet no create can take its name). Called only once the
    /// service has hung in creation for [`HALF_MADE_AFTER`], far longer
    /// than any creation takes. Counted in
    /// [`crate::BusCounters::half_made_removed`], with a notice. Returns
    /// whether anything was removed.
    pub(super) fn remove_half_made_status(&mut self, peer: Peer) -> Result<bool, TransportError> {
        let full = status_service(&self.settings.bank, peer);
        let name = service_name(&full).map_err(|e| err("status name", e))?;
        let config = self.node.config();
        let half_made = match S::details(&name, config, MessagingPattern::PublishSubscribe) {
            Ok(Some(d)) => d.dynamic_details.is_none(),
            Ok(None) => true, // absent to iceoryx2: never finalised, if its file is there
            Err(_) => false,  // cannot tell: leave it
        };
        // What iceoryx2's own removal of such a service comes to: without a
        // dynamic config it has no ports or segments, only this file, the
        // name a create is refused for. (A dynamic config never finalised
        // stays in /dev/shm, under an id no new service takes.)
        let hash = ServiceHash::new::<S::ServiceNameHasher>(&name, MessagingPattern::PublishSubscribe);
        let file = std::path::PathBuf::from(config.global.service_dir().to_string()).join(format!(
            "{}{}{}",
            config.global.prefix,
            hash.as_str(),
            config.global.service.static_config_storage_suffix
        ));
        let removed = half_made
            && match std::fs::remove_file(&file) {
                Ok(()) => true,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
                Err(e) => return Err(err("status service removal", e)),
            };
        if removed {
            self.counters.half_made_removed.fetch_add(1, Ordering::Relaxed);
            self.notices
                .push(format!("iceoryx2: removed the half-made service {full} (left by a process that stopped creating or removing it)"));
        }
        Ok(removed)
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
            self.status_ports.insert(peer, StatusPort { publisher, checked: Instant::now() });
        }
        Ok(self.status_ports.get_mut(&peer).expect("inserted above"))
    }

    /// Opens `peer`'s status service as an asker does, never creating it;
    /// `None` if it does not exist, is being made or is being removed.
    fn open_status(&self, peer: Peer) -> Result<Option<StatusFactory<S>>, TransportError> {
        match self.status_builder(peer)?.open() {
            Ok(f) => Ok(Some(f)),
            Err(
                PublishSubscribeOpenError::DoesNotExist
                | PublishSubscribeOpenError::HangsInCreation
                | PublishSubscribeOpenError::IsMarkedForDestruction,
            ) => Ok(None),
            Err(e) => Err(err("status service", e)),
        }
    }

    /// Whether an asker opening `peer`'s status service now would meet
    /// this endpoint's publisher in it. Not when the service this endpoint
    /// holds was removed from under it: a SIGKILLed server's clean-up (by
    /// any participant) and its successor's open, racing, once left the
    /// new server's publisher in a service no asker could open any more
    /// (a restarted agent that answered no query in CI).
    fn status_findable(&self, peer: Peer, port: &StatusPort<S>) -> Result<bool, TransportError> {
        let factory = match self.open_status(peer) {
            Ok(Some(f)) => f,
            Ok(None) => return Ok(false),
            Err(_) => return Ok(true), // cannot tell: keep serving as we are
        };
        let mine = port.publisher.id();
        let mut found = false;
        factory.dynamic_config().list_publishers(|p| {
            found = p.publisher_id == mine;
            if found { CallbackProgression::Stop } else { CallbackProgression::Continue }
        });
        Ok(found)
    }

    /// Every [`STATUS_SERVICE_CHECK`]: makes sure askers can find `peer`'s
    /// publisher, and opens the service anew if they cannot (counted in
    /// [`crate::BusCounters::status_reopened`]).
    fn keep_status_findable(&mut self, peer: Peer) -> Result<(), TransportError> {
        let Some(port) = self.status_ports.get(&peer) else { return Ok(()) };
        if port.checked.elapsed() < STATUS_SERVICE_CHECK {
            return Ok(());
        }
        if self.status_findable(peer, port)? {
            if let Some(port) = self.status_ports.get_mut(&peer) {
                port.checked = Instant::now();
            }
            return Ok(());
        }
        self.status_ports.remove(&peer);
        self.counters.status_reopened.fetch_add(1, Ordering::Relaxed);
        self.status_port(peer).map(|_| ())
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

    /// Answers the queries for `peer` heard so far with `build`'s answer
    /// (built once, only if there are any); the first call starts serving
    /// `peer`. Returns how many were answered.
    pub(super) fn answer_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
        if !self.status_ports.contains_key(&peer) {
            self.read_bus(BusClass::Reliable)?; // the queries come on it
            self.status_port(peer)?;
        }
        self.keep_status_findable(peer)?;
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

    /// Asks `peer`'s server for its status and waits up to `timeout` for
    /// the answer; `None` if nobody serves it or no answer came in time.
    pub(super) fn ask_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        let deadline = Instant::now() + timeout;
        // Open only: an asker that created the service of a peer that is
        // not there would remove it again a moment later, and a restarting
        // server would meet that churn as a service forever in creation.
        let Some(factory) = self.open_status(peer)? else {
            return Ok(None); // nobody serves it (yet, or any more)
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

impl<S: Service + 'static> Iceoryx2Transport<S>
where
    Notifier<S>: Send,
    crate::FramePublisher<S>: Send,
    Self: Send,
{
    /// Serves `json` as `peer`'s fixed answer from this endpoint's status
    /// thread (started by the first call).
    pub(super) fn serve_fixed_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        if self.fixed.is_none() {
            self.fixed = Some(FixedStatusServer::start::<S>(self.settings.clone())?);
        }
        self.fixed.as_mut().expect("started above").serve(peer, json)
    }
}

/// The thread that answers status queries with fixed answers: an endpoint
/// of its own that answers on demand from the latest answer set.
pub(super) struct FixedStatusServer {
    answers: Arc<Mutex<BTreeMap<Peer, Vec<u8>>>>,
    /// The status thread's endpoint's notices, for the runner's log.
    notices: Arc<Mutex<Vec<String>>>,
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
        let notices: Arc<Mutex<Vec<String>>> = Arc::default();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (new_peer, peers) = std::sync::mpsc::channel::<Peer>();
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let (waker_tx, waker_rx) = std::sync::mpsc::channel();
        let (a, st, said) = (Arc::clone(&answers), Arc::clone(&stop), Arc::clone(&notices));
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
                let pass_on = |endpoint: &mut Iceoryx2Transport<S>| {
                    let new = endpoint.take_notices();
                    if !new.is_empty()
                        && let Ok(mut n) = said.lock()
                    {
                        n.extend(new);
                    }
                };
                while !st.load(Ordering::Relaxed) {
                    while let Ok(peer) = peers.try_recv() {
                        // The first call opens the peer's status publisher.
                        let r = endpoint.answer_status_queries(peer, &mut Vec::new).map(|_| ());
                        pass_on(&mut endpoint);
                        served.push(peer);
                        let _ = ready_tx.send(r);
                    }
                    for &peer in &served {
                        let _ = endpoint.answer_status_queries(peer, &mut || {
                            a.lock().map(|m| m.get(&peer).cloned().unwrap_or_default()).unwrap_or_default()
                        });
                    }
                    pass_on(&mut endpoint);
                    let _ = endpoint.wait(Duration::from_millis(200));
                }
            })
            .map_err(|e| err("status thread", e))?;
        let waker = waker_rx.recv().ok().flatten();
        Ok(Self { answers, notices, new_peer, ready, stop, waker, thread: Some(thread) })
    }

    /// Moves the status thread's notices so far into `out`.
    pub(super) fn take_notices(&self, out: &mut Vec<String>) {
        if let Ok(mut n) = self.notices.lock() {
            out.append(&mut n);
        }
    }

    fn serve(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        // A poisoned lock: the status thread panicked, and serves no more.
        let first = self.answers.lock().map_err(|_| TransportError::Closed)?.insert(peer, json).is_none();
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
