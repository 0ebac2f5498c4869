//! The paper's position-control experiment for one target: the same PID
//! gains with and without the model feedforward.
//!
//! `cargo run -p vinebank-examples --example feedforward`

use vinebank_config::ArmConfig;
use vinebank_lab::step_response::{self, StepResponseOptions};
use vinebank_model::ArmPose;

fn main() {
    let config = ArmConfig::embedded_default();
    let target = ArmPose { length_m: 0.9, pitch_deg: 30.0, rotation_deg: 70.0 };
    println!("target: {target:?}");
    for feedforward in [true, false] {
        let mut opts = StepResponseOptions::new(&config, target.to_cartesian());
        opts.feedforward = feedforward;
        let r = step_response::run(&config, &opts);
        let settle = r.settling_time_s.map_or("never".to_owned(), |t| format!("{t:.2} s"));
        println!(
            "feedforward {:5}: settles {settle:>8}, steady-state error {:.1} mm, rotation error {:.2} deg",
            feedforward,
            r.steady_state_error_m * 1000.0,
            r.steady_state_error_rotation_deg
        );
    }
}
