//! The coordinator's unit tests, by the job they pin, and the fixture
//! they share: a coordinator over arms on a line, detections, reports.

use super::links::OFFSET_SAMPLES;
use super::platform::STOP_INSIDE_WINDOW_M;
use super::*;
use crate::policy::GreedySoonest;
use crate::reach::{ArmReach, windows_for_all};
use nalgebra::Vector3;
use vinebank_msg::{
    ArmPhase, ArmStatus, Assignment, Cancel, DetectedApple, Detections, Heartbeat, PickReport, PickResult, PlatformCommand,
    PlatformOdometry,
};

mod book;
mod links;
mod platform;
mod stop;

pub(super) fn reach(id: u16, x: f64) -> ArmReach {
    crate::reach::tests::reach(id, x, 1.5)
}

pub(super) fn coordinator(arms: &[(u16, f64)]) -> Coordinator {
    let params = CoordinatorParams {
        arms: arms.iter().map(|&(id, x)| reach(id, x)).collect(),
        cycle_estimate_s: 7.0,
        min_window_left_m: 0.05,
        cruise_speed_mps: 0.25,
        max_failures: 2,
        heartbeat_period_s: 0.5,
        replan_distance_m: 0.01,
        stop_spacing_m: Some(0.45),
        interference_clearance_m: None,
        epoch_us: 7,
        starts: 1,
        stop_learn_s: 0.0,
        max_clock_offset_s: 0.05,
        arm_silence_s: 1.5,
        arm_watchdog_s: 2.5,
    };
    let mut c = Coordinator::new(params, Box::new(GreedySoonest));
    for &(id, _) in arms {
        c.arm_alive(0.0, ArmId(id), true);
    }
    c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.0, stop_left_s: 60.0 }));
    c
}

pub(super) fn detect(c: &mut Coordinator, id: u32, p: [f64; 3]) {
    let d = Detections {
        time_s: 0.0,
        platform_x_m: 0.0,
        apples: vec![DetectedApple { apple: AppleId(id), position_platform_m: p, diameter_m: 0.08 }],
    };
    c.handle(0.0, &Message::Detections(d));
    c.take_in_detections(usize::MAX);
}

pub(super) fn assignments(c: &mut Coordinator) -> Vec<Assignment> {
    c.drain_outbox().filter_map(|m| if let Message::Assignment(a) = m { Some(a) } else { None }).collect()
}

pub(super) fn report(arm: u16, apple: u32, result: PickResult) -> Message {
    Message::PickReport(PickReport {
        arm: ArmId(arm),
        apple: AppleId(apple),
        result,
        time_s: 1.0,
        cycle_s: 8.0,
        grasp_at_arm_m: None,
        phases_s: [0.0; 6],
        grasp_attempts: 1,
        bound_s: 0.0,
    })
}

pub(super) fn working_on(arm: u16, apple: Option<u32>) -> Message {
    let phase = if apple.is_some() { ArmPhase::Extend } else { ArmPhase::Idle };
    Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 1.0, phase, apple.map(AppleId)))
}

pub(super) fn arm_beat(arm: u16, time_s: f64, stop: Option<StopLatch>) -> Message {
    Message::Heartbeat(Heartbeat { arm: Some(ArmId(arm)), seq: 1, time_s, epoch: 3, starts: 2, stop })
}

pub(super) fn stop_message(engaged: bool, issued_s: f64) -> Message {
    Message::EmergencyStop(vinebank_msg::EmergencyStop { engaged, reason: "test".into(), issued_s })
}

pub(super) fn beats(c: &mut Coordinator) -> Vec<Heartbeat> {
    c.drain_outbox().filter_map(|m| if let Message::Heartbeat(h) = m { Some(h) } else { None }).collect()
}

pub(super) fn beat_of(arm: u16, time_s: f64, epoch: u64) -> Message {
    Message::Heartbeat(Heartbeat { arm: Some(ArmId(arm)), seq: 1, time_s, epoch, starts: 1, stop: Some(StopLatch::NEVER) })
}

pub(super) fn state_of(arm: u16, phase: ArmPhase, apple: Option<u32>) -> Message {
    Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 0.0, phase, apple.map(AppleId)))
}
