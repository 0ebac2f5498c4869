#![allow(missing_docs)] // criterion_group! generates an undocumented function
//! One arm's control step: plant + controllers + pick sequencer.
//! Baseline in the same run: the plant step alone.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vinebank_config::ArmConfig;
use vinebank_lab::ArmRig;
use vinebank_model::{ArmCommand, ArmPose};
use vinebank_plant::Fruit;

fn bench(c: &mut Criterion) {
    let config = ArmConfig::embedded_default();
    let target = ArmPose { length_m: 0.9, pitch_deg: 25.0, rotation_deg: 60.0 };
    let mut rig = ArmRig::new(&config, 1);
    c.bench_function("arm control step (plant + controllers + sequencer)", |b| {
        b.iter(|| {
            if rig.sequencer.phase() == vinebank_control::PickPhase::Idle {
                rig.plant.place_fruit(Fruit::on_tree(target.to_cartesian(), 0.2));
                let _ = rig.start_pick(target);
            }
            black_box(rig.step_pick())
        });
    });
    let mut rig = ArmRig::new(&config, 1);
    // A moving arm: the cable set points sweep back and forth.
    let mut i = 0u32;
    c.bench_function("plant step alone (baseline, arm moving)", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let sweep = f64::from(i % 2000) * 0.2;
            let cmd =
                ArmCommand { steer_motor_deg: [100.0 + sweep, 400.0 - sweep, 0.0], rope_speed_mps: 0.0, ..ArmCommand::relaxed(55_000.0) };
            black_box(*rig.plant.step(0.001, black_box(&cmd)))
        });
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default();
    targets = bench
}
criterion_main!(benches);
