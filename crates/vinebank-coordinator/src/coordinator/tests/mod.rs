//! The coordinator's unit tests, by the job they pin, and the fixture
//! they share: a coordinator over arms on a line, detections, reports.

use super::*;
use crate::policy::GreedySoonest;
use crate::reach::{ArmReach, windows_for_all};
use crate::tuning::OFFSET_SAMPLES;
use crate::tuning::{STAY_LEASE_S, STAY_RESEND_S, STAY_STALL_S, STOP_INSIDE_WINDOW_M};
use nalgebra::Vector3;
use vinebank_msg::{
    AppleStateKind, ArmPhase, ArmStatus, Assignment, Cancel, Heartbeat, PickResult, PlatformCommand, PlatformOdometry, PlatformOrder,
    StopLatch, samples,
};

mod book;
mod intake;
mod links;
mod motion_watch;
mod platform;
mod speed;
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
        interference_gap_m: None,
        epoch_us: 7,
        starts: 1,
        stop_learn_s: 0.0,
        max_clock_offset_s: 0.05,
        arm_silence_s: 1.5,
        arm_watchdog_s: 2.5,
        // (The tests send odometry when it matters; motion_watch's own set a limit.)
        odometry_lost_s: f64::INFINITY,
        operators: samples::operator_keys(),
        intake: crate::IntakeLimits::default(),
    };
    let mut c = Coordinator::new(params, Box::new(GreedySoonest));
    for &(id, _) in arms {
        c.arm_alive(0.0, ArmId(id), true);
    }
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, 60.0)));
    c
}

pub(super) fn detect(c: &mut Coordinator, id: u32, p: [f64; 3]) {
    c.handle(0.0, &Message::Detections(samples::detections(0.0, 0.0, [samples::detected(id, p)])));
    c.take_in_detections(usize::MAX);
}

pub(super) fn assignments(c: &mut Coordinator) -> Vec<Assignment> {
    c.drain_outbox().filter_map(|m| if let Message::Assignment(a) = m { Some(a) } else { None }).collect()
}

pub(super) fn report(arm: u16, apple: u32, result: PickResult) -> Message {
    Message::PickReport(samples::pick_report(arm, apple, result))
}

pub(super) fn working_on(arm: u16, apple: Option<u32>) -> Message {
    let phase = if apple.is_some() { ArmPhase::Extend } else { ArmPhase::Idle };
    Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 1.0, phase, apple.map(AppleId)))
}

pub(super) fn arm_beat(arm: u16, time_s: f64, stop: Option<StopLatch>) -> Message {
    Message::Heartbeat(Heartbeat { starts: 2, stop, ..samples::arm_heartbeat(arm, time_s, 3) })
}

/// Press `id` of the emergency stop.
pub(super) fn press(id: u64) -> Message {
    Message::EmergencyStop(samples::press(id))
}

/// The test operator's signed release of `lifts`.
pub(super) fn release(lifts: &[u64], nonce: u64) -> Message {
    Message::StopRelease(samples::release(lifts, nonce))
}

/// The latch of the stops `ids` in force, nothing released.
pub(super) fn in_force(ids: &[u64]) -> StopLatch {
    StopLatch { in_force: ids.iter().map(|&i| vinebank_msg::StopId(i)).collect(), releases: Vec::new() }
}

pub(super) fn beats(c: &mut Coordinator) -> Vec<Heartbeat> {
    c.drain_outbox().filter_map(|m| if let Message::Heartbeat(h) = m { Some(h) } else { None }).collect()
}

pub(super) fn beat_of(arm: u16, time_s: f64, epoch: u64) -> Message {
    Message::Heartbeat(samples::arm_heartbeat(arm, time_s, epoch))
}

pub(super) fn state_of(arm: u16, phase: ArmPhase, apple: Option<u32>) -> Message {
    Message::ArmStatus(vinebank_msg::ArmStatus::synthetic(ArmId(arm), 0.0, phase, apple.map(AppleId)))
}
