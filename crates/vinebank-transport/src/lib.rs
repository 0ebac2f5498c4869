//! How vinebank's processes (or in-process participants) exchange messages.
//!
//! [`Transport`] is deliberately small and poll-based, so the sans-IO agent
//! and coordinator cores never see it: a runner polls the transport, feeds
//! decoded messages to a core, and publishes what the core returns.
//! Payloads are bytes from [`vinebank_msg::codec`]; a transport that can
//! carry typed frames without serialising (iceoryx2, later) still fits:
//! it implements the same calls.
//!
//! * [`inproc`]: the in-process bus of the one-process simulation.
//! * [`conformance`]: the suite, written once, that every transport passes.
//! * [`latency`]: the figures every transport benchmark reports.

pub mod conformance;
pub mod inproc;
pub mod latency;

pub use inproc::{InProcBus, InProcEndpoint};
pub use latency::LatencyStats;

use std::time::Duration;
use vinebank_msg::{ArmId, Topic, TopicFilter};

/// Wakes a runner blocked in [`Transport::wait`] from another thread (a
/// control loop that queued something to publish).
pub type Waker = Box<dyn Fn() + Send + Sync>;

/// A subscription handle, local to one endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SubscriptionId(pub u32);

/// How a payload is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PayloadFormat {
    /// [`vinebank_msg::codec`]'s binary form (postcard, versioned): what vinebank publishes.
    #[default]
    Postcard,
    /// JSON, as Python tools publish detections (see `codec::decode_json_detections`).
    Json,
}

/// A message as received.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Received {
    /// Where it was published.
    pub topic: Topic,
    /// The encoded message.
    pub payload: Vec<u8>,
    /// How it is encoded.
    pub format: PayloadFormat,
}

impl Received {
    /// A postcard-encoded message as received.
    #[must_use]
    pub fn postcard(topic: Topic, payload: Vec<u8>) -> Self {
        Self { topic, payload, format: PayloadFormat::Postcard }
    }
}

/// Who a liveliness token speaks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Peer {
    /// An arm's agent (`alive/arm/<id>`).
    Arm(ArmId),
    /// The coordinator (`alive/coordinator`).
    Coordinator,
}

/// A peer appeared or went away.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LivelinessEvent {
    /// The peer's token was declared (or was already there when we looked).
    Alive(Peer),
    /// The token was undeclared, or its owner died or was cut off.
    Gone(Peer),
}

/// The cause an underlying transport reports, boxed (each backend has its own error types).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// A transport failure.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The subscription id is not one of this endpoint's.
    #[error("unknown subscription {0:?}")]
    UnknownSubscription(SubscriptionId),
    /// The other side is gone (bus dropped, session closed).
    #[error("transport closed")]
    Closed,
    /// The underlying transport failed at one of its calls.
    #[error("transport: {backend} {context}")]
    Backend {
        /// Which transport (`zenoh`, `iceoryx2`).
        backend: &'static str,
        /// The call that failed (`put`, `loan`, `status service`, ...).
        context: &'static str,
        /// What the transport reported.
        #[source]
        source: BoxError,
    },
    /// A message too large for the transport to carry.
    #[error("transport: a message of {bytes} bytes is too large")]
    TooLarge {
        /// The message's size.
        bytes: usize,
    },
}

/// Where an agent's control loop puts its full-rate state frames: on the
/// control thread, every period. A sink never blocks and never allocates
/// per frame (a slow reader loses old frames instead).
pub trait StateFrameSink: Send {
    /// Publishes one frame.
    ///
    /// # Errors
    /// [`TransportError`] if the frame could not be handed over.
    fn send(&mut self, frame: &vinebank_msg::StateFrame) -> Result<(), TransportError>;
}

