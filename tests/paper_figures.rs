//! The paper's figures, measured by running the simulated plant.

use nalgebra::{Unit, Vector3};
use vinebank_config::ArmConfig;
use vinebank_lab::spec;
use vinebank_model::GravityConditions;
use vinebank_model::units::psi_to_pa;

fn config() -> ArmConfig {
    ArmConfig::embedded_default()
}

fn within(measured: f64, paper: f64, share: f64) -> bool {
    (measured - paper).abs() <= share * paper.abs()
}

#[test]
fn extension_speed_at_8_psi_is_the_papers_within_10_percent() {
    let v = spec::extension_speed_mps(&config(), 8.0).expect("measured");
    assert!(within(v, 0.27, 0.10), "{v} m/s");
}

#[test]
fn retraction_speed_at_3_psi_is_the_papers_within_10_percent() {
    let v = spec::retraction_speed_mps(&config(), 3.0).expect("measured");
    assert!(within(v, 0.25, 0.10), "{v} m/s");
}

#[test]
fn extension_is_faster_at_higher_pressure_and_retraction_slower() {
    let c = config();
    assert!(spec::extension_speed_mps(&c, 9.0).unwrap() > spec::extension_speed_mps(&c, 5.0).unwrap());
    assert!(spec::retraction_speed_mps(&c, 8.0).unwrap() < spec::retraction_speed_mps(&c, 3.0).unwrap());
}

#[test]
fn k_is_the_papers_and_independent_of_pressure_and_length() {
    let grid = spec::k_grid(&config(), &[3.0, 6.0, 9.0], &[0.4, 0.8, 1.2]);
    let ks: Vec<f64> = grid.iter().map(|(p, l, k)| k.unwrap_or_else(|| panic!("no fit at {p} psi, {l} m"))).collect();
    let mean = ks.iter().sum::<f64>() / ks.len() as f64;
    assert!(within(mean, 0.104, 0.10), "mean k {mean}");
    for (p, l, k) in &grid {
        let k = k.unwrap();
        assert!(within(k, mean, 0.10), "k = {k} at {p} psi, {l} m differs from the mean {mean} by more than 10 %");
        assert!(within(k, 0.104, 0.10), "k = {k} at {p} psi, {l} m");
    }
}

#[test]
fn payload_limit_is_linear_in_pressure_and_the_papers_at_10_psi() {
    let c = config();
    let at10 = spec::payload_limit_kg(&c, 10.0, 1.2).expect("buckles");
    assert!(within(at10, 1.4, 0.10), "{at10} kg");
    let per_psi: Vec<f64> = [4.0, 6.0, 8.0, 10.0].iter().map(|&p| spec::payload_limit_kg(&c, p, 1.2).unwrap() / p).collect();
    for w in per_psi.windows(2) {
        assert!(within(w[1], w[0], 0.03), "payload per psi not constant: {per_psi:?}");
    }
    // Shorter arms carry more.
    assert!(spec::payload_limit_kg(&c, 8.0, 0.8).unwrap() > spec::payload_limit_kg(&c, 8.0, 1.2).unwrap());
}

#[test]
fn the_unreachable_band_is_within_5_degrees_of_the_papers() {
    let sweep = spec::rotation_sweep(&config(), 1.12, 3.0, spec::BAND_PITCH_DEG, 2.0, 2.5);
    let (lo, hi) = sweep.widest().expect("a band");
    assert!(
        (lo - -33.0).abs() <= 5.0 && (hi - 0.0).abs() <= 5.0,
        "band [{lo}, {hi}) vs the paper's [-33, 0); all: {:?}",
        sweep.unheld_arcs
    );
}

