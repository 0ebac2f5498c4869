//! The planner's gravity band (the model crate's workspace check) agrees with
//! the simulated arm, and the band is a limit of the cable scheme, not of physics.

use nalgebra::{Matrix2, Unit, Vector2, Vector3};
use vinebank_config::ArmConfig;
use vinebank_lab::spec;
use vinebank_model::units::psi_to_pa;
use vinebank_model::{ArmCommand, ArmMount, ArmPose, GravityConditions, OutOfReach};
use vinebank_plant::Plant;

fn conditions(c: &ArmConfig, psi: f64) -> GravityConditions {
    GravityConditions {
        pressure_pa: psi_to_pa(psi),
        tip_mass_kg: c.tip.mount_mass_kg + c.tip.gripper_mass_kg,
        gravity_arm: Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)),
        sag: c.sag(),
        layout: c.layout(),
    }
}

#[test]
fn workspace_band_matches_the_closed_loop_band() {
    let c = ArmConfig::embedded_default();
    let predicted = c.workspace().gravity_bands(30.0, 1.12, &conditions(&c, 3.0));
    let measured = spec::rotation_sweep(&c, 1.12, 3.0, 30.0, 2.0, 2.5);
    assert_eq!(predicted.len(), measured.unheld_arcs.len(), "{predicted:?} vs {:?}", measured.unheld_arcs);
    for (p, m) in predicted.iter().zip(&measured.unheld_arcs) {
        assert!((p.0 - m.0).abs() <= 4.0 && (p.1 - m.1).abs() <= 4.0, "{predicted:?} vs {:?}", measured.unheld_arcs);
    }
}

#[test]
fn the_check_explains_a_target_in_the_band() {
    let c = ArmConfig::embedded_default();
    let target = ArmPose { length_m: 1.12, pitch_deg: 30.0, rotation_deg: 345.0 }.to_cartesian();
    let e = c.workspace().check(&target, Some(&conditions(&c, 3.0))).unwrap_err();
    assert!(matches!(e, OutOfReach::GravityBand { sector: 3, .. }), "{e:?}");
    assert!(e.to_string().contains("gravity band"), "{e}");
    // At the operating pressure the arm is stiffer and the same point is held.
    assert!(c.workspace().check(&target, Some(&conditions(&c, 9.0))).is_ok());
}

#[test]
fn cables_of_another_sector_can_still_lift_the_arm_into_the_band() {
    let c = ArmConfig::embedded_default();
    let g = conditions(&c, 3.0);
    let target = ArmPose { length_m: 1.12, pitch_deg: 30.0, rotation_deg: 345.0 };
    let collar = c.workspace().collar_pose_for(&target, &g);
    assert!(collar.rotation_deg > 0.0 && collar.rotation_deg < 120.0, "the collar must sit in S1: {collar:?}");
    // Solve the true vector sum for motors 1 and 2 (S1's cables) that hold this collar.
    let k = c.kinematics.cable_gain_deg_per_deg;
    let (s, co) = collar.rotation_deg.to_radians().sin_cos();
    let bend = Vector2::new(collar.pitch_deg * co, collar.pitch_deg * s);
    let u2 = 120f64.to_radians();
    let m = Matrix2::new(k, k * u2.cos(), 0.0, k * u2.sin());
    let phi = m.try_inverse().unwrap() * bend;
    assert!(phi.x > 0.0 && phi.y > 0.0);
    let mut plant = Plant::new(vinebank_plant::PlantParams::from_arm_config(&c, &ArmMount::default()), 1.12, psi_to_pa(3.0), 1);
    let cmd = ArmCommand { steer_motor_deg: [phi.x, phi.y, 0.0], ..ArmCommand::relaxed(psi_to_pa(3.0)) };
    for _ in 0..4000 {
        plant.step(0.001, &cmd);
    }
    let tip = plant.state().tip_pose();
    let err = vinebank_model::angles::short_way_deg(tip.rotation_deg, 345.0);
    assert!(err.abs() < 1.5 && (tip.pitch_deg - 30.0).abs() < 1.5, "{tip:?}");
}
