//! The simulated world, its step, and the hook that observes each step.

use crate::report::{ArmReport, Report};
use crate::scene::Scene;
use crate::sim_driver::{SimArmDriver, deliver_to_arm};
use crate::tuning::NETWORK_PERIOD_S;
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet};
use vinebank_agent::{Agent, AgentParams};
use vinebank_config::BankConfig;
use vinebank_control::PickPhase;
use vinebank_coordinator::bound::{BoundApple, BoundArm, PathTime, least_time_to_pick_s, upper_bound_apples, upper_bound_apples_per_hour};
use vinebank_coordinator::{AppleState, ArmReach, Coordinator};
use vinebank_model::body::box_gap_between_m;
use vinebank_model::{ArmBody, BodyBox};
use vinebank_model::{ArmMount, Workspace};
use vinebank_msg::{AppleId, ArmId, Message, PickReport, Topic};
use vinebank_plant::FruitState;
use vinebank_pump::{AgentPump, CoordinatorPump, Incoming, ScenePump, publish_all};
use vinebank_scene::{Orchard, Platform};
use vinebank_transport::{InProcBus, InProcEndpoint, Transport};

/// Sees the world after every step; must not change it.
pub trait Observer {
    /// Called after each control step with read access to everything.
    fn on_step(&mut self, world: &World);

    /// Runs the coordinator's tick; an observer at the edge may time it
    /// (the world itself reads no clock). Must call `tick` exactly once.
    fn around_coordinator_tick(&mut self, tick: &mut dyn FnMut()) {
        tick();
    }
}

/// Run options on top of the bank config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Scene and noise seed.
    pub seed: u64,
    /// End after this much simulated time (otherwise when the row is done).
    pub duration_s: Option<f64>,
}

/// One arm in the world: its agent, its plant and its transport endpoint.
#[derive(Debug)]
pub struct SimArm {
    /// The agent core.
    pub agent: Agent,
    /// Its simulated arm (the same driver `vinebank agent --driver sim` runs).
    pub driver: SimArmDriver,
    /// Where it sits.
    pub mount: ArmMount,
    /// Its cone.
    pub workspace: Workspace,
    endpoint: InProcEndpoint,
    pump: AgentPump,
}

/// A grasp the plant saw: the real apple, in the arm's frame, when the gripper caught it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspRecord {
    /// The arm.
    pub arm: ArmId,
    /// The apple.
    pub apple: AppleId,
    /// The apple in the arm frame, m.
    pub arm_frame_m: [f64; 3],
    /// Whether the arm's tip was inside its cone workspace then (the
    /// fruit itself may lie up to the grasp radius beyond it).
    pub inside_workspace: bool,
    /// When, s.
    pub time_s: f64,
}

/// Everything in one simulated harvest.
pub struct World {
    /// The bank.
    pub bank: BankConfig,
    /// The seed.
    pub seed: u64,
    /// Simulated time, s.
    pub time_s: f64,
    /// Control period, s.
    pub dt_s: f64,
    /// The scene: the row as it really is, the platform, vision (the core
    /// `vinebank scene` runs).
    pub scene: Scene,
    /// The coordinator core.
    pub coordinator: Coordinator,
    /// The arms.
    pub arms: Vec<SimArm>,
    /// Every grasp, in order.
    pub grasps: Vec<GraspRecord>,
    /// Apples that reached a catcher, with how many times (must be 1).
    pub catcher: BTreeMap<AppleId, u32>,
    /// The bank's catching belts (`None`: the catcher under the collar).
    belts: Option<vinebank_model::Catcher>,
    /// Fruit let go over the belts from too high or off the padding.
    drops_over_limit: usize,
    /// The longest fall onto a belt, m.
    worst_drop_m: f64,
    /// Every pick report the coordinator received, in order (the view and
    /// the harvest log read the phases of each pick from them).
    pub pick_reports: Vec<PickReport>,
    reaches: Vec<ArmReach>,
    /// Ground truth, computed once: which real apples some arm can hold on the path.
    reachable_truth: Vec<bool>,
    _bus: InProcBus,
    scene_end: InProcEndpoint,
    scene_pump: ScenePump,
    coord: InProcEndpoint,
    coord_pump: CoordinatorPump,
    malformed: u64,
    steps: u64,
    network_every: u64,
    coordinator_every: u64,
    duration_s: Option<f64>,
    done: bool,
    path_time: PathTime,
    /// Times two working arms' tips came closer than the interference rule allows.
    interference_violations: u64,
    /// The closest two working arms' bodies came (axis to axis), m.
    closest_bodies_m: f64,
    /// Agent processes due to die, (arm, at s), in no order.
    deaths_due: Vec<(ArmId, f64)>,
    /// Arms whose agent process has died: they step no more, and their
    /// bodies stay where they were.
    dead: BTreeSet<ArmId>,
}

