//! One pump per participant: what a participant does with its transport,
//! written once and used both by the one-process simulation's world
//! (`vinebank-sim`) and by the processes' runners (`vinebank-node`), so the
//! simulation runs the deployment's code path: the same subscriptions, the
//! same decoding (JSON detections included), the same hand-over to the
//! sans-IO core and the same publication of what it returns.
//!
//! A pump has no clock and no threads: time comes in as `now_s`, and when
//! to pump is the caller's (the world: every so many control periods; a
//! process: when its transport wakes it).
//!
//! * [`inbound`]: received bytes to messages through the one codec.
//! * [`CoordinatorPump`]: the coordinator's subscriptions, liveliness and outbox.
//! * [`AgentPump`]: an agent's subscriptions, token and outbox.
//! * [`EmulatorPump`]: a firmware emulator's truth in and tip samples out.
//! * [`ScenePump`]: the scene's subscriptions (its core, `vinebank_sim::Scene`,
//!   sits above this crate, so the pump hands arrivals to a closure).

pub mod inbound;
pub mod versions;

pub use inbound::{Incoming, decode_received, decode_tapped_stop};
pub use versions::ForeignVersions;

use vinebank_agent::Agent;
use vinebank_coordinator::Coordinator;
use vinebank_msg::{ArmId, Detections, Message, TopicFilter, TopicKind, encode};
use vinebank_transport::{LivelinessEvent, Peer, Received, SubscriptionId, Transport, TransportError};

/// Publishes every message through the codec.
///
/// # Errors
/// The first [`TransportError`].
pub fn publish_all(transport: &mut dyn Transport, messages: impl IntoIterator<Item = Message>) -> Result<(), TransportError> {
    for m in messages {
        transport.publish(&m.topic(), &encode(&m))?;
    }
    Ok(())
}

/// Polls every subscription and hands each arrival, decoded, to `take`;
/// a message in another wire version goes to `versions` instead (it is
/// not malformed: its sender speaks another version, which is said once).
fn drain(
    transport: &mut dyn Transport,
    subs: &[SubscriptionId],
    rx: &mut Vec<Received>,
    versions: &mut ForeignVersions,
    take: &mut dyn FnMut(Result<Incoming, vinebank_msg::DecodeError>),
) -> Result<(), TransportError> {
    for &sub in subs {
        rx.clear();
        transport.poll(sub, rx)?;
        for r in rx.iter() {
            match decode_received(r) {
                Err(vinebank_msg::DecodeError::UnknownVersion { found }) if versions::plausible(found) => versions.note(found),
                decoded => take(decoded),
            }
        }
    }
    Ok(())
}

/// As [`drain`], for a participant that takes messages only (no JSON):
/// each to `deliver`; returns how many failed to decode.
fn drain_messages(
    transport: &mut dyn Transport,
    subs: &[SubscriptionId],
    rx: &mut Vec<Received>,
    versions: &mut ForeignVersions,
    deliver: &mut dyn FnMut(Message),
) -> Result<u64, TransportError> {
    let mut malformed = 0;
    drain(transport, subs, rx, versions, &mut |arrival| match arrival {
        Ok(Incoming::Message(m)) => deliver(m),
        Ok(Incoming::JsonDetections(_)) | Err(_) => malformed += 1,
    })?;
    Ok(malformed)
}

/// The coordinator's side of its transport.
#[derive(Debug)]
pub struct CoordinatorPump {
    subs: Vec<SubscriptionId>,
    rx: Vec<Received>,
    events: Vec<LivelinessEvent>,
    versions: ForeignVersions,
}

