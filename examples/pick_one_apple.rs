//! One arm picks one apple: the pick sequencer driving the controllers and
//! the simulated plant, printing each phase as it starts.
//!
//! `cargo run -p vinebank-examples --example pick_one_apple`

use vinebank_config::ArmConfig;
use vinebank_lab::ArmRig;
use vinebank_model::ArmPose;
use vinebank_plant::Fruit;

fn main() {
    let mut config = ArmConfig::embedded_default();
    config.tip.gripper_mass_kg = 0.45; // the soft gripper the paper leaves for later
    let apple = ArmPose { length_m: 0.95, pitch_deg: 25.0, rotation_deg: 100.0 };
    let mut rig = ArmRig::new(&config, 42);
    rig.plant.place_fruit(Fruit::on_tree(apple.to_cartesian(), 0.22));
    rig.start_pick(apple).expect("idle arm");
    let mut last = None;
    loop {
        let (phase, outcome) = rig.step_pick();
        if last != Some(phase) {
            println!("{:6.3} s  {phase:?}", rig.plant.state().time_s);
            last = Some(phase);
        }
        if let Some(o) = outcome {
            println!("{:6.3} s  outcome: {o:?}", rig.plant.state().time_s);
            break;
        }
    }
}
