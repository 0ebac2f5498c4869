//! The scene as one participant: the row as it really is, the platform
//! driving along it and the vision system looking at it, plus the ground
//! truth that simulated arm drivers need to make a grasp succeed only at a
//! real apple.
//!
//! One core for the one-process simulation's world and for `vinebank
//! scene`: both feed it what arrived (pick reports, the coordinator's
//! platform orders, detections from others) and publish what it queues
//! (odometry, detections, re-announcements, the ground truth). Sans-IO:
//! time comes in as arguments. It also keeps a record of every pick report,
//! so that the scene (a process beside the bank) can see that no apple was
//! picked twice. Apples that others detect (a Python vision client
//! publishing JSON, say) become real apples of the simulated row where they
//! were reported, so they can be picked.

use crate::tuning::{EXTERNAL_APPLE_MASS_KG, REANNOUNCE_PERIOD_S};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use vinebank_config::BankConfig;
use vinebank_msg::{
    AppleId, AppleTruth, DetectedApple, Detections, Message, OperatorKeys, PickResult, PlatformOdometry, PlatformOrder, StopBook,
    StopHeard, TrueApple,
};
use vinebank_scene::{Orchard, Platform, Vision};

/// What the scene saw, written at the end of a run (`vinebank scene
/// --report FILE`, JSON; it reads back as this type).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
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
    /// Stay orders obeyed (each one a lease renewed at a stop).
    #[serde(default)]
    pub stays: u64,
    /// Speed orders obeyed (each one a capped speed's lease).
    #[serde(default)]
    pub speed_orders: u64,
    /// Leave orders refused because an emergency stop was in force.
    #[serde(default)]
    pub leaves_refused_under_stop: u64,
    /// Stop commands refused (a release no operator signed, ...).
    #[serde(default)]
    pub stop_commands_ignored: u64,
}

/// The scene's core: row, platform, vision and the record of picks.
#[derive(Debug, Clone)]
pub struct Scene {
    orchard: Orchard,
    vision: Vision,
    platform: Platform,
    odometry_period_s: f64,
    truth_period_s: f64,
    view_x_m: [f64; 2],
    truth: BTreeMap<AppleId, TrueApple>,
    picked: BTreeSet<AppleId>,
    /// Everything vision reported, row frame, for re-announcing.
    seen: BTreeMap<AppleId, DetectedApple>,
    report: SceneReport,
    next_odometry_s: f64,
    next_truth_s: f64,
    truth_changed: bool,
    next_reannounce_s: f64,
    outbox: Vec<Message>,
    /// The emergency stop as the drive knows it: under a stop it halts.
    stop: StopBook,
    operators: OperatorKeys,
}

impl Scene {
    /// The scene of `bank`, its row grown (and its vision noise drawn) from `seed`.
    #[must_use]
    pub fn for_bank(bank: &BankConfig, seed: u64) -> Self {
        let orchard = Orchard::generate(&bank.orchard, seed);
        let vision = Vision::new(bank.vision, &orchard, seed);
        let truth = orchard
            .apples
            .iter()
            .map(|a| (a.id, TrueApple { apple: a.id, world_m: a.position_m, mass_kg: a.mass_kg, graspable: a.graspable }))
            .collect();
        let report = SceneReport { apples_total: orchard.apples.len(), ..SceneReport::default() };
        Self {
            vision,
            platform: Platform::new(bank.platform),
            odometry_period_s: 1.0 / bank.odometry_rate_hz,
            truth_period_s: bank.deploy.apple_truth_period_s,
            view_x_m: bank.vision.view_x_m,
            truth,
            picked: BTreeSet::new(),
            seen: BTreeMap::new(),
            report,
            next_odometry_s: f64::NEG_INFINITY,
            next_truth_s: f64::NEG_INFINITY,
            truth_changed: true,
            next_reannounce_s: f64::NEG_INFINITY,
            outbox: Vec::new(),
            orchard,
            stop: StopBook::new(),
            operators: bank.operators.clone(),
        }
    }

    /// The row as it really is.
    #[must_use]
    pub fn orchard(&self) -> &Orchard {
        &self.orchard
    }

    /// The platform.
    #[must_use]
    pub fn platform(&self) -> &Platform {
        &self.platform
    }

