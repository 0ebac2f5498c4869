//! The one codec: `[version: u16 varint][Message: postcard]`, nothing after.
//!
//! Also the two JSON forms that face people and Python tools: detections
//! published as JSON (a list of `{"id", "x", "y", "z"}` in the platform
//! frame, metres) and the status reports answered to queries.

use crate::Message;
use crate::ids::AppleId;
use crate::scene_to_coordinator::DetectedApple;
use crate::topic::{Topic, TopicKind};
use serde::Serialize;
use std::sync::Arc;

/// The wire version this build speaks.
/// Version 2: `PickReport` carries phase durations, grasp attempts and the pick's bound.
/// Version 3: `PlatformCommand` says where to stop next.
/// Version 4: heartbeats carry epoch, start count and the stop latch;
/// assignments the coordinator's epoch; stops the time they were issued.
/// Version 5: `PlatformCommand` orders Leave, Stay (a lease) or Speed (a cap).
/// Version 6: a stop names its press (`StopId`) and only engages; a release
/// is its own message (`StopRelease`, signed by an operator); latches carry
/// the stops in force and the operators' releases.
/// Version 7: assignments carry a sequence number within the epoch, and
/// cancellations the coordinator's epoch.
pub const WIRE_VERSION: u16 = 8;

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
    #[error("malformed message")]
    Malformed(#[source] postcard::Error),
    /// A valid message on a topic that is not its own (a release on the
    /// engage key, one arm's assignment on another arm's key).
    #[error("malformed message: a {type_name} message on the {topic:?} topic of another")]
    WrongTopic {
        /// The message's type.
        type_name: &'static str,
        /// Where it came.
        topic: Topic,
    },
    /// JSON that does not parse into what the key expects.
    #[error("bad JSON")]
    Json(#[source] JsonError),
    /// A JSON tip sample with a value that is not finite.
    #[error("bad JSON: tip sample: time_s, x, y and z must be finite")]
    NonFiniteTip,
    /// A JSON detection with a coordinate that is not finite, or a diameter
    /// that is not finite and positive.
    #[error("bad JSON: apple {apple}: coordinates and diameter must be finite (diameter > 0)")]
    BadDetection {
        /// The apple as the detection numbers it.
        apple: AppleId,
    },
    /// A JSON tip sample on a key that names no arm.
    #[error("bad JSON: a tip sample on no arm's key")]
    TipOnNoArm,
    /// JSON on a key that takes postcard only.
    #[error("bad JSON: JSON is accepted on detections and tip samples only, not on {kind:?}")]
    JsonNotAccepted {
        /// The key's kind.
        kind: TopicKind,
    },
    /// A valid message followed by extra bytes.
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// How many.
        count: usize,
    },
}

/// A JSON reader's error, shared so that [`DecodeError`] stays `Clone`, and
/// compared by its text so that it stays `PartialEq`.
#[derive(Debug, Clone)]
pub struct JsonError(Arc<serde_json::Error>);

impl JsonError {
    /// The reader's own error.
    #[must_use]
    pub fn get(&self) -> &serde_json::Error {
        &self.0
    }
}

impl From<serde_json::Error> for JsonError {
    fn from(e: serde_json::Error) -> Self {
        Self(Arc::new(e))
    }
}

impl PartialEq for JsonError {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0) || self.0.to_string() == other.0.to_string()
    }
}

impl Eq for JsonError {}

impl std::fmt::Display for JsonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Display::fmt(&self.0, f)
    }
}

impl std::error::Error for JsonError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

/// A JSON reader's error as a [`DecodeError`].
fn json(e: serde_json::Error) -> DecodeError {
    DecodeError::Json(e.into())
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
    let (msg, rest): (Message, &[u8]) = postcard::take_from_bytes(rest).map_err(DecodeError::Malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    Ok(msg)
}

/// The names of the message variants, in wire (discriminant) order.
const TYPE_NAMES: [&str; 12] = [
    "ArmStatus",
    "PickReport",
    "Heartbeat",
    "Assignment",
    "Cancel",
    "EmergencyStop",
    "Detections",
    "PlatformOdometry",
    "AppleTruth",
    "PlatformCommand",
    "TipSample",
    "StopRelease",
];

/// What an encoded message says it is: its type and wire version. Shown as
/// `<Type>/v<version>` (for example `ArmStatus/v1`); transports tag payloads with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Schema {
    /// The message type (`ArmStatus`, `PickReport`, ...).
    pub type_name: &'static str,
    /// The wire version.
    pub version: u16,
}