#[test]
fn elsewhere_the_model_alone_is_biased_but_the_loop_removes_it() {
    let c = config();
    let bias = spec::feedforward_rotation_bias_deg(&c, 1.12, 3.0, 30.0).unwrap();
    assert!(bias > 2.0, "the model alone should show a gravity bias, got {bias} deg");
    let sweep = spec::rotation_sweep(&c, 1.12, 3.0, 30.0, 10.0, 3.0);
    // Mid-sector rotations of S1 and S2 are held in closed loop.
    for rot in [45.0, 75.0, 165.0, 195.0] {
        assert!(!sweep.unheld_arcs.iter().any(|(lo, hi)| rot >= *lo && rot < *hi), "{rot} not held: {:?}", sweep.unheld_arcs);
    }
}

#[test]
fn feedforward_settles_faster_and_closer_than_pid_alone() {
    let c = config();
    let targets = vinebank_lab::step_response::comparison_targets();
    assert!(targets.len() >= 8);
    // The targets are spread over the workspace and all held at the operating pressure.
    let g = GravityConditions {
        pressure_pa: c.operating_pressure_pa(),
        tip_mass_kg: c.tip.mount_mass_kg + c.tip.gripper_mass_kg,
        gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
        sag: c.sag(),
        layout: c.layout(),
    };
    let mut sectors = std::collections::HashSet::new();
    for t in &targets {
        c.workspace().check(&t.to_cartesian(), Some(&g)).unwrap_or_else(|e| panic!("{t:?}: {e}"));
        sectors.insert(vinebank_model::Sector::of_relative_rotation(t.rotation_deg));
    }
    assert_eq!(sectors.len(), 3, "targets in every sector");
    let (with_ff, without) = spec::feedforward_comparison(&c);
    assert!(with_ff.mean_settling_time_s < without.mean_settling_time_s, "{with_ff:?} vs {without:?}");
    assert!(with_ff.mean_steady_state_error_m < without.mean_steady_state_error_m, "{with_ff:?} vs {without:?}");
    let _ = psi_to_pa(0.0);
}

#[test]
fn the_arm_bursts_above_the_fabric_limit_and_not_below() {
    let c = config();
    let burst = spec::burst_pressure_psi(&c).expect("bursts");
    assert!(burst > 18.0 && burst < 18.5, "{burst} psi");
}

#[test]
fn a_whole_pick_of_a_reachable_fruit_succeeds() {
    let c = config();
    let (reach, cycle) = spec::pick_times_s(&c, vinebank_model::ArmPose { length_m: 0.9, pitch_deg: 25.0, rotation_deg: 60.0 });
    let (reach, cycle) = (reach.expect("reached"), cycle.expect("picked"));
    assert!(reach < cycle && cycle < 20.0, "reach {reach} s, cycle {cycle} s");
}

#[test]
fn the_harvest_steering_grows_to_a_fruit_about_as_fast_as_the_arm_can_grow() {
    // Emergent: nothing was fitted to the time in Extend. The harvest
    // steering (vector-sum inverse, integral band) reaches every target
    // within a quarter of the growth time alone (plus the steering's last
    // tenth of a second); the paper's PID with the gravity feedforward alone
    // winds its integrators up while aiming and works them off at the end.
    let c = config();
    let targets = spec::extend_targets();
    let growth: f64 = targets.iter().map(|t| spec::growth_time_s(&c, *t)).sum();
    let time = |s: spec::Steering| -> Vec<f64> {
        targets.iter().map(|t| spec::extend_time_s(&c, *t, s).unwrap_or_else(|| panic!("{s:?} never reached {t:?}"))).collect()
    };
    let working: f64 = time(spec::Steering::Working).iter().sum();
    let paper: f64 = time(spec::Steering::PaperWithGravity).iter().sum();
    let n = targets.len() as f64;
    assert!(working / n <= 1.25 * growth / n + 0.1, "harvest steering {:.2} s, growth alone {:.2} s", working / n, growth / n);
    assert!(paper >= 1.3 * working, "paper's PID {:.2} s vs harvest steering {:.2} s", paper / n, working / n);
}