/// Emergency stops for an agent's control loop itself: it reads them on
/// the control thread every period, so a stop never waits behind the
/// runner's network thread (Zenoh: fed straight from the subscriber's
/// callback; iceoryx2: a subscriber of the control thread's own).
pub trait EstopTap: Send {
    /// Moves the codec-encoded stop messages that arrived since the last
    /// call into `out`; never blocks.
    ///
    /// # Errors
    /// [`TransportError`] if the tap broke.
    fn poll(&mut self, out: &mut Vec<Vec<u8>>) -> Result<(), TransportError>;
}

/// Publish, subscribe, liveliness and status queries: all the cores' runners need.
pub trait Transport {
    /// A second way in for emergency stops, for a control loop to read
    /// itself (see [`EstopTap`]); the default is none (the in-process bus
    /// delivers on the caller's thread anyway).
    ///
    /// # Errors
    /// [`TransportError`] if the transport should give one but cannot.
    fn estop_tap(&mut self) -> Result<Option<Box<dyn EstopTap>>, TransportError> {
        Ok(None)
    }

    /// A sink for `arm`'s full-rate state frames, if this transport carries
    /// them (only same-host transports do; the default is none).
    ///
    /// # Errors
    /// [`TransportError`] if the transport should carry them but cannot.
    fn state_frame_sink(&mut self, arm: ArmId) -> Result<Option<Box<dyn StateFrameSink>>, TransportError> {
        let _ = arm;
        Ok(None)
    }

    /// Publishes a codec-encoded `payload` on `topic`.
    fn publish(&mut self, topic: &Topic, payload: &[u8]) -> Result<(), TransportError> {
        self.publish_as(topic, payload, PayloadFormat::Postcard)
    }
    /// Publishes `payload`, encoded as `format`, on `topic`.
    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError>;
    /// From now on this endpoint does not hear its own publications (a
    /// gateway, which republishes what it hears, must not hear itself).
    fn hear_only_others(&mut self) -> Result<(), TransportError>;
    /// Starts receiving every topic that `filter` matches.
    fn subscribe(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError>;
    /// Stops a subscription; messages not yet polled are dropped.
    fn unsubscribe(&mut self, sub: SubscriptionId) -> Result<(), TransportError>;
    /// Moves every message received on `sub` since the last poll into `out`,
    /// in publication order per publisher.
    fn poll(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError>;
    /// Declares that `peer` is alive, until undeclared or this endpoint dies.
    fn declare_alive(&mut self, peer: Peer) -> Result<(), TransportError>;
    /// Withdraws a declaration.
    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError>;
    /// Starts watching liveliness: the peers alive now arrive as `Alive` events.
    fn watch_liveliness(&mut self) -> Result<(), TransportError>;
    /// Moves liveliness events since the last poll into `out`.
    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError>;
    /// Blocks until a message or a liveliness event is waiting, or `timeout`
    /// passed; returns whether something is waiting. A runner's idle wait:
    /// it wakes on traffic instead of polling on a period. (The in-process
    /// bus is single-threaded: it answers at once.)
    fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError>;
    /// A waker for [`Transport::wait`], if the transport can block (the
    /// in-process bus never does).
    fn waker(&mut self) -> Option<Waker> {
        None
    }
    /// Sets the JSON that queries of `peer`'s status get as answer from now
    /// on (`.../arm/<id>/status` or `.../coordinator/status`).
    fn serve_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError>;
    /// Answers the queries of `peer`'s status that arrived since the last
    /// call, all with one `build()`; returns how many were answered. The
    /// first call starts serving. A runner that calls this every turn builds
    /// its status only when someone asks, never on a timer. (Transports that
    /// answer on the asker's thread, like the in-process bus, answer from the
    /// last build and build again for the next query.)
    fn answer_status_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError>;
    /// Asks for `peer`'s status; `None` if nobody answered within `timeout`.
    fn query_status(&mut self, peer: Peer, timeout: Duration) -> Result<Option<Vec<u8>>, TransportError>;
    /// One-line notices of what the transport did on its own since the
    /// last call that an operator should see once (the clean-up after a
    /// dead process); the runner logs them.
    fn take_notices(&mut self) -> Vec<String> {
        Vec::new()
    }
}
