//! The one codec: `[version: u16 varint][Message: postcard]`, nothing after.

use crate::Message;

/// The wire version this build speaks.
pub const WIRE_VERSION: u16 = 1;

/// Why bytes did not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The buffer was empty or ended inside the version.
    #[error("truncated: no version field")]
    NoVersion,
    /// A version this build does not speak.
    #[error("unknown wire version {found} (this build speaks {WIRE_VERSION})")]
    UnknownVersion {
        /// The version on the wire.
        found: u16,
    },
    /// The body is not a valid message.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A valid message followed by extra bytes.
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
}

/// Encodes a message with the current wire version.
#[must_use]
pub fn encode(msg: &Message) -> Vec<u8> {
    // Serialising our own enum into a Vec cannot fail. Most messages fit in
    // 128 bytes: one allocation instead of a growing vector.
    postcard::to_extend(&(WIRE_VERSION, msg), Vec::with_capacity(128)).unwrap_or_default()
}

/// Decodes bytes into a message; never panics.
pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    let (version, rest): (u16, &[u8]) = postcard::take_from_bytes(bytes).map_err(|_| DecodeError::NoVersion)?;
    if version != WIRE_VERSION {
        return Err(DecodeError::UnknownVersion { found: version });
    }
    let (msg, rest): (Message, &[u8]) = postcard::take_from_bytes(rest).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;
    use proptest::prelude::*;

    fn samples() -> Vec<Message> {
        vec![
            Message::ArmStatus(ArmStatus {
                arm: ArmId(3),
                time_s: 1.5,
                phase: ArmPhase::Extend,
                apple: Some(AppleId(17)),
                tip_arm_m: [0.5, 0.1, -0.2],
                length_m: 0.55,
                pitch_deg: 20.0,
                rotation_deg: 300.0,
                setpoint: [0.9, 20.0, 300.0],
                motor_deg: [10.0, 0.0, 90.0],
                pressure_pa: 55_000.0,
                picks: 4,
                fault: None,
            }),
            Message::PickReport(PickReport {
                arm: ArmId(1),
                apple: AppleId(2),
                result: PickResult::Missed("grasp failed".into()),
                time_s: 9.0,
                cycle_s: 7.5,
                grasp_at_arm_m: Some([0.8, 0.0, 0.1]),
            }),
            Message::Heartbeat(Heartbeat { arm: None, seq: 7, time_s: 0.2 }),
            Message::Assignment(Assignment { arm: ArmId(0), apple: AppleId(9), apple_world_m: [3.0, 1.2, 1.7] }),
            Message::Cancel(Cancel { arm: ArmId(0), apple: AppleId(9) }),
            Message::EmergencyStop(EmergencyStop { engaged: true, reason: "operator".into() }),
            Message::Detections(Detections {
                time_s: 2.0,
                platform_x_m: 1.0,
                apples: vec![DetectedApple { apple: AppleId(5), position_platform_m: [0.1, 1.2, 2.0], diameter_m: 0.08 }],
            }),
            Message::PlatformOdometry(PlatformOdometry { time_s: 2.0, x_m: 1.0, speed_mps: 0.05, stop_left_s: 0.0 }),
        ]
    }

    #[test]
    fn every_message_round_trips() {
        for m in samples() {
            assert_eq!(decode(&encode(&m)).unwrap(), m);
        }
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        for m in samples() {
            let mut b = encode(&m);
            b.push(0);
            assert_eq!(decode(&b), Err(DecodeError::TrailingBytes { count: 1 }));
        }
    }

    #[test]
    fn unknown_versions_are_rejected() {
        let m = &samples()[0];
        let b = postcard::to_allocvec(&(WIRE_VERSION + 1, m)).unwrap();
        assert_eq!(decode(&b), Err(DecodeError::UnknownVersion { found: WIRE_VERSION + 1 }));
        assert_eq!(decode(&[]), Err(DecodeError::NoVersion));
    }

    #[test]
    fn truncations_are_errors() {
        for m in samples() {
            let b = encode(&m);
            for cut in 0..b.len() {
                assert!(decode(&b[..cut]).is_err(), "{m:?} cut at {cut} decoded");
            }
        }
    }

    proptest! {
        #[test]
        fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn bit_flips_never_panic(idx in 0usize..8, flip in 0usize..4096, bit in 0u8..8) {
            let mut b = encode(&samples()[idx]);
            let i = flip % b.len();
            b[i] ^= 1 << bit;
            let _ = decode(&b);
        }
    }
}
