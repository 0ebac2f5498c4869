//! One message of every type, as the tests and the fuzzers' seeds use them.

use crate::{
    AppleId, AppleTruth, ArmId, ArmPhase, ArmStatus, Assignment, Cancel, DetectedApple, Detections, EmergencyStop, Heartbeat, Message,
    PickReport, PickResult, PlatformCommand, PlatformOdometry, StopLatch, TipSample, TrueApple,
};

/// One message of every type, with every optional part present.
#[must_use]
pub fn one_of_each() -> Vec<Message> {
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
        Message::TipSample(TipSample { arm: ArmId(1), time_s: 12.5, tip_arm_m: [0.61, 0.02, -0.05] }),
    ]
}
