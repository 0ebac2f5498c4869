//! Planning across arms: every policy keeps the coordinator's rules, the
//! pick-time bound is a bound for what the simulated arm does, the phases
//! partition each pick, and the look-ahead policy drives the platform.

use vinebank_config::BankConfig;
use vinebank_sim::{Report, World};

/// The tests' short row, planned by `policy`.
fn small_bank(policy: &str) -> BankConfig {
    let mut b = vinebank_tests::sim::small_bank();
    b.coordinator.policy = policy.to_owned();
    b
}

/// Runs to the end (the apple book checked at every step) and reports.
fn run(bank: BankConfig, seed: u64) -> (World, Report) {
    let world = vinebank_tests::sim::run_checked(bank, seed);
    let r = world.report(0.0);
    (world, r)
}

#[test]
fn every_policy_keeps_the_rules_and_stays_under_its_bounds() {
    for policy in ["greedy", "hungarian", "lookahead"] {
        for seed in [11, 12] {
            let (w, r) = run(small_bank(policy), seed);
            let at = format!("{policy}, seed {seed}");
            assert_eq!(r.policy, policy, "{at}");
            assert!(r.apples_picked > 10, "{at}: {r:?}");
            assert!(w.coordinator.apples().all(|a| a.state.is_final()), "{at}: an apple is not final");
            assert_eq!(r.double_picks, 0, "{at}");
            assert_eq!(r.picks_outside_workspace, 0, "{at}");
            assert_eq!(r.interference_violations, 0, "{at}: arms touched (closest {:.3} m)", r.closest_bodies_m);
            assert!(r.apples_pickable <= r.apples_reachable, "{at}");
            assert!(
                r.apples_picked_pickable <= r.upper_bound_apples,
                "{at}: picked {} pickable apples, above the bound {}",
                r.apples_picked_pickable,
                r.upper_bound_apples
            );
            assert!(r.apples_picked_pickable <= r.apples_picked && r.gap_to_bound >= 0.0, "{at}");
            assert!(r.upper_bound_apples <= r.apples_pickable, "{at}");
            assert!(r.apples_per_hour <= r.upper_bound_apples_per_hour, "{at}: {} /h above the bound", r.apples_per_hour);
            assert!(
                r.least_time_s > 0.0 && r.last_pick_s >= r.least_time_s,
                "{at}: the last pick at {:.1} s, before the time bound {:.1} s",
                r.last_pick_s,
                r.least_time_s
            );
            assert!(r.grasp_attempts as usize >= r.apples_picked, "{at}: every pick closed the gripper at least once");
        }
    }
}

/// The shipped 8-arm bank, its own row and fruit, planned by `best`.
fn bank_8() -> BankConfig {
    BankConfig::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/bank-8.toml")).expect("bank-8.toml")
}

#[test]
fn neighbours_keep_clear_of_each_others_sagging_and_drooping_bodies() {
    // Seed 302: two neighbours whose reaches cross one above the other in
    // plan view. With the body rule blind to the fruit's droop while it is
    // reeled in, the lower arm grew into the upper one's drooping body (39
    // ticks of violation, 5.6 cm between centre lines).
    let bank = bank_8();
    let gap_m = bank.coordinator.interference_gap_m;
    assert!(gap_m > 0.0 && gap_m < 0.25, "the rule works closer than the old straight-reach one: {gap_m} m");
    let (_, r) = run(bank, 302);
    assert!(r.apples_picked > 200, "{r:?}");
    assert_eq!(r.interference_violations, 0, "arms touched (closest {:.3} m)", r.closest_bodies_m);
}

#[test]
fn the_physical_bound_is_never_beaten_and_the_phases_partition_each_pick() {
    let (w, r) = run(small_bank("greedy"), 13);
    let mut picks = 0;
    for slot in w.coordinator.arms() {
        if slot.tally.bounded_picks == 0 {
            continue;
        }
        picks += slot.tally.bounded_picks;
        // Every simulated pick took at least its bound (the plant's own speed laws at the best pressure).
        assert!(
            slot.tally.bound_ratio_min >= 1.0,
            "arm {}: a pick beat its physical bound ({:.3})",
            slot.reach.arm,
            slot.tally.bound_ratio_min
        );
        // The sum of the phase times is the whole cycle (timed picks are the picked ones).
        assert_eq!(slot.tally.timed_picks, slot.tally.picks);
        let phases: f64 = slot.tally.phase_sum_s.iter().sum();
        assert!(
            (phases - slot.tally.pick_cycle_sum_s).abs() < 1e-6 * slot.tally.pick_cycle_sum_s.max(1.0),
            "arm {}: {phases} vs {}",
            slot.reach.arm,
            slot.tally.pick_cycle_sum_s
        );
    }
    assert!(picks > 10, "{r:?}");
    let means: f64 = r.phase_means_s.values().sum();
    assert!((means - r.mean_cycle_s).abs() < 1e-6, "phase means {means} vs mean cycle {}", r.mean_cycle_s);
    assert!(r.mean_cycle_bound_ratio >= 1.0 && r.mean_cycle_bound_ratio < 3.0, "{}", r.mean_cycle_bound_ratio);
    for name in vinebank_msg::PHASE_NAMES {
        assert!(r.phase_means_s.contains_key(name), "{name}");
    }
}

#[test]
fn the_look_ahead_policy_leaves_stops_early_and_picks_faster_without_losing_apples() {
    let (_, greedy) = run(small_bank("greedy"), 14);
    let (_, ahead) = run(small_bank("lookahead"), 14);
    assert_eq!(greedy.stops_left_early, 0, "greedy keeps the configured dwell");
    assert!(ahead.stops_left_early > 0, "{ahead:?}");
    assert!(ahead.sim_duration_s < greedy.sim_duration_s, "{} vs {}", ahead.sim_duration_s, greedy.sim_duration_s);
    assert!(ahead.apples_per_hour > 1.1 * greedy.apples_per_hour, "{} vs {}", ahead.apples_per_hour, greedy.apples_per_hour);
    assert!(ahead.apples_picked + 2 >= greedy.apples_picked, "{} vs {}", ahead.apples_picked, greedy.apples_picked);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 6, ..proptest::prelude::ProptestConfig::default() })]

    /// Random scenes (seed, fruit load, platform mode) and policies: no run
    /// picks more pickable apples than the count bound, faster than the
    /// rate bound, or its last pickable apple sooner than the time bound.
    #[test]
    fn no_run_beats_a_bound(seed in 1_000u64..100_000, policy in 0usize..3, load in 8.0f64..40.0, continuous in proptest::bool::ANY) {
        let mut bank = small_bank(["greedy", "hungarian", "lookahead"][policy]);
        bank.orchard.apples_per_tree = load;
        if continuous {
            bank.platform.mode = vinebank_scene::PlatformMode::Continuous;
            bank.platform.speed_mps = 0.03;
        }
        let (_, r) = run(bank, seed);
        proptest::prop_assert!(r.apples_picked_pickable <= r.upper_bound_apples, "{r:?}");
        proptest::prop_assert!(r.apples_per_hour <= r.upper_bound_apples_per_hour, "{r:?}");
        proptest::prop_assert!(r.last_pick_s >= r.least_time_s, "last pick {} s, bound {} s", r.last_pick_s, r.least_time_s);
    }
}