impl CoordinatorPump {
    /// Subscribes to what a coordinator hears (arm state, outcomes and
    /// heartbeats, detections, odometry, the emergency stop), watches
    /// liveliness and declares the coordinator alive.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn open(transport: &mut dyn Transport) -> Result<Self, TransportError> {
        let kinds = [
            TopicKind::ArmState,
            TopicKind::ArmOutcome,
            TopicKind::ArmHeartbeat,
            TopicKind::Detections,
            TopicKind::Platform,
            TopicKind::Estop,
            TopicKind::EstopRelease,
        ];
        let subs = kinds.into_iter().map(|k| transport.subscribe(TopicFilter::all(k))).collect::<Result<_, _>>()?;
        transport.watch_liveliness()?;
        transport.declare_alive(Peer::Coordinator)?;
        Ok(Self { subs, rx: Vec::new(), events: Vec::new(), versions: ForeignVersions::default() })
    }

    /// Messages heard in other wire versions.
    pub fn versions(&mut self) -> &mut ForeignVersions {
        &mut self.versions
    }

    /// Hands everything waiting to the core at `now_s`: messages (JSON
    /// detections stamped with the arrival time and the platform's
    /// position), then arms that came or went. `seen` sees every decoded
    /// message first. Returns how many arrivals failed to decode (counted
    /// by the core too).
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn intake(
        &mut self,
        transport: &mut dyn Transport,
        core: &mut Coordinator,
        now_s: f64,
        seen: &mut dyn FnMut(&Message),
    ) -> Result<u64, TransportError> {
        let mut malformed = 0;
        drain(transport, &self.subs, &mut self.rx, &mut self.versions, &mut |arrival| match arrival {
            Ok(Incoming::Message(m)) => {
                seen(&m);
                core.handle(now_s, &m);
            }
            Ok(Incoming::JsonDetections(apples)) => {
                let m = Message::Detections(Detections { time_s: now_s, platform_x_m: core.platform_x_m(now_s), apples });
                seen(&m);
                core.handle(now_s, &m);
            }
            Err(_) => {
                malformed += 1;
                core.note_malformed();
            }
        })?;
        self.events.clear();
        transport.poll_liveliness(&mut self.events)?;
        for e in &self.events {
            match *e {
                LivelinessEvent::Alive(Peer::Arm(a)) => core.arm_alive(now_s, a, true),
                LivelinessEvent::Gone(Peer::Arm(a)) => core.arm_alive(now_s, a, false),
                _ => {}
            }
        }
        Ok(malformed)
    }

    /// Publishes what the core queued (assignments, cancels, heartbeats, platform orders).
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn publish_outbox(&self, transport: &mut dyn Transport, core: &mut Coordinator) -> Result<(), TransportError> {
        publish_all(transport, core.drain_outbox())
    }
}

/// An agent's side of its transport.
#[derive(Debug)]
pub struct AgentPump {
    arm: ArmId,
    subs: Vec<SubscriptionId>,
    rx: Vec<Received>,
    versions: ForeignVersions,
}

impl AgentPump {
    /// Subscribes to what arm `arm`'s agent hears (its assignments, the
    /// emergency stop, odometry, the coordinator's heartbeat, the scene's
    /// ground truth for simulated drivers, a tracker's tip samples for
    /// real ones) and declares the arm alive.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn open(transport: &mut dyn Transport, arm: ArmId) -> Result<Self, TransportError> {
        let subs = [
            TopicFilter::arm(TopicKind::ArmAssignment, arm),
            TopicFilter::all(TopicKind::Estop),
            TopicFilter::all(TopicKind::EstopRelease),
            TopicFilter::all(TopicKind::Platform),
            TopicFilter::all(TopicKind::CoordinatorHeartbeat),
            TopicFilter::all(TopicKind::SceneApples),
            TopicFilter::arm(TopicKind::ArmTip, arm),
        ]
        .into_iter()
        .map(|f| transport.subscribe(f))
        .collect::<Result<_, _>>()?;
        transport.declare_alive(Peer::Arm(arm))?;
        Ok(Self { arm, subs, rx: Vec::new(), versions: ForeignVersions::default() })
    }

    /// Messages heard in other wire versions.
    pub fn versions(&mut self) -> &mut ForeignVersions {
        &mut self.versions
    }

    /// The arm.
    #[must_use]
    pub fn arm(&self) -> ArmId {
        self.arm
    }

    /// Hands every decoded arrival to `deliver` (the agent core, or the
    /// channel to a control thread); returns how many failed to decode
    /// (an agent takes no JSON).
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn intake(&mut self, transport: &mut dyn Transport, deliver: &mut dyn FnMut(Message)) -> Result<u64, TransportError> {
        drain_messages(transport, &self.subs, &mut self.rx, &mut self.versions, deliver)
    }

    /// Publishes what the agent core queued (state, heartbeats, pick reports).
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn publish_outbox(&self, transport: &mut dyn Transport, agent: &mut Agent) -> Result<(), TransportError> {
        publish_all(transport, agent.drain_outbox())
    }
}

