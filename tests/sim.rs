//! One-process harvests for the tests: a short row, and a run to the end
//! that checks the apple book's invariants after every step.

use vinebank_config::BankConfig;
use vinebank_sim::{SimOptions, World};

/// The default bank on a short row (2.7 m, 14 apples per tree, 20 s stops),
/// so a whole run takes well under a second in release.
#[must_use]
pub fn small_bank() -> BankConfig {
    let mut b = BankConfig::embedded_default();
    b.orchard.row_length_m = 2.7;
    b.orchard.apples_per_tree = 14.0;
    b.platform.end_x_m = 4.2;
    b.platform.dwell_s = 20.0;
    b
}

/// Runs `bank` with `seed` to the end, checking `Coordinator::check_invariants`
/// after every step.
///
/// # Panics
/// If the apple book broke a rule at any step.
#[must_use]
pub fn run_checked(bank: BankConfig, seed: u64) -> World {
    let mut world = World::new(bank, SimOptions { seed, duration_s: None });
    let mut broken: Option<String> = None;
    let mut check = |w: &World| {
        if broken.is_none()
            && let Err(e) = w.coordinator.check_invariants()
        {
            broken = Some(format!("t = {:.3} s: {e}", w.time_s));
        }
    };
    while !world.done() {
        world.step(&mut check);
    }
    assert_eq!(broken, None, "the apple book broke a rule");
    world
}
