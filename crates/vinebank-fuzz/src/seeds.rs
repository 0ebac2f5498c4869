//! Valid inputs for each target, made by the code that makes them in a
//! running bank: the fuzzers start from these and mutate.

use crate::Target;
use vinebank_msg::{
    AppleId, AppleTruth, ArmId, ArmPhase, ArmStatus, Assignment, Cancel, DetectedApple, Detections, EmergencyStop, Heartbeat, LoopTiming,
    Message, PickReport, PickResult, PlatformCommand, PlatformOdometry, StopLatch, Topic, TopicKind, TrueApple, encode, status_to_json,
};

/// The seeds of `target`.
#[must_use]
pub fn seeds(target: Target) -> Vec<Vec<u8>> {
    match target {
        Target::Wire => messages().iter().map(encode).collect(),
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
            for m in messages() {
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

/// One message of every type, with every optional part present.
#[must_use]
pub fn messages() -> Vec<Message> {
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
            fault: Some("limit: pressure".into()),
        }),
        Message::PickReport(PickReport {
            arm: ArmId(1),
            apple: AppleId(2),
            result: PickResult::Missed("grasp failed".into()),
            time_s: 9.0,
            cycle_s: 7.5,
            grasp_at_arm_m: Some([0.8, 0.0, 0.1]),
            phases_s: [0.5, 2.0, 1.0, 0.0, 0.0, 4.0],
            grasp_attempts: 2,
            bound_s: 4.2,
        }),
        Message::Heartbeat(Heartbeat {
            arm: Some(ArmId(2)),
            seq: 7,
            time_s: 0.2,
            epoch: 12,
            starts: 2,
            stop: Some(StopLatch { engaged: true, issued_s: 0.1 }),
        }),
        Message::Assignment(Assignment {
            arm: ArmId(0),
            apple: AppleId(9),
            apple_world_m: [3.0, 1.2, 1.7],
            epoch: 12,
            stop: StopLatch::NEVER,
        }),
        Message::Cancel(Cancel { arm: ArmId(0), apple: AppleId(9) }),
        Message::EmergencyStop(EmergencyStop { engaged: true, reason: "operator".into(), issued_s: 1.5 }),
        Message::Detections(Detections {
            time_s: 2.0,
            platform_x_m: 1.0,
            apples: vec![DetectedApple { apple: AppleId(5), position_platform_m: [0.1, 1.2, 2.0], diameter_m: 0.08 }],
        }),
        Message::PlatformOdometry(PlatformOdometry { time_s: 2.0, x_m: 1.0, speed_mps: 0.05, stop_left_s: 0.0 }),
        Message::AppleTruth(AppleTruth {
            time_s: 3.0,
            apples: vec![TrueApple { apple: AppleId(9), world_m: [4.0, 1.3, 2.2], mass_kg: 0.2, graspable: true }],
        }),
        Message::PlatformCommand(PlatformCommand { time_s: 4.0, leave_stop_at_x_m: 2.25, stop_next_at_x_m: Some(2.5) }),
    ]
}
