//! The header every bus sample carries, and how vinebank's topics map onto it.
//!
//! A bus sample is a byte slice (a codec-encoded message, or a fragment of
//! one) behind an [`Envelope`]. The envelope names the topic, the format,
//! the publisher and its sequence number, so that a consumer can filter
//! without decoding and count, per publisher, what it lost or saw twice.

use iceoryx2::prelude::ZeroCopySend;
use vinebank_msg::{ArmId, Topic, TopicKind};
use vinebank_transport::{PayloadFormat, Peer};

/// What a bus sample is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EnvelopeKind {
    /// (A fragment of) a published message.
    Message = 0,
    /// A status query: `peer` names whose status, `query` the asker's id.
    StatusQuery = 1,
}

/// No arm: the topic is the bank's, or the peer is the coordinator.
pub const NO_ARM: u32 = u32::MAX;

/// The user header of every bus sample (`#[repr(C)]`, 48 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("vinebank::Envelope")]
pub struct Envelope {
    /// The publishing endpoint: random per endpoint, never 0.
    pub publisher: u64,
    /// Per publisher and bus class: +1 per sample, from 1.
    pub seq: u64,
    /// The asker's query id (status queries only).
    pub query: u64,
    /// [`EnvelopeKind`] as a number.
    pub kind: u32,
    /// The topic kind: its index in [`TopicKind::ALL`].
    pub topic: u32,
    /// The topic's (or queried peer's) arm, or [`NO_ARM`].
    pub arm: u32,
    /// 0 postcard, 1 JSON.
    pub format: u32,
    /// Which fragment of the message this sample is, from 0.
    pub fragment: u32,
    /// How many fragments the message has (1 for most).
    pub fragments: u32,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            publisher: 0,
            seq: 0,
            query: 0,
            kind: EnvelopeKind::Message as u32,
            topic: 0,
            arm: NO_ARM,
            format: 0,
            fragment: 0,
            fragments: 1,
        }
    }
}

impl Envelope {
    /// The envelope of a message on `topic`.
    #[must_use]
    pub fn message(topic: &Topic, format: PayloadFormat) -> Self {
        Self {
            topic: topic_code(topic.kind),
            arm: topic.arm.map_or(NO_ARM, |a| u32::from(a.0)),
            format: match format {
                PayloadFormat::Postcard => 0,
                PayloadFormat::Json => 1,
            },
            ..Self::default()
        }
    }

    /// The envelope of a status query for `peer`.
    #[must_use]
    pub fn status_query(peer: Peer, query: u64) -> Self {
        Self { kind: EnvelopeKind::StatusQuery as u32, arm: peer_code(peer), query, ..Self::default() }
    }

    /// The topic, if the envelope names one of ours.
    #[must_use]
    pub fn topic(&self) -> Option<Topic> {
        let kind = *TopicKind::ALL.get(self.topic as usize)?;
        let arm = if self.arm == NO_ARM { None } else { Some(ArmId(u16::try_from(self.arm).ok()?)) };
        if kind.per_arm() != arm.is_some() {
            return None;
        }
        Some(Topic { kind, arm })
    }

    /// The payload format, if known.
    #[must_use]
    pub fn payload_format(&self) -> Option<PayloadFormat> {
        match self.format {
            0 => Some(PayloadFormat::Postcard),
            1 => Some(PayloadFormat::Json),
            _ => None,
        }
    }

    /// The queried peer of a status query.
    #[must_use]
    pub fn peer(&self) -> Option<Peer> {
        peer_of(self.arm)
    }
}

/// A topic kind's number on the bus.
#[must_use]
pub fn topic_code(kind: TopicKind) -> u32 {
    TopicKind::ALL.iter().position(|k| *k == kind).map_or(u32::MAX, |i| i as u32)
}

/// A peer's number on the bus: its arm id, or [`NO_ARM`] for the coordinator.
#[must_use]
pub fn peer_code(peer: Peer) -> u32 {
    match peer {
        Peer::Arm(a) => u32::from(a.0),
        Peer::Coordinator => NO_ARM,
    }
}

/// The peer a number names.
#[must_use]
pub fn peer_of(code: u32) -> Option<Peer> {
    if code == NO_ARM { Some(Peer::Coordinator) } else { u16::try_from(code).ok().map(|a| Peer::Arm(ArmId(a))) }
}

/// Which bus class a topic travels on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BusClass {
    /// Latest-value traffic: state, heartbeats, odometry. Safe overflow: a
    /// slow reader loses the oldest samples; a publisher never waits.
    Latest,
    /// Must-not-lose traffic: assignments, cancels, outcomes, the stop,
    /// detections, the scene, platform orders, status queries. No overflow:
    /// a publisher waits (bounded) for a full reader.
    Reliable,
}

/// The class of a topic kind.
#[must_use]
pub fn class_of(kind: TopicKind) -> BusClass {
    match kind {
        TopicKind::ArmState | TopicKind::ArmHeartbeat | TopicKind::CoordinatorHeartbeat | TopicKind::Platform | TopicKind::ArmTip => {
            BusClass::Latest
        }
        TopicKind::ArmOutcome
        | TopicKind::ArmAssignment
        | TopicKind::Detections
        | TopicKind::Estop
        | TopicKind::EstopRelease
        | TopicKind::SceneApples
        | TopicKind::PlatformCommand => BusClass::Reliable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_survives_its_envelope() {
        for kind in TopicKind::ALL {
            let topic = if kind.per_arm() { Topic::arm(kind, ArmId(7)) } else { Topic::bank(kind) };
            let e = Envelope::message(&topic, PayloadFormat::Json);
            assert_eq!(e.topic(), Some(topic));
            assert_eq!(e.payload_format(), Some(PayloadFormat::Json));
        }
    }

    #[test]
    fn a_foreign_envelope_names_no_topic() {
        let bad_kind = Envelope { topic: 99, ..Envelope::default() };
        assert_eq!(bad_kind.topic(), None);
        // A per-arm kind without an arm, and a bank kind with one.
        let no_arm = Envelope { topic: topic_code(TopicKind::ArmOutcome), arm: NO_ARM, ..Envelope::default() };
        assert_eq!(no_arm.topic(), None);
        let with_arm = Envelope { topic: topic_code(TopicKind::Estop), arm: 2, ..Envelope::default() };
        assert_eq!(with_arm.topic(), None);
        assert_eq!(Envelope { format: 9, ..Envelope::default() }.payload_format(), None);
    }

    #[test]
    fn peers_round_trip_through_their_code() {
        for peer in [Peer::Coordinator, Peer::Arm(ArmId(0)), Peer::Arm(ArmId(65535))] {
            assert_eq!(peer_of(peer_code(peer)), Some(peer));
        }
        assert_eq!(peer_of(70_000), None);
    }

    #[test]
    fn the_envelope_layout_is_fixed() {
        assert_eq!(std::mem::size_of::<Envelope>(), 48);
        assert_eq!(std::mem::align_of::<Envelope>(), 8);
    }
}
