//! The property each decoder keeps on any input. A broken property panics:
//! libFuzzer and the tests' mutation round both report a panic as a finding.

use std::path::Path;
use vinebank_msg::{DecodeError, Topic, WIRE_VERSION, decode, decode_json_detections, encode, schema_of};

/// The wire codec: never panics; a message it accepts re-encodes to bytes
/// that decode to the same message, names its type in its schema, and
/// gains a trailing-bytes error from one more byte; an unknown version is
/// never this build's.
///
/// # Panics
/// When the codec breaks the property.
pub fn wire(data: &[u8]) {
    match decode(data) {
        Ok(m) => {
            let again = encode(&m);
            let back = decode(&again).unwrap_or_else(|e| panic!("{} re-encoded does not decode: {e:?}", m.type_name()));
            assert_eq!(encode(&back), again, "{} does not survive a second round", m.type_name());
            let schema = schema_of(data).expect("a decoded message has a schema");
            assert_eq!((schema.type_name, schema.version), (m.type_name(), WIRE_VERSION));
            let mut longer = data.to_vec();
            longer.push(0);
            assert_eq!(decode(&longer), Err(DecodeError::TrailingBytes { count: 1 }));
        }
        Err(DecodeError::UnknownVersion { found }) => assert_ne!(found, WIRE_VERSION, "this build's version called unknown"),
        Err(_) => {}
    }
}

/// JSON detections: never panics; what it accepts is finite with a
/// positive diameter (so nothing non-finite reaches the planner).
///
/// # Panics
/// When the decoder breaks the property.
pub fn json_detections(data: &[u8]) {
    if let Ok(apples) = decode_json_detections(data) {
        for a in apples {
            assert!(a.position_platform_m.iter().all(|v| v.is_finite()), "non-finite detection {a:?}");
            assert!(a.diameter_m.is_finite() && a.diameter_m > 0.0, "bad diameter {a:?}");
        }
    }
}

/// A status report as JSON: never panics; a report it accepts encodes to
/// JSON that decodes to the same report (numbers to within the JSON
/// parser's last-digit rounding) and encodes the same again.
///
/// # Panics
/// When the decoder breaks the property.
pub fn status_json<T>(data: &[u8])
where
    T: serde::Serialize + serde::de::DeserializeOwned + std::fmt::Debug,
{
    let Ok(report) = vinebank_msg::status_from_json::<T>(data) else { return };
    let once = vinebank_msg::status_to_json(&report);
    assert!(!once.is_empty(), "an accepted report does not encode: {report:?}");
    let back: T = vinebank_msg::status_from_json(&once).unwrap_or_else(|e| panic!("re-encoded report does not decode: {e:?}"));
    let twice = vinebank_msg::status_to_json(&back);
    let (a, b): (serde_json::Value, serde_json::Value) =
        (serde_json::from_slice(&once).expect("our JSON"), serde_json::from_slice(&twice).expect("our JSON"));
    assert!(same_json(&a, &b), "report changed in a round trip:\n{a}\n{b}");
}

/// Equal JSON trees, numbers equal to within a few units in the last place.
fn same_json(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => match (x.as_f64(), y.as_f64()) {
            _ if x == y => true,
            (Some(x), Some(y)) => (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs()),
            _ => false,
        },
        (V::Array(x), V::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same_json(x, y)),
        (V::Object(x), V::Object(y)) => x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w))),
        _ => a == b,
    }
}

/// The bank name the topic target parses keys of.
pub const TOPIC_BANK: &str = "demo";

/// Topic keys: never panics; a key that names one of our topics is that
/// topic's one spelling (so that an access-control rule written for
/// `arm/1` cannot be dodged by `arm/01` or `arm/+1`).
///
/// # Panics
/// When the parser breaks the property.
pub fn topic_key(data: &[u8]) {
    let Ok(key) = std::str::from_utf8(data) else { return };
    if let Some(topic) = Topic::from_key_expr(TOPIC_BANK, key) {
        assert_eq!(topic.key_expr(TOPIC_BANK), key, "{key:?} parsed as {topic:?}, which is spelt otherwise");
        assert!(topic.kind.per_arm() == topic.arm.is_some(), "{key:?}: {topic:?}");
    }
}

/// Where config inputs say they come from (errors must name it).
const CONFIG_FILE: &str = "fuzz/input.toml";

/// Config errors name the file, and a key when they are about one, every
/// part of a dotted key named (a quoted empty key as `""`: an empty key or
/// `vision.` does not name `""` or `vision.""`); `.` alone means "not at a
/// key" (a syntax error).
fn check_config_error(e: &vinebank_config::ConfigError) {
    use vinebank_config::ConfigError as E;
    let text = e.to_string();
    match e {
        E::Parse { key, reason, .. } | E::Invalid { key, reason, .. } => {
            assert!(text.starts_with(CONFIG_FILE), "error without its file: {text}");
            assert!(!key.is_empty() && !reason.is_empty(), "error without key or reason: {text}");
            assert!(key == "." || key.split('.').all(|part| !part.is_empty()), "error naming a key with an empty part: {text}");
        }
        // An `arm_config` the input names that does not exist.
        E::Read { .. } => assert!(text.contains("cannot read"), "{text}"),
    }
}

/// A bank file: never panics; an error names file, key and reason; a bank
/// it accepts builds every arm's agent and the coordinator with the
/// policy it names.
///
/// # Panics
/// When the parser breaks the property.
pub fn bank_config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match vinebank_config::BankConfig::from_toml_str(text, Path::new(CONFIG_FILE)) {
        Err(e) => check_config_error(&e),
        Ok(bank) => {
            assert!(!bank.arms.is_empty(), "a bank without arms was accepted");
            for arm in &bank.arms {
                let _agent = vinebank_agent::Agent::new(vinebank_agent::AgentParams::for_bank_arm(&bank, arm));
            }
            let coordinator = vinebank_coordinator::Coordinator::for_bank(&bank).expect("a checked bank names a known policy");
            let status = coordinator.status_report(0.0);
            assert_eq!(status.arms.len(), bank.arms.len(), "the coordinator lost arms");
        }
    }
}

/// An arm file: never panics; an error names file, key and reason; an arm
/// it accepts gives controller and sequencer parameters.
///
/// # Panics
/// When the parser breaks the property.
pub fn arm_config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match vinebank_config::ArmConfig::from_toml_str(text, Path::new(CONFIG_FILE)) {
        Err(e) => check_config_error(&e),
        Ok(arm) => {
            let _ = vinebank_control::ArmControllerParams::from_arm_config(&arm);
            let _ = vinebank_control::SequencerParams::from_arm_config(&arm);
        }
    }
}
