//! The bus: the publishers (a topic's congestion control and priority),
//! the payloads' encodings (postcard tagged with type and version, or JSON),
//! the subscriptions fed from Zenoh's callbacks through the inbox, and the
//! emergency-stop tap (straight from Zenoh's callback to the control loop).

use super::{Inbound, ZenohTransport, other};
use crate::tuning::ESTOP_TAP_DEPTH;
use std::borrow::Cow;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use vinebank_msg::{Topic, TopicFilter, TopicKind, schema_of};
use vinebank_transport::{PayloadFormat, Received, SubscriptionId, TransportError};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};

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

pub(super) fn format_of(encoding: &Encoding) -> PayloadFormat {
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

impl ZenohTransport {
    /// Whether at least one subscriber somewhere matches `topic` (for start-up:
    /// a put before the other side's subscriber is known is lost).
    pub fn has_subscribers(&mut self, topic: &Topic) -> Result<bool, TransportError> {
        let publisher = self.publisher(topic)?;
        Ok(publisher.matching_status().wait().map_err(other("matching status"))?.matching())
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
                .map_err(other("publisher"))?;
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

    pub(super) fn publish_message(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        let encoding = self.encoding(payload, format);
        let publisher = self.publisher(topic)?;
        publisher.put(payload.to_vec()).encoding(encoding).wait().map_err(other("put"))
    }

    pub(super) fn add_subscription(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
        let id = SubscriptionId(self.next_sub);
        self.next_sub += 1;
        let tx = self.inbox_tx.clone();
        let bank = self.bank.clone();
        let counters = Arc::clone(&self.counters);
        let arrival = Arc::clone(&self.arrival);
        let (max_bytes, max_samples) = self.inbox_bounds;
        let sub = self
            .session
            .declare_subscriber(filter.key_expr(&self.bank))
            .allowed_origin(if self.others_only { zenoh::sample::Locality::Remote } else { zenoh::sample::Locality::Any })
            .callback(move |sample| {
                let Some(topic) = Topic::from_key_expr(&bank, sample.key_expr().as_str()) else {
                    counters.foreign_keys.fetch_add(1, Ordering::Relaxed);
                    return;
                };
                let bytes = sample.payload().len() as u64;
                let must_arrive = matches!(topic.kind, TopicKind::Estop | TopicKind::EstopRelease);
                let full = counters.inbox_samples.load(Ordering::Relaxed) >= max_samples
                    || counters.inbox_bytes.load(Ordering::Relaxed) + bytes > max_bytes;
                if full && !must_arrive {
                    counters.inbox_full.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                counters.inbox_samples.fetch_add(1, Ordering::Relaxed);
                counters.inbox_bytes.fetch_add(bytes, Ordering::Relaxed);
                let received = Received { topic, payload: sample.payload().to_bytes().into_owned(), format: format_of(sample.encoding()) };
                let _ = tx.send(Inbound::Data(id, received));
                if let Some(w) = arrival.get() {
                    w();
                }
            })
            .wait()
            .map_err(other("subscriber"))?;
        self.subs.insert(id, (sub, VecDeque::new()));
        Ok(id)
    }

    pub(super) fn remove_subscription(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        let (s, _) = self.subs.remove(&sub).ok_or(TransportError::UnknownSubscription(sub))?;
        s.undeclare().wait().map_err(other("undeclare subscriber"))
    }

    pub(super) fn drain_subscription(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        self.drain_inbox();
        let (_, q) = self.subs.get_mut(&sub).ok_or(TransportError::UnknownSubscription(sub))?;
        out.extend(q.drain(..));
        Ok(())
    }

    pub(super) fn open_estop_tap(&mut self) -> Result<Option<Box<dyn vinebank_transport::EstopTap>>, TransportError> {
        let (tx, rx) = std::sync::mpsc::sync_channel(ESTOP_TAP_DEPTH);
        let counters = Arc::clone(&self.counters);
        let sub = self
            .session
            .declare_subscriber(Topic::bank(TopicKind::Estop).key_expr(&self.bank))
            .callback(move |sample| {
                if let Err(std::sync::mpsc::TrySendError::Full(_)) = tx.try_send(sample.payload().to_bytes().into_owned()) {
                    counters.estop_tap_full.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(other("estop tap"))?;
        Ok(Some(Box::new(ZenohEstopTap { rx, _sub: sub })))
    }
}
