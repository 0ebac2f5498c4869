//! The buses: `bus/latest` and `bus/reliable`, the samples on them
//! (fragmentation of large messages, the per-publisher sequence checks,
//! the joining of fragments), the subscriptions fed from them, and the
//! emergency-stop tap (an endpoint of its own on the bus).

use super::wake::TRAFFIC_EVENT;
use super::{Iceoryx2Transport, err, service_name};
use crate::envelope::{BusClass, Envelope, EnvelopeKind, class_of};
use crate::tuning::{BACKPRESSURE_LIMIT, HUNG_READER_MEMORY, HUNG_READER_PATIENCE, JOINING_MAX_MESSAGES, SEQ_JUMP_LIMIT};
use crate::{BusSettings, Iceoryx2Error};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use vinebank_msg::{Topic, TopicFilter};
use vinebank_transport::{PayloadFormat, Received, SubscriptionId, Transport, TransportError};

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
    /// Deliveries given up after [`BACKPRESSURE_LIMIT`](crate::tuning::BACKPRESSURE_LIMIT).
    pub undelivered: AtomicU64,
    /// Status services opened anew because askers could no longer find
    /// this endpoint's publisher in them.
    pub status_reopened: AtomicU64,
    /// Status services removed because what was left of them could never
    /// open again (a static config with no dynamic one, or one never
    /// finalised): see [`HALF_MADE_AFTER`](crate::tuning::HALF_MADE_AFTER).
    pub half_made_removed: AtomicU64,
    /// Messages refused because their fragments announced more than
    /// [`BusSettings::max_message_bytes`](crate::BusSettings::max_message_bytes).
    pub oversized: AtomicU64,
    /// Messages whose joining was abandoned: not finished within
    /// the settings' `fragment_max_age`, or pushed out by newer ones past
    /// their `publishers_tracked`.
    pub abandoned: AtomicU64,
    /// Samples whose sequence number jumped further than
    /// [`SEQ_JUMP_LIMIT`](crate::tuning::SEQ_JUMP_LIMIT) ahead: forged (a
    /// `u64::MAX` would make every reader drop that publisher's later samples).
    pub seq_jumps: AtomicU64,
    /// Nodes of dead processes whose resources this endpoint removed
    /// (iceoryx2's own report of them is silenced: see the crate's docs).
    pub dead_nodes_removed: AtomicU64,
}

/// The per-publisher sequence check of one bus class: the last sequence
/// number of at most `bound` publishers (the longest unheard goes first;
/// publisher ids are random per endpoint, so a restarted process is a new
/// one).
struct SeqCheck {
    last: HashMap<u64, (u64, u64)>,
    /// Samples accepted so far: the age of an entry, in samples.
    heard: u64,
    /// Publishers tracked at most (the settings' `publishers_tracked`).
    bound: usize,
}