impl World {
    /// Builds the world: grows the row, places the arms, starts every participant.
    #[must_use]
    pub fn new(bank: BankConfig, opts: SimOptions) -> Self {
        let seed = opts.seed;
        let scene = Scene::for_bank(&bank, seed);
        let dt_s = bank.arms.first().map_or(0.001, |a| a.config.control_period_s());
        let bus = InProcBus::new();

        // A checked config names a policy this build knows.
        let coordinator = Coordinator::for_bank(&bank).expect("BankConfig checks [coordinator] policy");
        let reaches: Vec<ArmReach> = coordinator.arms().map(|s| s.reach).collect();
        let co = &bank.coordinator;
        let mut coord = bus.endpoint();
        // The deployment's pumps: the same subscriptions, decoding and hand-over.
        let coord_pump = CoordinatorPump::open(&mut coord).expect("in-process bus");

        let arms = bank
            .arms
            .iter()
            .map(|a| {
                let c = &a.config;
                let plant_seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(u64::from(a.id) + 1);
                // It learns where the apples are from the scene's ground truth, over the bus.
                let driver = SimArmDriver::new(a, plant_seed);
                let agent = Agent::new(AgentParams::for_bank_arm(&bank, a));
                let mut endpoint = bus.endpoint();
                let pump = AgentPump::open(&mut endpoint, ArmId(a.id)).expect("in-process bus");
                SimArm { agent, driver, mount: a.mount, workspace: c.workspace(), endpoint, pump }
            })
            .collect();
        let reachable_truth = scene.orchard().apples.iter().map(|a| reachable_on_path(&reaches, &bank, &a.position_m)).collect();
        let network_every = ((NETWORK_PERIOD_S / dt_s).round() as u64).max(1);
        let mut scene_end = bus.endpoint();
        let scene_pump = ScenePump::open(&mut scene_end).expect("in-process bus");
        let path_time = PathTime::new(bank.platform.start_x_m, bank.platform.end_x_m);
        let coordinator_every = ((co.period_s / dt_s).round() as u64).max(1);
        let belts = bank.catcher();
        Self {
            scene,
            scene_end,
            scene_pump,
            path_time,
            interference_violations: 0,
            closest_bodies_m: f64::INFINITY,
            bank,
            seed,
            time_s: 0.0,
            dt_s,
            coordinator,
            arms,
            grasps: Vec::new(),
            catcher: BTreeMap::new(),
            belts,
            drops_over_limit: 0,
            worst_drop_m: 0.0,
            pick_reports: Vec::new(),
            reaches,
            reachable_truth,
            _bus: bus,
            coord,
            coord_pump,
            malformed: 0,
            steps: 0,
            network_every,
            coordinator_every,
            duration_s: opts.duration_s,
            done: false,
            deaths_due: Vec::new(),
            dead: BTreeSet::new(),
        }
    }

    /// Kills `arm`'s agent process at simulated time `at_s`, as a crash
    /// would: from then on it hears and says nothing, its motors hold (the
    /// body stays where it was), and the coordinator learns it the way the
    /// deployment does, by the arm's liveliness going away. What becomes of
    /// its apple is the coordinator's business (the watchdog hand-back).
    pub fn kill_arm_at(&mut self, arm: ArmId, at_s: f64) {
        self.deaths_due.push((arm, at_s));
    }