impl std::fmt::Display for Schema {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/v{}", self.type_name, self.version)
    }
}

/// Reads the schema from an encoded message's first bytes, without decoding
/// the rest. `None` if the bytes do not start like a message.
#[must_use]
pub fn schema_of(bytes: &[u8]) -> Option<Schema> {
    let (version, rest): (u16, &[u8]) = postcard::take_from_bytes(bytes).ok()?;
    let (variant, _): (u32, &[u8]) = postcard::take_from_bytes(rest).ok()?;
    let type_name = TYPE_NAMES.get(usize::try_from(variant).ok()?)?;
    Some(Schema { type_name, version })
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonTip {
    time_s: f64,
    x: f64,
    y: f64,
    z: f64,
}

/// Decodes a tracker's tip sample published as JSON on arm `arm`'s tip
/// key: `{"time_s": 12.5, "x": 0.61, "y": 0.02, "z": -0.05}` (arm frame,
/// metres; the tracker's clock, s since the Unix epoch). Non-finite or
/// missing values, unknown keys and anything after the object are errors.
pub fn decode_json_tip(bytes: &[u8], arm: crate::ArmId) -> Result<crate::TipSample, DecodeError> {
    let t: JsonTip = serde_json::from_slice(bytes).map_err(json)?;
    if ![t.time_s, t.x, t.y, t.z].iter().all(|v| v.is_finite()) {
        return Err(DecodeError::NonFiniteTip);
    }
    Ok(crate::TipSample { arm, time_s: t.time_s, tip_arm_m: [t.x, t.y, t.z] })
}

/// Diameter assumed for a JSON detection that gives none, m.
pub const JSON_DEFAULT_DIAMETER_M: f64 = 0.08;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonApple {
    id: u32,
    x: f64,
    y: f64,
    z: f64,
    #[serde(default)]
    diameter: Option<f64>,
}

/// Decodes detections published as JSON: a list of
/// `{"id": 7, "x": 0.2, "y": 1.2, "z": 1.6}` (platform frame, metres; an
/// optional `"diameter"`, m). Non-finite or missing coordinates, unknown
/// keys and anything after the list are errors.
pub fn decode_json_detections(bytes: &[u8]) -> Result<Vec<DetectedApple>, DecodeError> {
    let list: Vec<JsonApple> = serde_json::from_slice(bytes).map_err(json)?;
    list.into_iter()
        .map(|a| {
            let d = a.diameter.unwrap_or(JSON_DEFAULT_DIAMETER_M);
            if ![a.x, a.y, a.z, d].iter().all(|v| v.is_finite()) || d <= 0.0 {
                return Err(DecodeError::BadDetection { apple: AppleId(a.id) });
            }
            Ok(DetectedApple { apple: AppleId(a.id), position_platform_m: [a.x, a.y, a.z], diameter_m: d })
        })
        .collect()
}

/// Encodes a status report (or any reply meant for people) as JSON.
#[must_use]
pub fn status_to_json<T: Serialize>(report: &T) -> Vec<u8> {
    // Our status types hold no maps with non-string keys: this cannot fail.
    serde_json::to_vec(report).unwrap_or_default()
}

/// Decodes a status report from its JSON (what `status_to_json` made):
/// tools reading `.../status` answers. Trailing data is an error.
pub fn status_from_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    serde_json::from_slice(bytes).map_err(json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::*;
    use proptest::prelude::*;

    #[test]
    fn status_reports_round_trip_through_json_and_reject_junk() {
        let c = vinebank_status_sample();
        let back: CoordinatorStatusReport = status_from_json(&status_to_json(&c)).unwrap();
        assert_eq!(back, c);
        let mut junk = status_to_json(&c);
        junk.extend_from_slice(b" {}");
        assert!(status_from_json::<CoordinatorStatusReport>(&junk).is_err());
        assert!(status_from_json::<CoordinatorStatusReport>(b"[1,2]").is_err());
    }

    fn vinebank_status_sample() -> CoordinatorStatusReport {
        CoordinatorStatusReport {
            time_s: 1.0,
            apples_by_state: std::collections::BTreeMap::from([(AppleStateKind::Picked, 1)]),
            arms: vec![],
            arm_events: vec![],
            apples: vec![AppleEntry {
                apple: AppleId(3),
                state: AppleStateKind::Picked,
                arm: Some(ArmId(1)),
                reason: None,
                world_m: [1.0, 1.2, 1.5],
                diameter_m: Some(0.08),
            }],
            finished: false,
            platform_x_m: 0.5,
            malformed_messages: 0,
            replans: 2,
            adopted: 0,
            replan_p50_us: 10.0,
            replan_max_us: 20.0,
            replan_last_us: 12.0,
            policy: "lookahead".into(),
            phase_means_s: std::collections::BTreeMap::from([("aim".to_owned(), 0.4)]),
            mean_cycle_bound_ratio: 1.3,
            apples_pending: 0,
            stop: Some(crate::StopLatch::of(crate::StopId(35))),
            epoch_us: 1_700_000_000_000_000,
            starts: 2,
            wire_version: WIRE_VERSION,
            foreign_versions: std::collections::BTreeMap::from([(2, 5)]),
            reclaimed: 1,
            lost_assignments: 0,
            motion: Some("no odometry for 1.5 s: the platform's motion is not planned".into()),
            detections_refused: 1,
            apples_refused: 2,
            apples_unlisted: 3,
        }
    }

    fn samples() -> Vec<Message> {
        crate::samples::one_of_each()
    }

    #[test]
    fn every_message_round_trips() {
        for m in samples() {
            assert_eq!(decode(&encode(&m)).unwrap(), m);
        }
    }

    #[test]
    fn schema_names_type_and_version() {
        for m in samples() {
            let schema = schema_of(&encode(&m)).expect("a schema");
            assert_eq!(schema.to_string(), format!("{}/v{WIRE_VERSION}", m.type_name()));
        }
        assert_eq!(schema_of(&[]), None);
        assert_eq!(schema_of(&[1, 99]), None, "no such variant");
    }

    #[test]
    fn json_detections_decode_with_and_without_diameter() {
        let got =
            decode_json_detections(br#"[{"id": 7, "x": 0.5, "y": 1.2, "z": 1.6}, {"id": 8, "x": 0, "y": 1, "z": 2, "diameter": 0.07}]"#)
                .expect("valid");
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].apple, AppleId(7));
        assert_eq!(got[0].position_platform_m, [0.5, 1.2, 1.6]);
        assert_eq!(got[0].diameter_m, JSON_DEFAULT_DIAMETER_M);
        assert_eq!(got[1].diameter_m, 0.07);
        assert_eq!(decode_json_detections(b"[]"), Ok(Vec::new()));
    }

    #[test]
    fn bad_json_detections_are_errors() {
        for bad in [
            &b"{}"[..],
            b"[{\"id\": 1, \"x\": 0, \"y\": 1}]",
            b"[{\"id\": 1, \"x\": 0, \"y\": 1, \"z\": 1, \"colour\": \"red\"}]",
            b"[{\"id\": -1, \"x\": 0, \"y\": 1, \"z\": 1}]",
            b"[{\"id\": 1, \"x\": 0, \"y\": 1, \"z\": 1, \"diameter\": 0}]",
            b"[] []",
            b"\xff",
        ] {
            assert!(
                matches!(decode_json_detections(bad), Err(DecodeError::Json(_) | DecodeError::BadDetection { .. })),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    #[test]
    fn decode_errors_say_their_own_part_and_keep_the_cause_as_source() {
        use std::error::Error as _;
        let bad_apple = decode_json_detections(br#"[{"id": 4, "x": 0, "y": 1, "z": 1, "diameter": 0}]"#).unwrap_err();
        assert_eq!(bad_apple.to_string(), "bad JSON: apple 4: coordinates and diameter must be finite (diameter > 0)");
        let not_a_list = decode_json_detections(b"{}").unwrap_err();
        assert_eq!(not_a_list.to_string(), "bad JSON");
        assert!(not_a_list.source().is_some_and(|c| !c.to_string().is_empty()), "{not_a_list:?}");
        assert_eq!(not_a_list, not_a_list.clone());
        let tip = decode_json_tip(br#"{"time_s": 1, "x": 1e999, "y": 0, "z": 0}"#, ArmId(1)).unwrap_err();
        assert!(matches!(tip, DecodeError::Json(_) | DecodeError::NonFiniteTip), "{tip:?}");
        let cut = decode(&encode(&samples()[0])[..2]).unwrap_err();
        assert!(matches!(cut, DecodeError::Malformed(_)) && cut.source().is_some(), "{cut:?}");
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
        fn bit_flips_never_panic(idx in 0usize..10, flip in 0usize..4096, bit in 0u8..8) {
            let mut b = encode(&samples()[idx]);
            let i = flip % b.len();
            b[i] ^= 1 << bit;
            let _ = decode(&b);
        }
    }
}