    /// Takes one arrival: pick reports go on the record (a picked apple
    /// leaves the truth and is no longer reported), the coordinator's order
    /// to leave a stop early reaches the drive, and apples others detected
    /// join the row (its own detections come back too: known ids are skipped).
    pub fn handle(&mut self, msg: &Message) {
        match msg {
            Message::PickReport(p) => {
                self.report.reports += 1;
                if p.result == PickResult::Picked {
                    self.report.picked_by.entry(p.apple.0).or_default().push(p.arm.0);
                    self.picked.insert(p.apple);
                    self.truth.remove(&p.apple);
                    self.truth_changed = true;
                }
            }
            Message::EmergencyStop(e) => self.hear_stop(StopHeard::Press(e.id)),
            Message::StopRelease(r) => self.hear_stop(StopHeard::Release(r)),
            Message::Heartbeat(h) if h.arm.is_none() => {
                if let Some(l) = &h.stop {
                    self.hear_stop(StopHeard::Relayed(l));
                }
            }
            Message::PlatformCommand(c) => {
                use vinebank_msg::coordinator_to_platform::{MAX_LEASE_S, STOP_MATCH_M};
                match c.order {
                    PlatformOrder::Leave { .. } if self.stop.engaged() => self.report.leaves_refused_under_stop += 1,
                    PlatformOrder::Leave { stop_x_m, stop_next_at_x_m } => {
                        if self.platform.leave_stop_at(stop_x_m, stop_next_at_x_m, STOP_MATCH_M) {
                            self.report.stops_left_early += 1;
                        }
                    }
                    PlatformOrder::Stay { stop_x_m, for_s } => {
                        if self.platform.stay_at(stop_x_m, for_s, STOP_MATCH_M, MAX_LEASE_S) {
                            self.report.stays += 1;
                        }
                    }
                    PlatformOrder::Speed { max_speed_mps, for_s } => {
                        if self.platform.cap_speed(max_speed_mps, for_s, MAX_LEASE_S) {
                            self.report.speed_orders += 1;
                        }
                    }
                }
            }
            Message::Detections(d) => self.add_external(&d.apples, d.platform_x_m),
            _ => {}
        }
    }

    /// Takes detections that came as JSON (no platform position of their
    /// own: the platform's position now is taken).
    pub fn handle_json_detections(&mut self, apples: &[DetectedApple]) {
        self.add_external(apples, self.platform.x_m());
    }

    /// Arrivals that did not decode so far.
    #[must_use]
    pub fn malformed(&self) -> u64 {
        self.report.malformed
    }

    /// Counts an arrival that did not decode.
    pub fn note_malformed(&mut self) {
        self.report.malformed += 1;
    }

    /// Drives the platform on by `dt_s`.
    pub fn drive(&mut self, dt_s: f64) {
        if self.stop.engaged() {
            self.platform.halt(dt_s);
        } else {
            self.platform.step(dt_s);
        }
    }

    /// Whether an emergency stop halts the drive.
    #[must_use]
    pub fn halted(&self) -> bool {
        self.stop.engaged()
    }

    /// Takes a stop command; one refused is counted (a repeat is not).
    fn hear_stop(&mut self, heard: StopHeard<'_>) {
        let (_, refused) = self.stop.hear(heard, &self.operators);
        if refused.is_some_and(|w| !w.is_repeat()) {
            self.report.stop_commands_ignored += 1;
        }
    }

    /// Queues what is due at `now_s` (the stamp on messages) and `scene_s`
    /// (time since the scene started, which paces vision): odometry at its
    /// rate, new detections, apples still in view again every
    /// second, the ground truth when it changed or its period passed.
    pub fn step(&mut self, now_s: f64, scene_s: f64) {
        let x = self.platform.x_m();
        if now_s >= self.next_odometry_s {
            self.next_odometry_s = now_s + self.odometry_period_s;
            self.outbox.push(Message::PlatformOdometry(PlatformOdometry {
                time_s: now_s,
                x_m: x,
                speed_mps: self.platform.speed_mps(),
                stop_left_s: self.platform.stop_left_s(),
            }));
        }
        if let Some(mut d) = self.vision.step(scene_s, x, &self.orchard) {
            d.time_s = now_s;
            d.apples.retain(|a| !self.picked.contains(&a.apple));
            for a in &d.apples {
                let p = a.position_platform_m;
                self.seen.insert(a.apple, DetectedApple { position_platform_m: [p[0] + x, p[1], p[2]], ..a.clone() });
            }
            if !d.apples.is_empty() {
                self.outbox.push(Message::Detections(d));
            }
        }
        if now_s >= self.next_reannounce_s {
            self.next_reannounce_s = now_s + REANNOUNCE_PERIOD_S;
            let [lo, hi] = self.view_x_m;
            let apples: Vec<DetectedApple> = self
                .seen
                .values()
                .filter(|a| !self.picked.contains(&a.apple))
                .map(|a| {
                    let w = a.position_platform_m;
                    DetectedApple { position_platform_m: [w[0] - x, w[1], w[2]], ..a.clone() }
                })
                .filter(|a| (lo..=hi).contains(&a.position_platform_m[0]))
                .collect();
            if !apples.is_empty() {
                self.outbox.push(Message::Detections(Detections { time_s: now_s, platform_x_m: x, apples }));
            }
        }
        if self.truth_changed || now_s >= self.next_truth_s {
            self.next_truth_s = now_s + self.truth_period_s;
            self.truth_changed = false;
            self.outbox.push(Message::AppleTruth(AppleTruth { time_s: now_s, apples: self.truth.values().cloned().collect() }));
        }
    }

