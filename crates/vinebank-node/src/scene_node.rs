//! The scene as a process: the simulation's scene core
//! ([`vinebank_sim::Scene`], the one the one-process world runs) on the
//! wall clock, publishing odometry, detections and the simulated drivers'
//! ground truth, and keeping the record of every pick report, so a test (or
//! a person) can see that no apple was picked twice.

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_pump::{Incoming, ScenePump, publish_all};
use vinebank_sim::Scene;
use vinebank_transport::Transport;

use crate::tuning::SCENE_PERIOD_S;
pub use vinebank_sim::SceneReport;

/// Runs the scene of `bank` (row grown from `seed`) until `stop` is set.
pub fn run_scene<T: Transport>(mut transport: T, bank: &BankConfig, seed: u64, stop: &StopFlag) -> Result<SceneReport, NodeError> {
    let mut scene = Scene::for_bank(bank, seed);
    let mut pump = ScenePump::open(&mut transport)?;
    let period = Duration::from_secs_f64(SCENE_PERIOD_S);
    let start = Instant::now();
    let mut k: u64 = 0;
    let mut last = start;
    while !stop.is_set() {
        k += 1;
        let deadline = start + period.mul_f64(k as f64);
        // Sleep until the next step, waking early for pick reports.
        let left = deadline.saturating_duration_since(Instant::now());
        transport.wait(left)?;
        let now_i = Instant::now();
        if now_i < deadline {
            k -= 1; // woken by traffic: this step is not due yet
        } else {
            scene.drive(now_i.duration_since(last).as_secs_f64());
            last = now_i;
        }
        pump.intake(&mut transport, &mut |arrival| match arrival {
            Ok(Incoming::Message(m)) => scene.handle(&m),
            Ok(Incoming::JsonDetections(apples)) => scene.handle_json_detections(&apples),
            Err(_) => scene.note_malformed(),
        })?;
        scene.step(wall_now_s(), now_i.duration_since(start).as_secs_f64());
        publish_all(&mut transport, scene.drain_outbox())?;
    }
    Ok(scene.report())
}
