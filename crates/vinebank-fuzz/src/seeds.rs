//! Valid inputs for each target, made by the code that makes them in a
//! running bank: the fuzzers start from these and mutate.

use crate::Target;
use vinebank_msg::{ArmId, LoopTiming, Topic, TopicKind, encode, status_to_json};

/// The seeds of `target`.
#[must_use]
pub fn seeds(target: Target) -> Vec<Vec<u8>> {
    match target {
        Target::Wire => vinebank_msg::samples::one_of_each().iter().map(encode).collect(),
        Target::JsonDetections => [
            &br#"[{"id": 7, "x": 0.5, "y": 1.2, "z": 1.6}]"#[..],
            br#"[{"id": 8, "x": 0, "y": 1, "z": 2, "diameter": 0.07}, {"id": 9, "x": -0.25, "y": 1.5e0, "z": 2.1}]"#,
            b"[]",
        ]
        .iter()
        .map(|s| s.to_vec())
        .collect(),
        Target::CoordinatorStatus => {
            let bank = vinebank_config::BankConfig::embedded_default();
            let mut c = vinebank_coordinator::Coordinator::for_bank(&bank).expect("the embedded bank's policy");
            let fresh = status_to_json(&c.status_report(0.0));
            for m in vinebank_msg::samples::one_of_each() {
                c.handle(1.0, &m);
            }
            c.tick(1.0);
            vec![fresh, status_to_json(&c.status_report(1.0))]
        }
        Target::ArmStatus => {
            let bank = vinebank_config::BankConfig::embedded_default();
            bank.arms
                .iter()
                .take(2)
                .map(|a| {
                    let agent = vinebank_agent::Agent::new(vinebank_agent::AgentParams::for_bank_arm(&bank, a));
                    status_to_json(&agent.status_report(0.5, LoopTiming::default()))
                })
                .collect()
        }
        Target::TopicKey => TopicKind::ALL
            .iter()
            .map(|&k| if k.per_arm() { Topic::arm(k, ArmId(3)) } else { Topic::bank(k) })
            .map(|t| t.key_expr(crate::properties::TOPIC_BANK).into_bytes())
            .collect(),
        Target::BankConfig => [vinebank_config::EMBEDDED_BANK_TOML, include_str!("../../../config/bank-8.toml")]
            .iter()
            .map(|s| s.as_bytes().to_vec())
            .collect(),
        Target::ArmConfig => vec![vinebank_config::EMBEDDED_ARM_TOML.as_bytes().to_vec()],
    }
}
