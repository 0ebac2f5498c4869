//! Property tests: every policy keeps the coordinator's invariants over
//! random bank layouts, scenes, platform motions, pick outcomes and arms
//! that die and come back.
//!
//! A small pure harness plays the world: arms that take an assignment and
//! report after a random time with a random result, a camera that detects
//! apples as the platform comes near, a platform that drives at cruise speed
//! or stops and goes (and obeys the coordinator's orders to leave a stop).
//! The checks are made from outside, on what the coordinator sends:
//! * the book's own invariants hold after every step;
//! * an apple is never given to an arm while another arm holds it, and never
//!   after it was picked;
//! * every assignment is inside the arm's workspace at that moment (the
//!   model's workspace check with gravity, not the coordinator's windows);
//! * every assignment keeps the interference rule against every pick running;
//! * nothing is forgotten: at the end every detected apple is in the book,
//!   final.

use crate::interference::{self, PickSweep};
use crate::policy::policy_by_name;
use crate::reach::ArmReach;
use crate::{AppleState, Coordinator, CoordinatorParams};
use nalgebra::Vector3;
use proptest::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use vinebank_msg::{AppleId, ArmId, DetectedApple, Message, PickReport, PickResult, PlatformOdometry, PlatformOrder, samples};

/// One random world.
#[derive(Debug, Clone)]
struct Scene {
    /// Arms: (collar x, collar z), m.
    arms: Vec<(f64, f64)>,
    /// Apples, row frame, m.
    apples: Vec<[f64; 3]>,
    policy: &'static str,
    stop_and_go: bool,
    /// The platform's driving speed, m/s.
    cruise_mps: f64,
    clearance_m: Option<f64>,
    /// Per pick: (duration s, outcome draw in [0, 1)); cycled.
    picks: Vec<(f64, f64)>,
    /// Per step: a draw in [0, 1) that may kill or revive an arm; cycled.
    liveliness: Vec<f64>,
}

fn scene() -> impl Strategy<Value = Scene> {
    (
        prop::collection::vec((-1.2..1.2f64, prop_oneof![Just(1.25), Just(2.45), 0.9..2.7f64]), 1..6),
        prop::collection::vec((-1.5..6.0f64, 0.9..1.7f64, 0.5..3.1f64).prop_map(|(x, y, z)| [x, y, z]), 5..50),
        prop_oneof![Just("greedy"), Just("hungarian"), Just("lookahead")],
        (any::<bool>(), 0.03..0.25f64),
        prop_oneof![Just(None), (0.15..0.5f64).prop_map(Some)],
        prop::collection::vec((2.0..9.0f64, 0.0..1.0f64), 8..32),
        prop::collection::vec(0.0..1.0f64, 8..64),
    )
        .prop_map(|(arms, apples, policy, (stop_and_go, cruise_mps), clearance_m, picks, liveliness)| Scene {
            arms,
            apples,
            policy,
            stop_and_go,
            cruise_mps,
            clearance_m,
            picks,
            liveliness,
        })
}

/// A pick the harness's arm is doing.
#[derive(Debug, Clone, Copy)]
struct Running {
    apple: AppleId,
    ends_s: f64,
    result_draw: f64,
    duration_s: f64,
}

const DT_S: f64 = 0.1;
/// Steps between two heartbeats of every live arm (0.5 s).
const HEARTBEAT_STEPS: usize = 5;
const STOP_SPACING_M: f64 = 0.45;
const DWELL_S: f64 = 12.0;
const CAMERA_AHEAD_M: f64 = 2.5;
const END_X_M: f64 = 6.5;