    /// The arms whose agent process has died so far.
    #[must_use]
    pub fn dead_arms(&self) -> &BTreeSet<ArmId> {
        &self.dead
    }

    /// Whether the run is over.
    #[must_use]
    pub fn done(&self) -> bool {
        self.done
    }

    /// Messages that failed to decode so far.
    #[must_use]
    pub fn malformed_messages(&self) -> u64 {
        self.malformed + self.scene.malformed()
    }

    /// The row as it really is.
    #[must_use]
    pub fn orchard(&self) -> &Orchard {
        self.scene.orchard()
    }

    /// The platform.
    #[must_use]
    pub fn platform(&self) -> &Platform {
        self.scene.platform()
    }

    /// Publishes raw bytes on a topic from the scene's endpoint (for fault tests).
    pub fn inject_raw(&mut self, topic: &Topic, bytes: &[u8]) {
        let _ = self.scene_end.publish(topic, bytes);
    }

    /// Advances every participant by one control period.
    pub fn step(&mut self, observer: &mut dyn Observer) {
        if self.done {
            return;
        }
        self.steps += 1;
        self.time_s = self.steps as f64 * self.dt_s;
        let now = self.time_s;
        self.path_time.add(self.scene.platform().x_m(), self.dt_s);
        self.scene.drive(self.dt_s);

        // Scene: the deployment's scene pump and core (odometry, vision,
        // the ground truth; it obeys the coordinator's platform orders),
        // every 10 ms as the scene process steps.
        let poll = self.steps.is_multiple_of(self.network_every);
        if poll {
            let scene = &mut self.scene;
            let _ = self.scene_pump.intake(&mut self.scene_end, &mut |arrival| match arrival {
                Ok(Incoming::Message(m)) => scene.handle(&m),
                Ok(Incoming::JsonDetections(apples)) => scene.handle_json_detections(&apples),
                Err(_) => scene.note_malformed(),
            });
            self.scene.step(now, now);
            // The in-process bus cannot fail while the world holds it.
            let _ = publish_all(&mut self.scene_end, self.scene.drain_outbox());
        }

        // Agent processes that die now: gone from the bus at once.
        if self.deaths_due.iter().any(|(_, at)| now >= *at) {
            let dying: Vec<ArmId> = self.deaths_due.iter().filter(|(_, at)| now >= *at).map(|(arm, _)| *arm).collect();
            self.deaths_due.retain(|(_, at)| now < *at);
            for arm in dying {
                if self.dead.insert(arm) {
                    self.coordinator.arm_alive(now, arm, false);
                }
            }
        }

        // Coordinator.
        if self.steps.is_multiple_of(self.coordinator_every) {
            let reports = &mut self.pick_reports;
            let bad = self.coord_pump.intake(&mut self.coord, &mut self.coordinator, now, &mut |m| {
                if let Message::PickReport(r) = m {
                    reports.push(r.clone());
                }
            });
            self.malformed += bad.unwrap_or(0);
            // New detections enter the book before the tick (a budget per
            // tick: the world has no clock; the coordinator process uses its spare time).
            self.coordinator.take_in_detections(vinebank_coordinator::tuning::DETECTIONS_PER_TICK);
            let coordinator = &mut self.coordinator;
            observer.around_coordinator_tick(&mut || coordinator.tick(now));
            // The in-process bus cannot fail while the world holds it.
            let _ = self.coord_pump.publish_outbox(&mut self.coord, &mut self.coordinator);
            self.check_interference();
        }

        // Arms.
        let platform_x = self.scene.platform().x_m();
        for arm in &mut self.arms {
            if self.dead.contains(&arm.agent.arm()) {
                continue;
            }
            if poll {
                let (agent, driver) = (&mut arm.agent, &mut arm.driver);
                self.malformed += arm.pump.intake(&mut arm.endpoint, &mut |m| deliver_to_arm(agent, driver, now, &m)).unwrap_or(0);
            }
            // The plant knows where the assigned apple really is (the world
            // knows where the platform really is; a process's driver goes by
            // the agent's odometry).
            arm.driver.sync_fruit(arm.agent.current_apple(), platform_x);
            let before = arm.driver.plant().fruit().map(|f| f.state);
            arm.agent.step(now, self.dt_s, &mut arm.driver);
            arm.driver.advance(self.dt_s);
            let after = arm.driver.plant().fruit().map(|f| (f.state, f.position_m));
            if let (Some(b), Some((a, pos)), Some(apple)) = (before, after, arm.driver.fruit_apple()) {
                if b == FruitState::OnTree && a == FruitState::GraspedOnStem {
                    self.grasps.push(GraspRecord {
                        arm: arm.agent.arm(),
                        apple,
                        arm_frame_m: pos.into(),
                        // The arm's tip, where it picks (the fruit is within the grasp radius of it).
                        inside_workspace: arm.workspace.check(&arm.driver.plant().state().tip_position_m, None).is_ok(),
                        time_s: now,
                    });
                }
                if b == FruitState::Held && a == FruitState::Released && arm.agent.phase() == PickPhase::Release {
                    *self.catcher.entry(apple).or_insert(0) += 1;
                    // Where the fruit really fell from (the plant's fruit, not the agent's estimate).
                    if let Some(belts) = &self.belts {
                        let at = arm.agent.params().mount.to_platform(&pos);
                        match belts.drop_at_m(&at) {
                            Some(d) => self.worst_drop_m = self.worst_drop_m.max(d),
                            None => self.drops_over_limit += 1,
                        }
                    }
                }
            }
            let _ = arm.pump.publish_outbox(&mut arm.endpoint, &mut arm.agent);
        }

        observer.on_step(self);

        let out_of_time = self.duration_s.is_some_and(|d| now >= d);
        // The deployment's test (the coordinator's book says the harvest is
        // over), and the arms really back at rest.
        let row_done = self.coordinator.harvest_finished(now)
            && self
                .arms
                .iter()
                .filter(|a| !self.dead.contains(&a.agent.arm()))
                .all(|a| a.agent.phase() == PickPhase::Idle && a.agent.current_apple().is_none());
        if out_of_time || row_done {
            self.coordinator.close(now);
            self.done = true;
        }
    }

