//! One message of every type, as the tests and the fuzzers' seeds use them,
//! and builders of the plain messages tests make (the parts a test does not
//! care about filled in; change one with `Struct { field, ..samples::x(..) }`).

use crate::{
    AppleId, AppleTruth, ArmId, ArmPhase, ArmStatus, Assignment, Cancel, DetectedApple, Detections, EmergencyStop, Heartbeat, Message,
    OperatorKeys, OperatorSecret, PickReport, PickResult, PlatformCommand, PlatformOdometry, PlatformOrder, StopId, StopLatch, StopRelease,
    TipSample, TrueApple,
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
            stop: Some(StopLatch { in_force: vec![StopId(3)], releases: vec![release(&[1, 2], 5)] }),
            assignments_sent: 0,
        }),
        Message::Assignment(Assignment {
            arm: ArmId(0),
            apple: AppleId(9),
            apple_world_m: [3.0, 1.2, 1.7],
            epoch: 12,
            seq: 40,
            stop: StopLatch::NEVER,
        }),
        Message::Cancel(Cancel { arm: ArmId(0), apple: AppleId(9), epoch: 12 }),
        Message::EmergencyStop(EmergencyStop { id: StopId(0x5eed), reason: "operator".into(), issued_s: 1.5 }),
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
        Message::PlatformCommand(PlatformCommand {
            time_s: 4.0,
            order: PlatformOrder::Leave { stop_x_m: 2.25, stop_next_at_x_m: Some(2.5) },
        }),
        Message::TipSample(TipSample { arm: ArmId(1), time_s: 12.5, tip_arm_m: [0.61, 0.02, -0.05] }),
        Message::StopRelease(release(&[0x5eed], 77)),
    ]
}

/// An apple seen at `position_platform_m` (platform frame, m), 8 cm across.
#[must_use]
pub fn detected(apple: u32, position_platform_m: [f64; 3]) -> DetectedApple {
    DetectedApple { apple: AppleId(apple), position_platform_m, diameter_m: 0.08 }
}

/// A batch of detections taken at `time_s` with the platform at `platform_x_m`.
#[must_use]
pub fn detections(time_s: f64, platform_x_m: f64, apples: impl IntoIterator<Item = DetectedApple>) -> Detections {
    Detections { time_s, platform_x_m, apples: apples.into_iter().collect() }
}

/// The platform standing at `x_m`, driving on in `stop_left_s` (infinite: never).
#[must_use]
pub fn odometry(time_s: f64, x_m: f64, stop_left_s: f64) -> PlatformOdometry {
    PlatformOdometry { time_s, x_m, speed_mps: 0.0, stop_left_s }
}

/// Arm `arm`, pick apple `apple` at `apple_world_m` (row frame, m): from a
/// coordinator of epoch 1 that knows no stop.
#[must_use]
pub fn assignment(arm: u16, apple: u32, apple_world_m: [f64; 3]) -> Assignment {
    Assignment { arm: ArmId(arm), apple: AppleId(apple), apple_world_m, epoch: 1, seq: u64::from(apple), stop: StopLatch::NEVER }
}

/// Arm `arm`'s pick of apple `apple` ended with `result` at 1 s, an 8 s
/// cycle with no phase times, one grasp attempt and no bound.
#[must_use]
pub fn pick_report(arm: u16, apple: u32, result: PickResult) -> PickReport {
    PickReport {
        arm: ArmId(arm),
        apple: AppleId(apple),
        result,
        time_s: 1.0,
        cycle_s: 8.0,
        grasp_at_arm_m: None,
        phases_s: [0.0; 6],
        grasp_attempts: 1,
        bound_s: 0.0,
    }
}

/// Arm `arm`'s first heartbeat of its first start, at `time_s` in `epoch`,
/// knowing that no stop was ever issued.
#[must_use]
pub fn arm_heartbeat(arm: u16, time_s: f64, epoch: u64) -> Heartbeat {
    Heartbeat { arm: Some(ArmId(arm)), ..coordinator_heartbeat(time_s, epoch) }
}

/// The coordinator's first heartbeat of its first start, at `time_s` in
/// `epoch`, knowing that no stop was ever issued.
#[must_use]
pub fn coordinator_heartbeat(time_s: f64, epoch: u64) -> Heartbeat {
    Heartbeat { arm: None, seq: 1, time_s, epoch, starts: 1, stop: Some(StopLatch::NEVER), assignments_sent: 0 }
}

/// The bank name the test operator's key signs for.
pub const TEST_BANK: &str = "test";
/// The test operator's name.
pub const TEST_OPERATOR: &str = "test-operator";

/// The test operator's signing key (a fixed seed: tests only).
#[must_use]
pub fn operator_secret() -> OperatorSecret {
    OperatorSecret::from_seed([0x42; 32])
}

/// The keys of bank [`TEST_BANK`]: the test operator only.
#[must_use]
pub fn operator_keys() -> OperatorKeys {
    let public = operator_secret().public_hex();
    OperatorKeys::new(TEST_BANK, [(TEST_OPERATOR, public.as_str())]).unwrap_or_default()
}

/// Press `id` of an emergency stop, for the reason `test`.
#[must_use]
pub fn press(id: u64) -> EmergencyStop {
    EmergencyStop { id: StopId(id), reason: "test".into(), issued_s: 1.0 }
}

/// The test operator's release of the stops `lifts` on bank [`TEST_BANK`],
/// with nonce `nonce`.
#[must_use]
pub fn release(lifts: &[u64], nonce: u64) -> StopRelease {
    StopRelease::sign(TEST_BANK, lifts.iter().map(|&i| StopId(i)).collect(), nonce, 1.0, TEST_OPERATOR, &operator_secret())
}