/// Plays one scene to the end; `Err` says which property broke, `Ok` the
/// number of apples picked.
fn play(s: &Scene) -> Result<usize, String> {
    let reaches: Vec<ArmReach> =
        s.arms.iter().enumerate().map(|(i, &(x, z))| crate::reach::tests::reach(u16::try_from(i).unwrap_or(0), x, z)).collect();
    let params = CoordinatorParams {
        arms: reaches.clone(),
        cycle_estimate_s: 7.0,
        min_window_left_m: 0.05,
        cruise_speed_mps: s.cruise_mps,
        max_failures: 2,
        heartbeat_period_s: 0.5,
        replan_distance_m: 0.01,
        stop_spacing_m: s.stop_and_go.then_some(STOP_SPACING_M),
        interference_gap_m: s.clearance_m,
        epoch_us: 1,
        starts: 1,
        stop_learn_s: 0.0,
        max_clock_offset_s: 0.05,
        arm_silence_s: 1.5,
        arm_watchdog_s: 2.5,
        odometry_lost_s: 1.0,
        operators: vinebank_msg::OperatorKeys::default(),
        intake: crate::IntakeLimits::default(),
    };
    let policy = policy_by_name(s.policy).map_err(|e| e.to_string())?;
    let mut c = Coordinator::new(params, policy);
    let arm_ids: Vec<ArmId> = reaches.iter().map(|r| r.arm).collect();
    let mut alive: BTreeMap<ArmId, bool> = arm_ids.iter().map(|&a| (a, true)).collect();
    for &a in &arm_ids {
        c.arm_alive(0.0, a, true);
    }
    let mut running: BTreeMap<ArmId, Running> = BTreeMap::new();
    // Each arm's process epoch: an arm that comes back is a new process
    // (its pick was lost with the old one), and says so in its heartbeats,
    // which every live arm sends each half second, as agents do.
    let mut epochs: BTreeMap<ArmId, u64> = arm_ids.iter().map(|&a| (a, 1)).collect();
    let beat = |arm: ArmId, t: f64, epoch: u64| {
        Message::Heartbeat(vinebank_msg::Heartbeat { arm: Some(arm), seq: 0, time_s: t, epoch, starts: 1, stop: None, assignments_sent: 0 })
    };
    let mut picked: BTreeSet<AppleId> = BTreeSet::new();
    let mut detected: BTreeSet<AppleId> = BTreeSet::new();
    let (mut x, mut t) = (0.0_f64, 0.0_f64);
    let mut stop_until_s = if s.stop_and_go { DWELL_S } else { 0.0 };
    let mut next_stop_x = STOP_SPACING_M;
    // The coordinator's speed cap and when its lease runs out.
    let mut speed_cap: Option<(f64, f64)> = None;
    let (mut pick_n, mut step_n) = (0usize, 0usize);
    while x < END_X_M || !running.is_empty() {
        t += DT_S;
        step_n += 1;
        if t > 2_000.0 {
            return Err("the harvest did not end".into());
        }
        // The platform: stands at a stop until its dwell ends (or it is told to leave), else drives.
        let standing = s.stop_and_go && t < stop_until_s;
        let cruise = speed_cap.filter(|(_, until)| t < *until).map_or(s.cruise_mps, |(cap, _)| cap);
        let speed = if standing || x >= END_X_M { 0.0 } else { cruise };
        x += speed * DT_S;
        if s.stop_and_go && !standing && x >= next_stop_x && x < END_X_M {
            x = next_stop_x;
            next_stop_x += STOP_SPACING_M;
            stop_until_s = t + DWELL_S;
        }
        let stop_left_s = if x >= END_X_M {
            f64::INFINITY
        } else if s.stop_and_go {
            (stop_until_s - t).max(0.0)
        } else {
            0.0
        };
        let speed_now = if (s.stop_and_go && t < stop_until_s) || x >= END_X_M { 0.0 } else { cruise };
        c.handle(t, &Message::PlatformOdometry(PlatformOdometry { time_s: t, x_m: x, speed_mps: speed_now, stop_left_s }));
        // The camera: apples come into view a few metres ahead.
        let new: Vec<DetectedApple> = s
            .apples
            .iter()
            .enumerate()
            .filter(|(i, p)| p[0] <= x + CAMERA_AHEAD_M && !detected.contains(&AppleId(u32::try_from(*i).unwrap_or(0))))
            .map(|(i, p)| samples::detected(u32::try_from(i).unwrap_or(0), [p[0] - x, p[1], p[2]]))
            .collect();
        if !new.is_empty() {
            detected.extend(new.iter().map(|a| a.apple));
            c.handle(t, &Message::Detections(samples::detections(t, x, new)));
        }
        c.take_in_detections(crate::tuning::DETECTIONS_PER_TICK);
        // Arms: picks end; now and then an arm dies or comes back.
        for (&arm, r) in &running.clone() {
            if t >= r.ends_s {
                let result = if r.result_draw < 0.75 {
                    PickResult::Picked
                } else if r.result_draw < 0.88 {
                    PickResult::Missed("grasp failed".into())
                } else {
                    PickResult::Failed("lost the target".into())
                };
                if result == PickResult::Picked && !picked.insert(r.apple) {
                    return Err(format!("apple {} picked twice", r.apple));
                }
                running.remove(&arm);
                let report = PickReport {
                    time_s: t,
                    cycle_s: r.duration_s,
                    phases_s: [r.duration_s / 6.0; 6],
                    bound_s: r.duration_s / 2.0,
                    ..samples::pick_report(arm.0, r.apple.0, result)
                };
                c.handle(t, &Message::PickReport(report));
            }
        }
        let draw = s.liveliness[step_n % s.liveliness.len()];
        if draw < 0.01 {
            let arm = arm_ids[step_n % arm_ids.len()];
            let now_alive = !alive[&arm];
            alive.insert(arm, now_alive);
            if now_alive {
                *epochs.entry(arm).or_insert(1) += 1;
            } else {
                // A dead arm's pick is lost with it.
                running.remove(&arm);
            }
            c.arm_alive(t, arm, now_alive);
            if now_alive {
                c.handle(t, &beat(arm, t, epochs[&arm]));
            }
        }
        if step_n % HEARTBEAT_STEPS == 0 {
            for (&arm, _) in alive.iter().filter(|(_, a)| **a) {
                c.handle(t, &beat(arm, t, epochs[&arm]));
            }
        }
        c.tick(t);
        for m in c.drain_outbox().collect::<Vec<_>>() {
            match m {
                Message::Assignment(a) => {
                    let reach = reaches.iter().find(|r| r.arm == a.arm).ok_or("an assignment to no arm")?;
                    let world = Vector3::from(a.apple_world_m);
                    if !alive[&a.arm] {
                        return Err(format!("apple {} given to dead arm {}", a.apple, a.arm));
                    }
                    if running.contains_key(&a.arm) {
                        return Err(format!("arm {} given apple {} while busy", a.arm, a.apple));
                    }
                    if running.values().any(|r| r.apple == a.apple) || picked.contains(&a.apple) {
                        return Err(format!("apple {} given to arm {} while held or after its pick", a.apple, a.arm));
                    }
                    if let Err(e) = reach.check(&world, x) {
                        return Err(format!("apple {} given to arm {} out of its workspace at x {x:.3}: {e}", a.apple, a.arm));
                    }
                    if let Some(clearance) = s.clearance_m {
                        // (No belts in these scenes, and the arm starts from home.)
                        let reach_of = |arm: ArmId, target: &Vector3<f64>| {
                            let r = reaches.iter().find(|r| r.arm == arm).expect("arm");
                            PickSweep::pick(r, &(target - Vector3::new(x, 0.0, 0.0)), None, None)
                        };
                        let mine = reach_of(a.arm, &world);
                        for (&other, r) in &running {
                            let Some(rec) = c.apple(r.apple) else { continue };
                            if !interference::compatible(&mine, &reach_of(other, &rec.world_m), clearance) {
                                return Err(format!("apple {} on arm {} interferes with arm {other}'s pick", a.apple, a.arm));
                            }
                        }
                    }
                    let (duration_s, result_draw) = s.picks[pick_n % s.picks.len()];
                    pick_n += 1;
                    running.insert(a.arm, Running { apple: a.apple, ends_s: t + duration_s, result_draw, duration_s });
                }
                Message::Cancel(k) if running.get(&k.arm).is_some_and(|r| r.apple == k.apple) => {
                    running.remove(&k.arm);
                }
                Message::PlatformCommand(p) => {
                    use vinebank_msg::coordinator_to_platform::{MAX_LEASE_S, STOP_MATCH_M};
                    let here = |stop_x_m: f64| s.stop_and_go && t < stop_until_s && (stop_x_m - x).abs() < STOP_MATCH_M;
                    match p.order {
                        PlatformOrder::Leave { stop_x_m, stop_next_at_x_m } if here(stop_x_m) => {
                            stop_until_s = t;
                            if let Some(n) = stop_next_at_x_m.filter(|n| *n > x) {
                                next_stop_x = n;
                            }
                        }
                        PlatformOrder::Stay { stop_x_m, for_s } if here(stop_x_m) && for_s.is_finite() && for_s > 0.0 => {
                            stop_until_s = stop_until_s.max(t + for_s.min(MAX_LEASE_S));
                        }
                        PlatformOrder::Speed { max_speed_mps, for_s }
                            if max_speed_mps.is_finite() && max_speed_mps >= 0.0 && for_s > 0.0 =>
                        {
                            speed_cap = Some((max_speed_mps.min(s.cruise_mps), t + for_s.min(MAX_LEASE_S)));
                        }
                        _ => {}
                    }
                }
                _ => {}
            }
        }
        c.check_invariants().map_err(|e| format!("at t {t:.1}: {e}"))?;
    }
    c.close(t);
    c.check_invariants()?;
    if c.apples().count() != detected.len() {
        return Err(format!("{} apples detected, {} in the book", detected.len(), c.apples().count()));
    }
    if let Some(a) = c.apples().find(|a| !a.state.is_final()) {
        return Err(format!("apple {} not final at the end: {:?}", a.id, a.state));
    }
    let book_picked: BTreeSet<AppleId> = c.apples().filter(|a| matches!(a.state, AppleState::Picked { .. })).map(|a| a.id).collect();
    if book_picked != picked {
        return Err(format!("the book's picked apples {book_picked:?} are not the arms' {picked:?}"));
    }
    Ok(picked.len())
}