impl SeqCheck {
    /// Records `seq` of `publisher`; false if it is a repeat or a forged
    /// jump (drop the sample).
    fn accept(&mut self, publisher: u64, seq: u64, counters: &BusCounters) -> bool {
        if !self.last.contains_key(&publisher)
            && self.last.len() >= self.bound
            && let Some(oldest) = self.last.iter().min_by_key(|(_, (_, heard))| *heard).map(|(p, _)| *p)
        {
            self.last.remove(&oldest);
        }
        self.heard += 1;
        let heard = self.heard;
        let (last, at) = self.last.entry(publisher).or_insert((0, heard));
        if seq <= *last {
            counters.repeats.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        if seq - *last > SEQ_JUMP_LIMIT {
            counters.seq_jumps.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        if *last != 0 && seq > *last + 1 {
            counters.gaps.fetch_add(seq - *last - 1, Ordering::Relaxed);
        }
        *last = seq;
        *at = heard;
        true
    }
}

/// A message being joined from its fragments.
pub(super) struct Partial {
    topic: Topic,
    format: PayloadFormat,
    next: u32,
    fragments: u32,
    bytes: Vec<u8>,
    /// When its first fragment came.
    started: Instant,
    /// Announced past the size bound: its fragments are counted once and skipped.
    refused: bool,
}

/// One bus class of an endpoint: its service, publisher and reader.
pub(super) struct Bus<S: Service> {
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

/// Opens (or creates) the bus of `class` and this endpoint's publisher on it.
pub(super) fn open_bus<S: Service>(node: &Node<S>, settings: &BusSettings, class: BusClass) -> Result<Bus<S>, Iceoryx2Error> {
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
        .map_err(Iceoryx2Error::open(&full))?;
    let publisher = factory
        .publisher_builder()
        .initial_max_slice_len(sample_len)
        .allocation_strategy(AllocationStrategy::Static)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(hung_reader_aware_backpressure())
        .create()
        .map_err(Iceoryx2Error::open(format!("{full} publisher")))?;
    Ok(Bus {
        factory,
        publisher,
        subscriber: None,
        buffer,
        seq: 0,
        check: SeqCheck { last: HashMap::new(), heard: 0, bound: settings.publishers_tracked },
        sample_len,
    })
}

/// The reliable publisher's backpressure handler: a full reader is waited
/// for up to [`BACKPRESSURE_LIMIT`](crate::tuning::BACKPRESSURE_LIMIT); a reader that has already made this
/// publisher wait that long (a hung, SIGSTOPped process) is remembered for
/// [`HUNG_READER_MEMORY`](crate::tuning::HUNG_READER_MEMORY) and gets only [`HUNG_READER_PATIENCE`](crate::tuning::HUNG_READER_PATIENCE) per sample,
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

impl<S: Service> Iceoryx2Transport<S> {
    fn bus(&mut self, class: BusClass) -> &mut Bus<S> {
        match class {
            BusClass::Latest => &mut self.latest,
            BusClass::Reliable => &mut self.reliable,
        }
    }

    /// Publishes `payload` on `topic`'s bus (the reliable one if it is too
    /// large for a latest-value sample).
    pub(super) fn publish_message(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        let mut class = class_of(topic.kind);
        if class == BusClass::Latest && payload.len() > self.latest.sample_len {
            class = BusClass::Reliable; // only the reliable bus joins fragments
        }
        self.send(class, Envelope::message(topic, format), payload)
    }

    pub(super) fn send(&mut self, class: BusClass, mut envelope: Envelope, payload: &[u8]) -> Result<(), TransportError> {
        if payload.len() > self.settings.max_message_bytes {
            return Err(TransportError::TooLarge { bytes: payload.len() });
        }
        let chunk = self.bus(class).sample_len.max(1);
        let fragments = payload.len().div_ceil(chunk).max(1);
        envelope.fragments = u32::try_from(fragments).map_err(|_| TransportError::TooLarge { bytes: payload.len() })?;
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

    /// Sends one sample with `envelope` exactly as given (publisher id,
    /// sequence number, fragment numbers): a forger's sample, for tests.
    #[cfg(test)]
    pub(super) fn send_forged(&mut self, class: BusClass, envelope: Envelope, piece: &[u8]) {
        let bus = self.bus(class);
        let mut sample = bus.publisher.loan_slice_uninit(piece.len()).expect("loan");
        *sample.user_header_mut() = envelope;
        sample.write_from_slice(piece).send().expect("send");
    }

    /// Bytes held for messages being joined (tests).
    #[cfg(test)]
    pub(super) fn joining_bytes(&self) -> usize {
        self.partials.values().map(|p| p.bytes.len()).sum()
    }

    /// Publishers whose sequence numbers the reliable bus's reader keeps (tests).
    #[cfg(test)]
    pub(super) fn reliable_check_len(&self) -> usize {
        self.reliable.check.last.len()
    }

    /// Adds a subscription to `filter`, reading the buses it needs.
    pub(super) fn add_subscription(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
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

    /// Drops subscription `sub` and what it had not taken yet.
    pub(super) fn remove_subscription(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        self.subs.remove(&sub).map(|_| ()).ok_or(TransportError::UnknownSubscription(sub))
    }

    /// Moves what came for `sub` into `out`, receiving first.
    pub(super) fn drain_subscription(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        if !self.subs.contains_key(&sub) {
            return Err(TransportError::UnknownSubscription(sub));
        }
        self.pump()?;
        let (_, queue) = self.subs.get_mut(&sub).expect("checked above");
        out.extend(queue.drain(..));
        Ok(())
    }

    /// Receives everything waiting on both buses into the subscriptions'
    /// queues; status queries for peers served here are answered or queued.
    pub(super) fn pump(&mut self) -> Result<(), TransportError> {
        self.pump_bus(BusClass::Reliable)?;
        self.pump_bus(BusClass::Latest)
    }

    /// Starts reading `class` (idempotent).
    pub(super) fn read_bus(&mut self, class: BusClass) -> Result<(), TransportError> {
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

    /// Joins fragment `e` into its publisher's message; the whole message
    /// once its last fragment came. Bounded: a message announced larger
    /// than the size bound is refused at its first fragment, one unfinished
    /// after the settings' `fragment_max_age` is abandoned, and at most
    /// their `publishers_tracked` messages are joined at once (each counted).
    fn join(&mut self, e: Envelope, topic: Topic, format: PayloadFormat, bytes: &[u8]) -> Option<Vec<u8>> {
        if e.fragment == 0 {
            if self.partials.remove(&e.publisher).is_some_and(|p| !p.refused) {
                self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
            self.drop_stale_partials();
            let chunk = self.reliable.sample_len.max(1) as u64;
            let refused = u64::from(e.fragments) * chunk > self.settings.max_message_bytes as u64 + chunk;
            if refused {
                self.counters.oversized.fetch_add(1, Ordering::Relaxed);
            }
            let p = Partial { topic, format, next: 0, fragments: e.fragments, bytes: Vec::new(), started: Instant::now(), refused };
            self.partials.insert(e.publisher, p);
        }
        let Some(p) = self.partials.get_mut(&e.publisher) else {
            self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        if p.next != e.fragment || p.fragments != e.fragments || p.topic != topic || p.format != format {
            if !p.refused {
                self.counters.malformed.fetch_add(1, Ordering::Relaxed);
            }
            self.partials.remove(&e.publisher);
            return None;
        }
        p.next += 1;
        if !p.refused {
            p.bytes.extend_from_slice(bytes);
        }
        if p.next < p.fragments {
            self.bound_joining_bytes(e.publisher);
            return None;
        }
        self.partials.remove(&e.publisher).filter(|p| !p.refused).map(|p| p.bytes)
    }

    /// Abandons the oldest messages being joined (never `keep`'s) while
    /// together they hold more than [`JOINING_MAX_MESSAGES`] of the largest
    /// message: forged first fragments cannot make a reader hold 128 times it.
    fn bound_joining_bytes(&mut self, keep: u64) {
        let bound = self.settings.max_message_bytes.saturating_mul(JOINING_MAX_MESSAGES);
        while self.partials.values().map(|p| p.bytes.len()).sum::<usize>() > bound {
            let Some(oldest) = self.partials.iter().filter(|(k, _)| **k != keep).min_by_key(|(_, p)| p.started).map(|(k, _)| *k) else {
                break;
            };
            self.partials.remove(&oldest);
            self.counters.abandoned.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Abandons the messages unfinished for the settings'
    /// `fragment_max_age`, and the oldest while their `publishers_tracked`
    /// are being joined.
    fn drop_stale_partials(&mut self) {
        let before = self.partials.len();
        let (max_age, bound) = (self.settings.fragment_max_age, self.settings.publishers_tracked);
        self.partials.retain(|_, p| p.started.elapsed() < max_age);
        while self.partials.len() >= bound {
            let Some(oldest) = self.partials.iter().min_by_key(|(_, p)| p.started).map(|(k, _)| *k) else { break };
            self.partials.remove(&oldest);
        }
        let gone = before - self.partials.len();
        if gone > 0 {
            self.counters.abandoned.fetch_add(gone as u64, Ordering::Relaxed);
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

impl<S: Service + 'static> Iceoryx2Transport<S>
where
    Self: Send + Transport,
{
    /// Opens an emergency-stop tap: an endpoint of its own on this bank's
    /// bus, subscribed to the stop alone.
    pub(super) fn open_estop_tap(&self) -> Result<Box<dyn vinebank_transport::EstopTap>, TransportError> {
        let mut endpoint = Self::open(&self.settings).map_err(|e| err("estop tap", e))?;
        let sub = endpoint.subscribe(TopicFilter::all(vinebank_msg::TopicKind::Estop))?;
        Ok(Box::new(Iceoryx2EstopTap { endpoint, sub, rx: Vec::new() }))
    }
}
