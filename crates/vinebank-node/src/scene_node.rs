//! The scene as a process: the simulation's row, platform and vision,
//! publishing odometry and detections on the wall clock, and telling the
//! simulated arm drivers where the apples really are.
//!
//! It also keeps the ground truth of the run: every pick report, so a test
//! (or a person) can see that no apple was picked twice. Apples that others
//! detect (a Python vision client publishing JSON, say) become real apples
//! of the simulated row where they were reported, so they can be picked.

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{AppleId, AppleTruth, DetectedApple, Message, PickResult, PlatformOdometry, TopicFilter, TopicKind, TrueApple, encode};
use vinebank_pump::{Incoming, decode_received};
use vinebank_scene::{Orchard, Platform, Vision};
use vinebank_transport::{Received, Transport};

/// The scene's step, s.
const SCENE_PERIOD_S: f64 = 0.01;
/// How often apples still in view are announced again, s: a coordinator
/// that started (or restarted) after vision first saw them learns of them.
const REANNOUNCE_PERIOD_S: f64 = 1.0;
/// Mass given to apples that others detected, kg.
const EXTERNAL_APPLE_MASS_KG: f64 = 0.2;

/// What the scene saw, written at the end of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SceneReport {
    /// Apples on the row at the start.
    pub apples_total: usize,
    /// Apples added from others' detections.
    pub apples_external: usize,
    /// Every `Picked` report: apple -> the arms that reported it (one, always).
    pub picked_by: BTreeMap<u32, Vec<u16>>,
    /// Apples with more than one `Picked` report.
    pub double_picks: usize,
    /// Pick reports of every result.
    pub reports: usize,
    /// Messages that did not decode.
    pub malformed: u64,
    /// Platform position at the end, m.
    pub platform_x_m: f64,
    /// Whether the platform had finished the row.
    pub platform_finished: bool,
    /// Stops left early on the coordinator's order.
    pub stops_left_early: u64,
}