#[test]
fn the_harness_picks_apples_under_every_policy() {
    // Two columns of two arms before a wall of apples: the properties are
    // only worth something if the harness really picks.
    for policy in ["greedy", "hungarian", "lookahead"] {
        for stop_and_go in [true, false] {
            let s = Scene {
                arms: vec![(-0.55, 1.25), (0.55, 1.25), (-0.55, 2.45), (0.55, 2.45)],
                apples: (0..40)
                    .map(|i| [-1.0 + 0.15 * f64::from(i), 1.2 + 0.05 * f64::from(i % 5), 1.0 + 0.3 * f64::from(i % 6)])
                    .collect(),
                policy,
                stop_and_go,
                cruise_mps: if stop_and_go { 0.25 } else { 0.05 },
                clearance_m: Some(0.3),
                picks: vec![(6.0, 0.1), (7.0, 0.5), (8.0, 0.8), (5.0, 0.95)],
                liveliness: vec![0.5, 0.005, 0.9, 0.3],
            };
            let picked = play(&s).unwrap_or_else(|e| panic!("{policy}, stop-and-go {stop_and_go}: {e}"));
            assert!(picked >= 10, "{policy}, stop-and-go {stop_and_go}: only {picked} apples picked");
        }
    }
}

proptest! {
    // 256 cases by default; PROPTEST_CASES=N for a longer hunt.
    #[test]
    fn every_policy_keeps_the_invariants_on_random_banks_and_scenes(s in scene()) {
        if let Err(e) = play(&s) {
            return Err(TestCaseError::fail(format!("{e}\n{s:?}")));
        }
    }
}
