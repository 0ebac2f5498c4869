//! Whole harvests in one process: determinism and the apple book's rules.

use vinebank_coordinator::AppleState;
use vinebank_msg::{Topic, TopicKind};
use vinebank_sim::{SimOptions, World};

use vinebank_tests::sim::{run_checked as run, small_bank};

#[test]
fn the_same_seed_gives_an_identical_report_and_other_seeds_other_scenes() {
    let a = run(small_bank(), 7);
    let b = run(small_bank(), 7);
    assert_eq!(a.report(0.0).deterministic(), b.report(0.0).deterministic());
    let c = run(small_bank(), 8);
    assert_ne!(a.orchard().apples, c.orchard().apples, "a different seed must grow a different row");
}

/// The small bank over catching belts.
fn small_bank_over_belts() -> vinebank_config::BankConfig {
    let mut b = small_bank();
    b.catcher = Some(vinebank_config::BELTS_UNDER_THE_ROWS);
    b
}

#[test]
fn every_apple_ends_once_none_twice_and_every_pick_inside_the_cone() {
    for (seed, belts) in [(1, false), (2, true), (3, true)] {
        let w = run(if belts { small_bank_over_belts() } else { small_bank() }, seed);
        let r = w.report(0.0);
        assert!(r.apples_picked > 0, "seed {seed}: nothing picked: {r:?}");
        assert!(w.coordinator.apples().all(|a| a.state.is_final()), "seed {seed}: an apple is not final");
        assert_eq!(r.double_picks, 0);
        assert_eq!(r.picks_outside_workspace, 0);
        // Let go over the belts, never from higher than the largest drop.
        assert_eq!(r.drops_over_limit, 0, "seed {seed}: {r:?}");
        if belts {
            assert!(r.worst_drop_m > 0.0 && r.worst_drop_m <= 0.3, "seed {seed}: longest fall {} m", r.worst_drop_m);
        } else {
            assert_eq!(r.worst_drop_m, 0.0, "seed {seed}: no belts, no fall measured");
        }
        let finals = r.apples_picked + r.apples_missed + r.apples_failed + r.apples_unreachable + r.apples_never_reached;
        assert_eq!(finals, r.apples_detected, "seed {seed}: the states do not add up: {r:?}");
        // Every picked apple is in a catcher exactly once, and was grasped inside the picking arm's cone.
        for a in w.coordinator.apples() {
            if let AppleState::Picked { arm } = a.state {
                assert_eq!(w.catcher.get(&a.id), Some(&1), "apple {} picked but not once in a catcher", a.id);
                let g = w.grasps.iter().find(|g| g.apple == a.id && g.arm == arm).expect("a grasp record");
                assert!(g.inside_workspace, "apple {} grasped outside arm {arm}'s workspace: {g:?}", a.id);
            }
        }
        assert_eq!(w.catcher.len(), r.apples_picked);
    }
}

#[test]
fn letting_go_over_the_belts_shortens_the_pick_cycle_against_reeling_to_the_collar() {
    let belts = run(small_bank_over_belts(), 2).report(0.0);
    let collar = run(small_bank(), 2).report(0.0);
    assert!(belts.apples_picked > 0 && collar.apples_picked > 0);
    assert_eq!(collar.worst_drop_m, 0.0, "no belts, no drops measured");
    // Release is the loaded reel-in: to the canopy face, not the collar.
    let (b, c) = (belts.phase_means_s["release"], collar.phase_means_s["release"]);
    assert!(b < c, "release {b:.2} s over the belts, {c:.2} s to the collar");
    assert!(
        belts.mean_cycle_s < collar.mean_cycle_s,
        "cycle {:.2} s over the belts, {:.2} s to the collar",
        belts.mean_cycle_s,
        collar.mean_cycle_s
    );
}

#[test]
fn the_baseline_picks_most_of_what_is_reachable_on_a_small_row() {
    let r = run(small_bank(), 4).report(0.0);
    assert!(r.picked_share_of_reachable > 0.75, "{r:?}");
}

#[test]
fn garbage_on_the_wire_is_counted_and_dropped() {
    let mut world = World::new(small_bank(), SimOptions { seed: 5, duration_s: None });
    for _ in 0..2000 {
        world.step(&mut |_: &vinebank_sim::World| {});
    }
    world.inject_raw(&Topic::bank(TopicKind::Detections), &[0xFF, 0xFF, 0xFF, 0x01]);
    world.inject_raw(&Topic::bank(TopicKind::Platform), &[]);
    world.inject_raw(&Topic::arm(TopicKind::ArmAssignment, vinebank_msg::ArmId(0)), b"not postcard");
    while !world.done() {
        world.step(&mut |_: &vinebank_sim::World| {});
    }
    let r = world.report(0.0);
    // Each copy is dropped where it arrives: detections at the coordinator
    // and the scene (which takes others' detections), odometry at the
    // coordinator and every agent, the assignment at arm 0.
    assert_eq!(r.malformed_messages, 2 + (1 + r.arms as u64) + 1, "{r:?}");
    assert!(r.apples_picked > 0);
    assert!(world.coordinator.apples().all(|a| a.state.is_final()));
}

