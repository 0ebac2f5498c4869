//! Received bytes -> messages, through the one codec.

use vinebank_msg::{DecodeError, DetectedApple, Message, Topic, TopicKind, decode, decode_json_detections, decode_json_tip};
use vinebank_transport::{PayloadFormat, Received};

/// A decoded arrival.
#[derive(Debug, Clone, PartialEq)]
pub enum Incoming {
    /// A vinebank message.
    Message(Message),
    /// Detections published as JSON (platform frame, stamped on arrival).
    JsonDetections(Vec<DetectedApple>),
}

/// Decodes one arrival. JSON is accepted on the detections topic and on
/// an arm's tip key only,
/// and a message only on its own topic: a release published on the
/// engage key (where access control lets anyone publish), or one arm's
/// assignment on another arm's key, is refused.
pub fn decode_received(r: &Received) -> Result<Incoming, DecodeError> {
    match r.format {
        PayloadFormat::Postcard => {
            let m = decode(&r.payload)?;
            if m.topic() != r.topic {
                return Err(DecodeError::WrongTopic { type_name: m.type_name(), topic: r.topic });
            }
            Ok(Incoming::Message(m))
        }
        PayloadFormat::Json if r.topic.kind == TopicKind::Detections => decode_json_detections(&r.payload).map(Incoming::JsonDetections),
        PayloadFormat::Json if r.topic.kind == TopicKind::ArmTip => {
            let arm = r.topic.arm.ok_or(DecodeError::TipOnNoArm)?;
            decode_json_tip(&r.payload, arm).map(|t| Incoming::Message(Message::TipSample(t)))
        }
        PayloadFormat::Json => Err(DecodeError::JsonNotAccepted { kind: r.topic.kind }),
    }
}

/// Decodes what an agent's stop tap heard. The tap listens on the engage
/// key only (the transport hands over bytes, not the key), so it takes an
/// engage only: a release put on that key, where every credential may
/// publish, is refused as any message off its own topic is, and so is any
/// other message.
pub fn decode_tapped_stop(payload: &[u8]) -> Result<Message, DecodeError> {
    match decode_received(&Received::postcard(Topic::bank(TopicKind::Estop), payload.to_vec()))? {
        Incoming::Message(m) => Ok(m),
        // (Postcard is never taken for JSON.)
        Incoming::JsonDetections(_) => Err(DecodeError::JsonNotAccepted { kind: TopicKind::Estop }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::{encode, samples};

    #[test]
    fn json_is_taken_on_detections_only() {
        let json = br#"[{"id": 1, "x": 0.0, "y": 1.2, "z": 1.5}]"#.to_vec();
        let on = |kind| Received { topic: Topic::bank(kind), payload: json.clone(), format: PayloadFormat::Json };
        assert!(matches!(decode_received(&on(TopicKind::Detections)), Ok(Incoming::JsonDetections(a)) if a.len() == 1));
        assert!(decode_received(&on(TopicKind::Estop)).is_err());
        let stop = Message::EmergencyStop(samples::press(1));
        let r = Received::postcard(Topic::bank(TopicKind::Estop), encode(&stop));
        assert_eq!(decode_received(&r), Ok(Incoming::Message(stop)));
        assert!(decode_received(&Received::postcard(Topic::bank(TopicKind::Estop), vec![9, 9, 9])).is_err());
    }

    #[test]
    fn a_tracker_may_publish_tip_samples_as_json_on_its_arms_key() {
        use vinebank_msg::ArmId;
        let on = |json: &str| Received {
            topic: Topic::arm(TopicKind::ArmTip, ArmId(2)),
            payload: json.as_bytes().to_vec(),
            format: PayloadFormat::Json,
        };
        match decode_received(&on(r#"{"time_s": 12.5, "x": 0.61, "y": 0.02, "z": -0.05}"#)) {
            Ok(Incoming::Message(Message::TipSample(t))) => assert_eq!((t.arm, t.tip_arm_m), (ArmId(2), [0.61, 0.02, -0.05])),
            other => panic!("{other:?}"),
        }
        for bad in [
            r#"{"time_s": 1, "x": 0, "y": 0}"#,
            r#"{"time_s": 1, "x": 0, "y": 0, "z": 0, "w": 1}"#,
            r#"{"time_s": 1, "x": 1e999, "y": 0, "z": 0}"#,
            "[]",
        ] {
            assert!(decode_received(&on(bad)).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_message_is_taken_on_its_own_topic_only() {
        let release = Message::StopRelease(samples::release(&[1], 1));
        assert_eq!(release.topic(), Topic::bank(TopicKind::EstopRelease));
        let on_engage_key = Received::postcard(Topic::bank(TopicKind::Estop), encode(&release));
        assert!(decode_received(&on_engage_key).is_err(), "a release where anyone may publish");
        let on_its_key = Received::postcard(Topic::bank(TopicKind::EstopRelease), encode(&release));
        assert_eq!(decode_received(&on_its_key), Ok(Incoming::Message(release)));
    }

    #[test]
    fn the_stop_tap_takes_a_press_only() {
        // The attack: a release (even a real, signed one) put on the engage
        // key the tap listens to.
        let stop = samples::press(7);
        assert_eq!(decode_tapped_stop(&encode(&Message::EmergencyStop(stop.clone()))), Ok(Message::EmergencyStop(stop)));
        let release = Message::StopRelease(samples::release(&[7], 1));
        assert!(matches!(decode_tapped_stop(&encode(&release)), Err(DecodeError::WrongTopic { .. })));
        let other = Message::Heartbeat(vinebank_msg::samples::coordinator_heartbeat(1.0, 1));
        assert!(decode_tapped_stop(&encode(&other)).is_err(), "only stops");
        assert!(decode_tapped_stop(&[1, 2, 3]).is_err());
    }
}