    /// The interference check, every coordinator tick: two arms out on
    /// picks (not idle) must not touch. Each body is the model's sagging
    /// curve through the plant's true state (the collar direction its cables
    /// hold, its true tip); their centre lines must stay at least one arm
    /// diameter apart plus the most two tips can move towards each other
    /// between checks (both at the rope speed limit).
    fn check_interference(&mut self) {
        if self.bank.coordinator.interference_gap_m <= 0.0 {
            return;
        }
        let period_s = self.coordinator_every as f64 * self.dt_s;
        let diameter_m = self.bank.arms.iter().map(|a| a.config.geometry.diameter_m).fold(0.0, f64::max);
        let rope_mps = self.bank.arms.iter().map(|a| a.config.control.max_rope_speed_mps).fold(0.0, f64::max);
        let limit_m = diameter_m + 2.0 * rope_mps * period_s;
        let bodies: Vec<ArmBody> = self
            .arms
            .iter()
            .filter(|a| a.agent.phase() != PickPhase::Idle)
            .map(|a| a.driver.plant().state().body().mapped(|p| a.mount.to_platform(p)))
            .collect();
        // Each body's box once, not once per pair.
        let boxes: Vec<BodyBox> = bodies.iter().map(ArmBody::bounds_m).collect();
        for (i, (a, a_box)) in bodies.iter().zip(&boxes).enumerate() {
            for (b, b_box) in bodies[i + 1..].iter().zip(&boxes[i + 1..]) {
                // Boxes further apart than the limit and than the closest
                // pair so far can neither violate nor be the closest.
                if box_gap_between_m(a_box, b_box) >= limit_m.max(self.closest_bodies_m) {
                    continue;
                }
                let d = a.distance_m(b);
                self.closest_bodies_m = self.closest_bodies_m.min(d);
                if d < limit_m {
                    self.interference_violations += 1;
                }
            }
        }
    }

