//! Watch a harvest from outside through the simulation's observer hook:
//! print every arm's pick phase changes for the first simulated minute.
//! The Rerun view plugs in here the same way (see `record_harvest`).
//!
//! `cargo run -p vinebank-examples --example observe_harvest`

use vinebank_config::BankConfig;
use vinebank_control::PickPhase;
use vinebank_sim::{SimOptions, World};

fn main() {
    let mut world = World::new(BankConfig::embedded_default(), SimOptions { seed: 1, duration_s: Some(60.0) });
    let mut last = vec![PickPhase::Idle; world.arms.len()];
    let mut observer = |w: &World| {
        for (arm, seen) in w.arms.iter().zip(last.iter_mut()) {
            let phase = arm.agent.phase();
            if phase != *seen {
                let apple = arm.agent.current_apple().map_or("-".to_owned(), |a| a.to_string());
                println!("{:7.3} s  platform x {:6.3} m  arm {} {phase:?} (apple {apple})", w.time_s, w.platform().x_m(), arm.agent.arm());
                *seen = phase;
            }
        }
    };
    while !world.done() {
        world.step(&mut observer);
    }
    let r = world.report(0.0);
    println!("after {:.0} s: {} picked, {} detected", r.sim_duration_s, r.apples_picked, r.apples_detected);
}