/// Runs the scene of `bank` (row grown from `seed`) until `stop` is set.
pub fn run_scene<T: Transport>(mut transport: T, bank: &BankConfig, seed: u64, stop: &StopFlag) -> Result<SceneReport, NodeError> {
    let orchard = Orchard::generate(&bank.orchard, seed);
    let mut vision = Vision::new(bank.vision, &orchard, seed);
    let mut platform = Platform::new(bank.platform);
    let outcomes = transport.subscribe(TopicFilter::all(TopicKind::ArmOutcome))?;
    let detections = transport.subscribe(TopicFilter::all(TopicKind::Detections))?;
    let commands = transport.subscribe(TopicFilter::all(TopicKind::PlatformCommand))?;

    let mut truth: BTreeMap<AppleId, TrueApple> = orchard
        .apples
        .iter()
        .map(|a| (a.id, TrueApple { apple: a.id, world_m: a.position_m, mass_kg: a.mass_kg, graspable: a.graspable }))
        .collect();
    let mut picked: BTreeSet<AppleId> = BTreeSet::new();
    let mut report = SceneReport { apples_total: orchard.apples.len(), ..SceneReport::default() };

    let period = Duration::from_secs_f64(SCENE_PERIOD_S);
    let start = Instant::now();
    let mut k: u64 = 0;
    let mut last = start;
    let mut next_odometry = 0.0;
    let mut next_truth = 0.0;
    let mut truth_changed = true;
    // Everything vision reported, row frame, for re-announcing.
    let mut seen: BTreeMap<AppleId, DetectedApple> = BTreeMap::new();
    let mut next_reannounce = 0.0;
    let mut rx: Vec<Received> = Vec::new();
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
            platform.step(now_i.duration_since(last).as_secs_f64());
            last = now_i;
        }
        let now_s = wall_now_s();
        let scene_s = now_i.duration_since(start).as_secs_f64();

        rx.clear();
        transport.poll(outcomes, &mut rx)?;
        for r in &rx {
            match decode_received(r) {
                Ok(Incoming::Message(Message::PickReport(p))) => {
                    report.reports += 1;
                    if p.result == PickResult::Picked {
                        let arms = report.picked_by.entry(p.apple.0).or_default();
                        arms.push(p.arm.0);
                        picked.insert(p.apple);
                        truth.remove(&p.apple);
                        truth_changed = true;
                    }
                }
                Ok(_) => {}
                Err(_) => report.malformed += 1,
            }
        }
        rx.clear();
        transport.poll(commands, &mut rx)?;
        for r in &rx {
            match decode_received(r) {
                // The drive obeys the coordinator's order to leave a stop early.
                Ok(Incoming::Message(Message::PlatformCommand(c))) => {
                    if platform.leave_stop_at(c.leave_stop_at_x_m, vinebank_msg::coordinator_to_platform::STOP_MATCH_M) {
                        report.stops_left_early += 1;
                    }
                }
                Ok(_) => {}
                Err(_) => report.malformed += 1,
            }
        }
        rx.clear();
        transport.poll(detections, &mut rx)?;
        for r in &rx {
            match decode_received(r) {
                // Our own detections come back too: known ids are skipped.
                Ok(Incoming::Message(Message::Detections(d))) => {
                    add_external(&mut truth, &picked, &d.apples, d.platform_x_m, &mut report, &mut truth_changed);
                }
                Ok(Incoming::JsonDetections(apples)) => {
                    add_external(&mut truth, &picked, &apples, platform.x_m(), &mut report, &mut truth_changed);
                }
                Ok(_) => {}
                Err(_) => report.malformed += 1,
            }
        }

        if now_s >= next_odometry {
            next_odometry = now_s + 1.0 / bank.odometry_rate_hz;
            let o = Message::PlatformOdometry(PlatformOdometry {
                time_s: now_s,
                x_m: platform.x_m(),
                speed_mps: platform.speed_mps(),
                stop_left_s: platform.stop_left_s(),
            });
            transport.publish(&o.topic(), &encode(&o))?;
        }
        let x = platform.x_m();
        if let Some(mut d) = vision.step(scene_s, x, &orchard) {
            d.time_s = now_s;
            d.apples.retain(|a| !picked.contains(&a.apple));
            for a in &d.apples {
                let p = a.position_platform_m;
                seen.insert(a.apple, DetectedApple { position_platform_m: [p[0] + x, p[1], p[2]], ..a.clone() });
            }
            if !d.apples.is_empty() {
                let m = Message::Detections(d);
                transport.publish(&m.topic(), &encode(&m))?;
            }
        }
        if now_s >= next_reannounce {
            next_reannounce = now_s + REANNOUNCE_PERIOD_S;
            let [lo, hi] = bank.vision.view_x_m;
            let apples: Vec<DetectedApple> = seen
                .values()
                .filter(|a| !picked.contains(&a.apple))
                .map(|a| {
                    let w = a.position_platform_m;
                    DetectedApple { position_platform_m: [w[0] - x, w[1], w[2]], ..a.clone() }
                })
                .filter(|a| (lo..=hi).contains(&a.position_platform_m[0]))
                .collect();
            if !apples.is_empty() {
                let m = Message::Detections(vinebank_msg::Detections { time_s: now_s, platform_x_m: x, apples });
                transport.publish(&m.topic(), &encode(&m))?;
            }
        }
        if truth_changed || now_s >= next_truth {
            next_truth = now_s + bank.deploy.apple_truth_period_s;
            truth_changed = false;
            let m = Message::AppleTruth(AppleTruth { time_s: now_s, apples: truth.values().cloned().collect() });
            transport.publish(&m.topic(), &encode(&m))?;
        }
    }
    report.double_picks = report.picked_by.values().filter(|arms| arms.len() > 1).count();
    report.platform_x_m = platform.x_m();
    report.platform_finished = platform.finished();
    Ok(report)
}

fn add_external(
    truth: &mut BTreeMap<AppleId, TrueApple>,
    picked: &BTreeSet<AppleId>,
    apples: &[DetectedApple],
    platform_x_m: f64,
    report: &mut SceneReport,
    changed: &mut bool,
) {
    for a in apples {
        if truth.contains_key(&a.apple) || picked.contains(&a.apple) || a.apple.0 < u32::try_from(report.apples_total).unwrap_or(u32::MAX) {
            continue;
        }
        let p = a.position_platform_m;
        truth.insert(
            a.apple,
            TrueApple { apple: a.apple, world_m: [p[0] + platform_x_m, p[1], p[2]], mass_kg: EXTERNAL_APPLE_MASS_KG, graspable: true },
        );
        report.apples_external += 1;
        *changed = true;
    }
}