#[test]
fn a_run_can_end_early_and_still_closes_every_apple() {
    let mut world = World::new(small_bank(), SimOptions { seed: 6, duration_s: Some(20.0) });
    while !world.done() {
        world.step(&mut |_: &vinebank_sim::World| {});
    }
    assert!((world.time_s - 20.0).abs() < 0.01);
    assert!(world.coordinator.apples().all(|a| a.state.is_final()));
}

#[test]
fn a_continuously_moving_platform_keeps_every_rule() {
    let mut bank = small_bank();
    bank.platform.mode = vinebank_scene::PlatformMode::Continuous;
    bank.platform.speed_mps = 0.02;
    let w = run(bank, 9);
    let r = w.report(0.0);
    assert!(r.apples_picked > 0, "{r:?}");
    assert_eq!((r.double_picks, r.picks_outside_workspace), (0, 0));
    assert!(w.coordinator.apples().all(|a| a.state.is_final()));
}

#[test]
fn an_observer_sees_every_step() {
    let mut world = World::new(small_bank(), SimOptions { seed: 2, duration_s: Some(5.0) });
    let mut steps = 0u32;
    let mut last_t = 0.0;
    let mut monotonic = true;
    let mut obs = |w: &World| {
        steps += 1;
        monotonic &= w.time_s > last_t;
        last_t = w.time_s;
    };
    while !world.done() {
        world.step(&mut obs);
    }
    assert_eq!(steps, 5000);
    assert!(monotonic);
}

proptest::proptest! {
    // Each case is a whole harvest (a few seconds in a debug build).
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 4, failure_persistence: None, ..Default::default() })]

    /// What the plant lived through, not what the agent meant: over whole
    /// harvests of random scenes and platform motions no arm ever burst or
    /// buckled (the plant models both), its pressure never went above the
    /// operating limit, every steering motor stayed in its range and the
    /// rope under its speed limit, and no command needed the agent's limits
    /// to correct it.
    #[test]
    fn no_simulated_harvest_ever_crosses_a_limit(
        seed in 0u64..1_000_000,
        continuous in proptest::bool::ANY,
        speed_mps in 0.01f64..0.05,
        dwell_s in 10.0f64..30.0,
    ) {
        let mut bank = small_bank();
        bank.platform.dwell_s = dwell_s;
        if continuous {
            bank.platform.mode = vinebank_scene::PlatformMode::Continuous;
            bank.platform.speed_mps = speed_mps;
        }
        let limits: Vec<vinebank_agent::SafetyLimits> = bank.arms.iter().map(|a| vinebank_agent::safety_limits(&a.config)).collect();
        let mut world = World::new(bank, SimOptions { seed, duration_s: None });
        let mut crossed: Option<String> = None;
        let mut highest_pa = 0.0f64;
        let mut check = |w: &World| {
            for (arm, lim) in w.arms.iter().zip(&limits) {
                let st = arm.driver.plant().state();
                highest_pa = highest_pa.max(st.pressure_pa);
                let [lo, hi] = lim.steer_motor_range_deg;
                let why = if let Some(f) = &st.fault {
                    Some(format!("the plant faulted: {f}"))
                } else if !(st.pressure_pa.is_finite() && st.pressure_pa <= lim.operating_limit_pa * (1.0 + 1e-9)) {
                    Some(format!("pressure {} Pa above the limit {} Pa", st.pressure_pa, lim.operating_limit_pa))
                } else if let Some(m) = st.steer_motor_deg.iter().find(|d| !(d.is_finite() && **d >= lo - 1e-9 && **d <= hi + 1e-9)) {
                    Some(format!("steering motor at {m} deg outside [{lo}, {hi}]"))
                } else if !(st.rope_speed_mps.is_finite() && st.rope_speed_mps.abs() <= lim.rope_speed_max_mps * (1.0 + 1e-9)) {
                    Some(format!("rope at {} m/s", st.rope_speed_mps))
                } else {
                    None
                };
                if let (Some(why), None) = (why, &crossed) {
                    crossed = Some(format!("arm {} at t = {:.3} s: {why}", arm.agent.arm().0, w.time_s));
                }
            }
        };
        while !world.done() {
            world.step(&mut check);
        }
        proptest::prop_assert_eq!(crossed, None);
        for arm in &world.arms {
            proptest::prop_assert_eq!(arm.agent.limit_faults(), 0, "arm {} needed its limits", arm.agent.arm().0);
        }
        let r = world.report(0.0);
        proptest::prop_assert!(r.apples_picked > 0 && highest_pa > 0.0, "the harvest did something: {r:?}");
    }
}