/// A firmware emulator's side of its transport: it hears the scene's
/// truth and the platform's odometry (to hang the real apple in front of
/// its simulated arm) and publishes the tracker's tip samples.
#[derive(Debug)]
pub struct EmulatorPump {
    subs: Vec<SubscriptionId>,
    rx: Vec<Received>,
    versions: ForeignVersions,
}

impl EmulatorPump {
    /// Subscribes to the scene's truth and the odometry.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn open(transport: &mut dyn Transport) -> Result<Self, TransportError> {
        let subs = [TopicKind::SceneApples, TopicKind::Platform]
            .into_iter()
            .map(|k| transport.subscribe(TopicFilter::all(k)))
            .collect::<Result<_, _>>()?;
        Ok(Self { subs, rx: Vec::new(), versions: ForeignVersions::default() })
    }

    /// Hands every decoded arrival to `deliver`; returns how many failed to decode.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn intake(&mut self, transport: &mut dyn Transport, deliver: &mut dyn FnMut(Message)) -> Result<u64, TransportError> {
        drain_messages(transport, &self.subs, &mut self.rx, &mut self.versions, deliver)
    }
}

/// The scene's side of its transport: what the simulated row and platform
/// hear (pick reports, the coordinator's platform orders, detections from
/// others, JSON included).
#[derive(Debug)]
pub struct ScenePump {
    subs: Vec<SubscriptionId>,
    rx: Vec<Received>,
    versions: ForeignVersions,
}

impl ScenePump {
    /// Subscribes to what the scene hears.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn open(transport: &mut dyn Transport) -> Result<Self, TransportError> {
        // The stop's keys and the coordinator's latch: the drive halts under a stop.
        let subs = [
            TopicKind::ArmOutcome,
            TopicKind::PlatformCommand,
            TopicKind::Detections,
            TopicKind::Estop,
            TopicKind::EstopRelease,
            TopicKind::CoordinatorHeartbeat,
        ]
        .into_iter()
        .map(|k| transport.subscribe(TopicFilter::all(k)))
        .collect::<Result<_, _>>()?;
        Ok(Self { subs, rx: Vec::new(), versions: ForeignVersions::default() })
    }

    /// Messages heard in other wire versions.
    pub fn versions(&mut self) -> &mut ForeignVersions {
        &mut self.versions
    }

    /// Hands every arrival, decoded (or the error), to `deliver`.
    ///
    /// # Errors
    /// [`TransportError`] from the transport.
    pub fn intake(
        &mut self,
        transport: &mut dyn Transport,
        deliver: &mut dyn FnMut(Result<Incoming, vinebank_msg::DecodeError>),
    ) -> Result<(), TransportError> {
        drain(transport, &self.subs, &mut self.rx, &mut self.versions, deliver)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::Topic;
    use vinebank_transport::{InProcBus, PayloadFormat};

    #[test]
    fn the_agent_pump_delivers_its_topics_and_counts_what_does_not_decode() {
        let bus = InProcBus::new();
        let mut agent_end = bus.endpoint();
        let mut other = bus.endpoint();
        let mut pump = AgentPump::open(&mut agent_end, ArmId(2)).unwrap();
        let stop = Message::EmergencyStop(vinebank_msg::samples::press(1));
        publish_all(&mut other, [stop.clone()]).unwrap();
        let garbage = [u8::try_from(vinebank_msg::WIRE_VERSION).unwrap(), 0xff, 0xff, 0xff];
        other.publish(&Topic::arm(TopicKind::ArmAssignment, ArmId(2)), &garbage).unwrap();
        // A message of another release: not malformed, counted by version.
        other.publish(&Topic::arm(TopicKind::ArmAssignment, ArmId(2)), &[2, 3, 0]).unwrap();
        // Another arm's assignment is not for this pump.
        other.publish(&Topic::arm(TopicKind::ArmAssignment, ArmId(3)), &[1, 2, 3]).unwrap();
        other.publish_as(&Topic::bank(TopicKind::Estop), b"{}", PayloadFormat::Json).unwrap();
        let mut got = Vec::new();
        let malformed = pump.intake(&mut agent_end, &mut |m| got.push(m)).unwrap();
        assert_eq!(got, vec![stop]);
        assert_eq!(malformed, 2, "garbage on its assignment key and JSON on the stop");
        assert_eq!(pump.versions().counts().get(&2), Some(&1), "the version-2 message");
        assert_eq!(pump.versions().take_notices().len(), 1);
    }
}