    /// Runs to the end and reports. `wall_time_s` is filled in by the caller.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Report {
        while !self.done {
            self.step(observer);
        }
        self.report(0.0)
    }

    /// Whether some arm can hold this real apple somewhere on the platform's path.
    #[must_use]
    pub fn reachable(&self, apple_world_m: &[f64; 3]) -> bool {
        reachable_on_path(&self.reaches, &self.bank, apple_world_m)
    }

    /// Missed and failed apples by reason, for the summary.
    #[must_use]
    pub fn miss_reasons(&self) -> BTreeMap<String, usize> {
        let mut out = BTreeMap::new();
        for a in self.coordinator.apples() {
            let reason = match &a.state {
                AppleState::Missed { reason, .. } => format!("missed: {reason}"),
                AppleState::Failed { reason } => format!("failed: {reason}"),
                _ => continue,
            };
            *out.entry(reason).or_insert(0) += 1;
        }
        out
    }

    /// The report so far; `wall_time_s` as measured by the caller.
    #[must_use]
    pub fn report(&self, wall_time_s: f64) -> Report {
        let duration = self.time_s.max(self.dt_s);
        let count = |f: &dyn Fn(&AppleState) -> bool| self.coordinator.apples().filter(|a| f(&a.state)).count();
        let picked = count(&|s| matches!(s, AppleState::Picked { .. }));
        let reachable = self.reachable_truth.iter().filter(|r| **r).count();
        let per_arm: Vec<ArmReport> = self
            .coordinator
            .arms()
            .map(|s| ArmReport {
                arm: s.reach.arm.0,
                picks: s.tally.picks,
                utilisation: s.tally.busy_s / duration,
                mean_cycle_s: if s.tally.picks > 0 { s.tally.pick_cycle_sum_s / f64::from(s.tally.picks) } else { 0.0 },
            })
            .collect();
        let total_picks: u32 = per_arm.iter().map(|a| a.picks).sum();
        let cycle_sum: f64 = self.coordinator.arms().map(|s| s.tally.pick_cycle_sum_s).sum();
        let is_picked = |id: AppleId| self.coordinator.apple(id).is_some_and(|a| matches!(a.state, AppleState::Picked { .. }));
        let outside = self.grasps.iter().filter(|g| !g.inside_workspace && is_picked(g.apple)).count();
        // Pickable: reachable and graspable as it really is, and detected at least once.
        let pickable: Vec<&vinebank_scene::Apple> = self
            .orchard()
            .apples
            .iter()
            .zip(&self.reachable_truth)
            .filter(|(a, r)| **r && a.graspable && self.coordinator.apple(a.id).is_some())
            .map(|(a, _)| a)
            .collect();
        let bound_arms: Vec<BoundArm> =
            self.bank.arms.iter().zip(&self.reaches).map(|(a, r)| BoundArm { reach: *r, pick_time: a.config.pick_time_model() }).collect();
        let bound_apples: Vec<BoundApple> = pickable
            .iter()
            .map(|a| {
                let w = Vector3::from(a.position_m);
                BoundApple { world_m: w, windows: vinebank_coordinator::windows_for_all(&self.reaches, &w) }
            })
            .collect();
        let upper_bound = upper_bound_apples(&bound_arms, &bound_apples, &self.path_time);
        let picked_pickable = pickable.iter().filter(|a| is_picked(a.id)).count();
        // The time bound of what this run picked, against when it picked the last of it.
        let picked_bound_apples: Vec<BoundApple> =
            pickable.iter().zip(&bound_apples).filter(|(a, _)| is_picked(a.id)).map(|(_, b)| b.clone()).collect();
        let least_time_s = least_time_to_pick_s(
            &bound_arms,
            &picked_bound_apples,
            self.bank.platform.start_x_m,
            self.bank.platform.speed_mps,
            self.bank.platform.accel_mps2,
        );
        let picked_ids: std::collections::BTreeSet<AppleId> = pickable.iter().map(|a| a.id).filter(|id| is_picked(*id)).collect();
        let last_pick_s = self
            .pick_reports
            .iter()
            .filter(|r| r.result == vinebank_msg::PickResult::Picked && picked_ids.contains(&r.apple))
            .map(|r| r.time_s)
            .fold(0.0, f64::max);
        let attempts: u32 = self.coordinator.arms().map(|s| s.tally.grasp_attempts).sum();
        Report {
            seed: self.seed,
            bank: self.bank.name.clone(),
            arms: self.arms.len(),
            sim_duration_s: self.time_s,
            wall_time_s,
            sim_speed_x: if wall_time_s > 0.0 { self.time_s / wall_time_s } else { 0.0 },
            apples_total: self.scene.orchard().apples.len(),
            apples_reachable: reachable,
            apples_detected: self.coordinator.apples().count(),
            apples_picked: picked,
            apples_missed: count(&|s| matches!(s, AppleState::Missed { .. })),
            apples_failed: count(&|s| matches!(s, AppleState::Failed { .. })),
            apples_unreachable: count(&|s| matches!(s, AppleState::Unreachable { .. })),
            apples_never_reached: count(&|s| matches!(s, AppleState::Expired)),
            picked_share_of_reachable: if reachable > 0 { picked as f64 / reachable as f64 } else { 0.0 },
            apples_per_hour: picked as f64 / duration * 3600.0,
            mean_cycle_s: if total_picks > 0 { cycle_sum / f64::from(total_picks) } else { 0.0 },
            double_picks: self.catcher.values().filter(|n| **n > 1).count(),
            drops_over_limit: self.drops_over_limit,
            worst_drop_m: self.worst_drop_m,
            picks_outside_workspace: outside,
            malformed_messages: self.malformed_messages(),
            replans: self.coordinator.stats().replans,
            per_arm,
            policy: self.coordinator.policy_name().to_owned(),
            apples_pickable: pickable.len(),
            apples_picked_pickable: picked_pickable,
            picked_share_of_pickable: if pickable.is_empty() { 0.0 } else { picked_pickable as f64 / pickable.len() as f64 },
            upper_bound_apples: upper_bound,
            gap_to_bound: if upper_bound > 0 { 1.0 - picked_pickable as f64 / upper_bound as f64 } else { 0.0 },
            upper_bound_apples_per_hour: upper_bound_apples_per_hour(&bound_arms, &bound_apples),
            least_time_s,
            last_pick_s,
            gap_to_time_bound: if last_pick_s > 0.0 { 1.0 - least_time_s / last_pick_s } else { 0.0 },
            phase_means_s: self.coordinator.phase_means_s(),
            mean_cycle_bound_ratio: self.coordinator.mean_cycle_bound_ratio(),
            grasp_attempts: attempts,
            interference_violations: self.interference_violations,
            closest_bodies_m: if self.closest_bodies_m.is_finite() { self.closest_bodies_m } else { 0.0 },
            stops_left_early: self.coordinator.stats().stops_left_early,
            dead_arms: self.dead.iter().map(|a| a.0).collect(),
            apples_handed_back: self.coordinator.stats().reclaimed + self.coordinator.stats().lost_assignments,
            stops_added: self.coordinator.stats().stops_added,
            hops: self.coordinator.stats().hops,
            stays_ordered: self.coordinator.stats().stays_ordered,
            speed_orders: self.coordinator.stats().speed_orders,
        }
    }
}

fn reachable_on_path(reaches: &[ArmReach], bank: &BankConfig, apple_world_m: &[f64; 3]) -> bool {
    let p = bank.platform;
    let w = Vector3::from(*apple_world_m);
    vinebank_coordinator::windows_for_all(reaches, &w).iter().any(|win| win.to_x_m >= p.start_x_m && win.from_x_m <= p.end_x_m)
}