/// A harvest on the shipped bank (its `best` policy), arm 1's agent process
/// killed at `kill_s`: the world at the end, and each apple the coordinator
/// took back from it with the platform x then.
fn harvest_with_a_dead_arm(seed: u64, kill_s: f64) -> (World, Vec<(vinebank_msg::AppleId, f64)>) {
    let bank = vinebank_config::BankConfig::embedded_default();
    assert_eq!(bank.coordinator.policy, "best");
    let mut world = World::new(bank, SimOptions { seed, duration_s: None });
    let dead = vinebank_msg::ArmId(1);
    world.kill_arm_at(dead, kill_s);
    let mut held: Option<vinebank_msg::AppleId> = None;
    let mut handed_back = Vec::new();
    let mut broken: Option<String> = None;
    let mut watch = |w: &World| {
        let now = w.coordinator.arms().find(|s| s.reach.arm == dead).and_then(|s| s.work.apple);
        if let (Some(a), None) = (held, now)
            && w.dead_arms().contains(&dead)
            && w.coordinator.apple(a).is_some_and(|r| r.state == AppleState::Unassigned)
        {
            handed_back.push((a, w.platform().x_m()));
        }
        held = now;
        if broken.is_none()
            && let Err(e) = w.coordinator.check_invariants()
        {
            broken = Some(format!("t = {:.3} s: {e}", w.time_s));
        }
    };
    while !world.done() {
        world.step(&mut watch);
    }
    assert_eq!(broken, None);
    (world, handed_back)
}

#[test]
fn a_dead_arms_apple_goes_to_an_arm_that_can_still_reach_it_and_no_pick_comes_near_its_body() {
    // Lookahead moves the platform on as soon as nothing is lost: an
    // apple handed back by a dead arm must count as not yet picked.
    // (Seeds and times at which the dead arm's body stood in others' way,
    // and at which it held an apple others could reach later.)
    let mut reachable_after = 0;
    for (seed, kill_s) in [(3, 35.0), (6, 80.0), (2, 50.0), (5, 65.0)] {
        let (w, handed_back) = harvest_with_a_dead_arm(seed, kill_s);
        let r = w.report(0.0);
        assert_eq!(r.dead_arms, vec![1], "seed {seed}");
        assert!(w.coordinator.apples().all(|a| a.state.is_final()), "seed {seed}: the harvest ends with every apple final");
        // Its body stays where it died: no other pick came near it.
        assert_eq!(r.interference_violations, 0, "seed {seed}: {r:?}");
        assert!(
            w.coordinator
                .apples()
                .all(|a| !matches!(a.state, AppleState::Picked { arm } if arm.0 == 1 && a.history.finished_s.is_some_and(|t| t > kill_s))),
            "seed {seed}: a dead arm picked"
        );
        let margin = w.bank.coordinator.min_window_left_m;
        for (apple, x) in handed_back {
            let rec = w.coordinator.apple(apple).expect("a known apple");
            let later = rec.windows.iter().any(|win| win.arm.0 != 1 && win.to_x_m - margin > x && win.from_x_m <= w.bank.platform.end_x_m);
            if later {
                reachable_after += 1;
                assert_ne!(rec.state, AppleState::Expired, "seed {seed}: apple {apple} handed back at x = {x:.2} m with {:?}", rec.windows);
            }
        }
    }
    assert!(reachable_after > 0, "no run handed back an apple another arm could reach: the test checks nothing");
}

#[test]
fn an_arm_dead_in_the_canopy_at_the_rows_end_does_not_keep_the_harvest_from_ending() {
    // The faults suite's small bank, arm 0 killed while extending at the
    // row's last stop: its body stands where others' picks would have been
    // checked along a stretch the parked platform never drives, so every
    // such pick was refused and the harvest waited for ever (seen in
    // `vinebank faults --scenario kill-agent`: 2 trials of 7 timed out).
    let bank = vinebank_config::BankConfig::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/bank-3-small.toml"))
        .expect("config/bank-3-small.toml");
    const CAP_S: f64 = 600.0;
    for kill_s in [4.0, 5.0, 5.25] {
        let mut world = World::new(bank.clone(), SimOptions { seed: 11, duration_s: Some(CAP_S) });
        let dead = vinebank_msg::ArmId(0);
        world.kill_arm_at(dead, kill_s);
        while !world.done() {
            world.step(&mut |_: &World| {});
        }
        let r = world.report(0.0);
        assert_eq!(r.dead_arms, vec![0], "{kill_s}");
        assert!(world.time_s < CAP_S - 1.0, "killed at {kill_s} s: the harvest ran to the {CAP_S} s cap");
        assert!(world.coordinator.apples().all(|a| a.state.is_final()));
        assert_eq!(r.interference_violations, 0, "killed at {kill_s} s: {r:?}");
    }
}