    /// What the scene queued, oldest first.
    pub fn drain_outbox(&mut self) -> std::vec::Drain<'_, Message> {
        self.outbox.drain(..)
    }

    /// The record so far.
    #[must_use]
    pub fn report(&self) -> SceneReport {
        SceneReport {
            double_picks: self.report.picked_by.values().filter(|arms| arms.len() > 1).count(),
            platform_x_m: self.platform.x_m(),
            platform_finished: self.platform.finished(),
            ..self.report.clone()
        }
    }

    fn add_external(&mut self, apples: &[DetectedApple], platform_x_m: f64) {
        let grown = u32::try_from(self.report.apples_total).unwrap_or(u32::MAX);
        for a in apples {
            if a.apple.0 < grown || self.truth.contains_key(&a.apple) || self.picked.contains(&a.apple) {
                continue;
            }
            let p = a.position_platform_m;
            self.truth.insert(
                a.apple,
                TrueApple { apple: a.apple, world_m: [p[0] + platform_x_m, p[1], p[2]], mass_kg: EXTERNAL_APPLE_MASS_KG, graspable: true },
            );
            self.report.apples_external += 1;
            self.truth_changed = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::samples;

    fn scene() -> Scene {
        Scene::for_bank(&BankConfig::embedded_default(), 1)
    }

    fn truth_of(s: &mut Scene) -> Option<AppleTruth> {
        s.drain_outbox().filter_map(|m| if let Message::AppleTruth(t) = m { Some(t) } else { None }).next_back()
    }

    fn picked(arm: u16, apple: AppleId) -> Message {
        Message::PickReport(samples::pick_report(arm, apple.0, PickResult::Picked))
    }

    #[test]
    fn a_picked_apple_leaves_the_truth_at_once_and_a_second_report_is_a_double_pick() {
        let mut s = scene();
        s.step(0.0, 0.0);
        let first = truth_of(&mut s).expect("the truth goes out at the start");
        assert_eq!(first.apples.len(), s.orchard().apples.len());
        let apple = first.apples[0].apple;
        s.handle(&picked(0, apple));
        s.step(0.001, 0.001);
        let after = truth_of(&mut s).expect("a pick changes the truth: sent at once, not at the period");
        assert_eq!(after.apples.len(), first.apples.len() - 1);
        assert!(after.apples.iter().all(|a| a.apple != apple));
        assert_eq!(s.report().double_picks, 0);
        s.handle(&picked(1, apple));
        assert_eq!(s.report().double_picks, 1);
        assert_eq!(s.report().picked_by[&apple.0], vec![0, 1]);
    }

    #[test]
    fn others_detections_become_apples_and_known_ones_are_skipped() {
        let mut s = scene();
        let total = s.orchard().apples.len() as u32;
        let own = samples::detected(0, [0.0, 1.3, 1.6]);
        let new = DetectedApple { apple: AppleId(total + 7), ..own.clone() };
        s.handle_json_detections(&[own, new.clone(), new]);
        assert_eq!(s.report().apples_external, 1, "its own id and a repeat add nothing");
    }

    #[test]
    fn the_drive_halts_under_an_emergency_stop_and_takes_no_leave_order_until_the_operator_releases_it() {
        use vinebank_msg::{PlatformCommand, PlatformOrder};
        let mut bank = BankConfig::embedded_default();
        bank.name = samples::TEST_BANK.into();
        bank.operators = samples::operator_keys();
        let mut s = Scene::for_bank(&bank, 1);
        let start = s.platform().x_m();
        let dwell = s.platform().stop_left_s();
        s.handle(&Message::EmergencyStop(samples::press(1)));
        assert!(s.halted());
        let leave = Message::PlatformCommand(PlatformCommand {
            time_s: 0.0,
            order: PlatformOrder::Leave { stop_x_m: start, stop_next_at_x_m: None },
        });
        s.handle(&leave);
        for _ in 0..10_000 {
            s.drive(0.01);
        }
        assert_eq!((s.platform().x_m(), s.platform().speed_mps()), (start, 0.0), "it moved under the stop");
        assert_eq!(s.platform().stop_left_s(), dwell, "the dwell ran down under the stop");
        assert_eq!(s.report().leaves_refused_under_stop, 1);
        // The coordinator's heartbeat saying "no stop", or a forged release, does not release it.
        s.handle(&Message::Heartbeat(samples::coordinator_heartbeat(1.0, 1)));
        let mut forged = samples::release(&[1], 2);
        forged.signature[3] ^= 4;
        s.handle(&Message::StopRelease(forged));
        assert!(s.halted());
        assert_eq!(s.report().stop_commands_ignored, 1);
        s.handle(&Message::StopRelease(samples::release(&[1], 3)));
        assert!(!s.halted());
        s.handle(&leave);
        s.drive(0.5);
        assert!(s.platform().x_m() > start, "it drives on after the release");
    }

    #[test]
    fn a_moving_drive_brakes_to_a_standstill_on_a_stop() {
        let mut bank = BankConfig::embedded_default();
        bank.platform.mode = vinebank_scene::PlatformMode::Continuous;
        let mut s = Scene::for_bank(&bank, 1);
        for _ in 0..1000 {
            s.drive(0.01);
        }
        let (x, v) = (s.platform().x_m(), s.platform().speed_mps());
        assert!(v > 0.2, "cruising: {v}");
        s.handle(&Message::EmergencyStop(samples::press(1)));
        for _ in 0..500 {
            s.drive(0.01);
        }
        let braking_m = v * v / (2.0 * bank.platform.accel_mps2);
        assert_eq!(s.platform().speed_mps(), 0.0);
        let moved = s.platform().x_m() - x;
        assert!(moved <= braking_m + 0.01, "it went {moved:.3} m on, its braking distance is {braking_m:.3} m");
    }

    #[test]
    fn platform_orders_are_leases_about_one_place_whatever_their_time_says() {
        use vinebank_msg::{PlatformCommand, PlatformOrder};
        let mut s = scene();
        let start = s.platform().x_m();
        let dwell = s.platform().stop_left_s();
        let order = |time_s: f64, order: PlatformOrder| Message::PlatformCommand(PlatformCommand { time_s, order });
        // Future dated, with a lease far past the longest: held one lease at most.
        s.handle(&order(1e12, PlatformOrder::Stay { stop_x_m: start, for_s: 1e9 }));
        let held = s.platform().stop_left_s();
        assert!(held >= dwell && held <= dwell.max(vinebank_msg::coordinator_to_platform::MAX_LEASE_S), "{held}");
        // For another stop (relayed from elsewhere, or replayed from one passed): nothing.
        s.handle(&order(0.0, PlatformOrder::Leave { stop_x_m: start + 3.0, stop_next_at_x_m: None }));
        assert_eq!(s.platform().stop_left_s(), held, "an order for another stop is ignored");
        // Left, then the same stay replayed while driving: it does not stop the platform.
        s.handle(&order(0.0, PlatformOrder::Leave { stop_x_m: start, stop_next_at_x_m: None }));
        s.drive(0.01);
        assert!(s.platform().speed_mps() > 0.0);
        s.handle(&order(1e12, PlatformOrder::Stay { stop_x_m: start, for_s: 5.0 }));
        s.drive(0.01);
        assert!(s.platform().speed_mps() > 0.0, "a replayed stay never stops a driving platform");
        assert_eq!(s.report().stays, 1);
    }

    #[test]
    fn the_report_reads_back_from_its_json() {
        let r = SceneReport {
            apples_total: 40,
            apples_external: 2,
            picked_by: BTreeMap::from([(3, vec![0]), (7, vec![1, 2])]),
            double_picks: 1,
            reports: 5,
            malformed: 1,
            platform_x_m: 3.25,
            platform_finished: true,
            stops_left_early: 2,
            stays: 3,
            speed_orders: 4,
            leaves_refused_under_stop: 5,
            stop_commands_ignored: 6,
        };
        let back: SceneReport = serde_json::from_slice(&serde_json::to_vec_pretty(&r).unwrap()).expect("reads back");
        assert_eq!(back, r);
    }
}
