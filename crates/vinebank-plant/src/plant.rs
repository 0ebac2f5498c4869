//! The arm's state and its integration step.
//!
//! Per step, in order: pressure regulator, steering motors, collar, central
//! rope motor and length, gravity sag, fruit, faults, sensors. First-order
//! dynamics use the exact exponential update, so any positive `dt` is stable.

use crate::fruit::{Fruit, FruitState};
use crate::mocap::Mocap;
use crate::params::PlantParams;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::Serialize;
use vinebank_model::{ArmCommand, ArmFault, ArmPose, ArmSensors};

/// The true state of the simulated arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantState {
    /// Simulated time since the plant was made, s.
    pub time_s: f64,
    /// Arm length, m.
    pub length_m: f64,
    /// Rate of change of the length, m/s.
    pub length_rate_mps: f64,
    /// Central rope motor speed, m/s.
    pub rope_speed_mps: f64,
    /// Arm pressure, Pa.
    pub pressure_pa: f64,
    /// Steering motor angles, degrees.
    pub steer_motor_deg: [f64; 3],
    /// Collar bend vector in the arm's y-z plane, degrees of pitch.
    pub collar_bend_deg: [f64; 2],
    /// Tip position, arm frame, m.
    pub tip_position_m: Vector3<f64>,
    /// Current gravity sag angle, degrees.
    pub sag_deg: f64,
    /// Payload at the tip beyond the mount (gripper and fruit), kg.
    pub payload_kg: f64,
    /// Gripper closure, 0 open .. 1 closed.
    pub gripper_closure: f64,
    /// A latched fault.
    pub fault: Option<ArmFault>,
}

impl PlantState {
    /// The direction the cables hold the body in at the collar, arm frame
    /// (a unit vector): the body leaves the collar along it and gravity
    /// bends it down to the tip.
    #[must_use]
    pub fn collar_direction(&self) -> Vector3<f64> {
        let [by, bz] = self.collar_bend_deg;
        let pitch = (by * by + bz * bz).sqrt();
        // The bend vector's own direction is the rotation: no atan2 needed.
        let (sa, ca) = pitch.to_radians().sin_cos();
        if pitch > 0.0 { Vector3::new(ca, sa * by / pitch, sa * bz / pitch) } else { Vector3::x() }
    }

    /// The body from the collar to the tip as gravity bends it, arm frame.
    #[must_use]
    pub fn body(&self) -> vinebank_model::ArmBody {
        vinebank_model::ArmBody::bent(&Vector3::zeros(), &self.collar_direction(), &self.tip_position_m)
    }

    /// Tip pose (length, pitch, rotation) in the arm frame.
    #[must_use]
    pub fn tip_pose(&self) -> ArmPose {
        ArmPose::from_cartesian(&self.tip_position_m)
    }
}

/// A simulated arm.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    state: PlantState,
    extra_payload_kg: f64,
    fruit: Option<Fruit>,
    mocap: Mocap,
    rng: Pcg64Mcg,
    /// Unit vectors (y, z) of the three cable directions, from the layout.
    motor_dirs: [[f64; 2]; 3],
    /// First-order factors for the last `dt` (the control period rarely changes).
    lags: Lags,
    /// Collar bend, length, pressure and payload at the last tip update.
    tip_key: [f64; 5],
    /// The command under which the arm came to rest, if it is at rest.
    rest: Option<ArmCommand>,
}

/// Per-step change (SI units and degrees) below which every state is
/// considered settled: the arm is at rest and stays so under the same command.
const REST_TOLERANCE: f64 = 1e-9;

/// Relative change below which the tip is not recomputed (far below sensor noise).
const TIP_KEY_TOLERANCE: f64 = 1e-10;

/// `1 - exp(-dt / tau)` for each time constant, cached per `dt`.
#[derive(Debug, Clone, Copy)]
struct Lags {
    dt_s: f64,
    pressure: f64,
    motor: f64,
    collar: f64,
    rope: f64,
}

impl Lags {
    fn for_dt(p: &PlantParams, dt_s: f64) -> Self {
        Self {
            dt_s,
            pressure: lag(dt_s, p.pressure_time_constant_s),
            motor: lag(dt_s, p.steer_motor_time_constant_s),
            collar: lag(dt_s, p.collar_time_constant_s),
            rope: lag(dt_s, p.rope_motor_time_constant_s),
        }
    }
}

impl Plant {
    /// A straight, still arm at `initial_length_m` and `initial_pressure_pa`.
    #[must_use]
    pub fn new(params: PlantParams, initial_length_m: f64, initial_pressure_pa: f64, seed: u64) -> Self {
        let length_m = initial_length_m.clamp(params.length_range_m[0], params.length_range_m[1]);
        let mut plant = Self {
            params,
            state: PlantState {
                time_s: 0.0,
                length_m,
                length_rate_mps: 0.0,
                rope_speed_mps: 0.0,
                pressure_pa: initial_pressure_pa.clamp(0.0, params.supply_pressure_max_pa),
                steer_motor_deg: [0.0; 3],
                collar_bend_deg: [0.0; 2],
                tip_position_m: Vector3::new(length_m, 0.0, 0.0),
                sag_deg: 0.0,
                payload_kg: params.gripper_mass_kg,
                gripper_closure: 0.0,
                fault: None,
            },
            extra_payload_kg: 0.0,
            fruit: None,
            mocap: Mocap::new(params.mocap_rate_hz, params.mocap_latency_s, params.mocap_noise_m),
            rng: Pcg64Mcg::seed_from_u64(seed),
            motor_dirs: std::array::from_fn(|i| {
                let (s, c) = params.layout.motor_direction_deg(i).to_radians().sin_cos();
                [c, s]
            }),
            lags: Lags::for_dt(&params, 0.001),
            tip_key: [f64::NAN; 5],
            rest: None,
        };
        plant.update_tip();
        plant.mocap.advance(0.0, &plant.state.tip_position_m, &mut plant.rng);
        plant
    }

    /// The parameters this plant runs with.
    #[must_use]
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The true state.
    #[must_use]
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Hangs an extra load on the tip (the paper's payload test), kg.
    pub fn set_extra_payload_kg(&mut self, kg: f64) {
        if kg.is_finite() {
            self.extra_payload_kg = kg.max(0.0);
            self.rest = None;
        }
    }

    /// Puts a fruit in the scene near the arm (replacing any other).
    pub fn place_fruit(&mut self, fruit: Fruit) {
        self.fruit = Some(fruit);
        self.rest = None;
    }

    /// The fruit the plant knows about, if any.
    #[must_use]
    pub fn fruit(&self) -> Option<&Fruit> {
        self.fruit.as_ref()
    }

    /// The fruit, to move it (the platform carries the arm past a fixed apple).
    pub fn fruit_mut(&mut self) -> Option<&mut Fruit> {
        self.fruit.as_mut()
    }

    /// Takes the fruit out of the scene.
    pub fn remove_fruit(&mut self) -> Option<Fruit> {
        self.fruit.take()
    }

    /// Clears latched faults (an operator's reset after the cause is gone).
    pub fn clear_fault(&mut self) {
        self.rest = None;
        self.state.fault = None;
    }

    /// Advances the arm by `dt_s` under `cmd`. A non-positive or non-finite
    /// `dt_s` leaves the arm as it is; non-finite command fields hold the
    /// previous value of that actuator.
    pub fn step(&mut self, dt_s: f64, cmd: &ArmCommand) -> &PlantState {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return &self.state;
        }
        // At rest under the same command nothing moves: only time and the tracker.
        if self.rest.as_ref() == Some(cmd) && self.fruit.is_none() {
            self.state.time_s += dt_s;
            self.state.length_rate_mps = 0.0;
            let (tip, rng) = (self.state.tip_position_m, &mut self.rng);
            self.mocap.advance(self.state.time_s, &tip, rng);
            return &self.state;
        }
        let before = self.dynamic_state();
        let p = self.params;
        if self.lags.dt_s != dt_s {
            self.lags = Lags::for_dt(&p, dt_s);
        }
        let lags = self.lags;
        let s = &mut self.state;
        s.time_s += dt_s;

        // Pressure regulator (vents after a burst).
        let set = if matches!(s.fault, Some(ArmFault::Burst { .. })) {
            0.0
        } else if cmd.pressure_setpoint_pa.is_finite() {
            cmd.pressure_setpoint_pa.clamp(0.0, p.supply_pressure_max_pa)
        } else {
            s.pressure_pa
        };
        s.pressure_pa += (set - s.pressure_pa) * lags.pressure;

        // Steering motors: first order towards the set point, speed limited.
        let max_step = p.steer_motor_speed_max_dps * dt_s;
        let a_motor = lags.motor;
        for (angle, &target) in s.steer_motor_deg.iter_mut().zip(cmd.steer_motor_deg.iter()) {
            if target.is_finite() {
                let target = target.clamp(p.steer_motor_range_deg[0], p.steer_motor_range_deg[1]);
                *angle += ((target - *angle) * a_motor).clamp(-max_step, max_step);
            }
        }

        // Collar: follows the vector sum of the cable pulls (slack cables pull nothing).
        let mut pull = [0.0f64; 2];
        for (&angle, dir) in s.steer_motor_deg.iter().zip(&self.motor_dirs) {
            let tension = angle.max(0.0) * p.cable_gain_deg_per_deg;
            pull[0] += tension * dir[0];
            pull[1] += tension * dir[1];
        }
        let pull = capped_bend_deg(pull, p.max_pitch_deg);
        let a_collar = lags.collar;
        s.collar_bend_deg[0] += (pull[0] - s.collar_bend_deg[0]) * a_collar;
        s.collar_bend_deg[1] += (pull[1] - s.collar_bend_deg[1]) * a_collar;

        // Central motor and length: pressure pushes the arm out, the rope holds it back.
        if cmd.rope_speed_mps.is_finite() {
            s.rope_speed_mps += (cmd.rope_speed_mps - s.rope_speed_mps) * lags.rope;
        }
        let rate = if s.rope_speed_mps >= 0.0 {
            s.rope_speed_mps.min(p.extension_speed_limit_mps(s.pressure_pa))
        } else {
            s.rope_speed_mps.max(-p.retraction_speed_limit_mps(s.pressure_pa))
        };
        let new_length = (s.length_m + rate * dt_s).clamp(p.length_range_m[0], p.length_range_m[1]);
        s.length_rate_mps = (new_length - s.length_m) / dt_s;
        s.length_m = new_length;

        // Gripper.
        let closing = if cmd.gripper_closed { 1.0 } else { -1.0 };
        s.gripper_closure = (s.gripper_closure + closing * dt_s / p.gripper_close_time_s.max(1e-6)).clamp(0.0, 1.0);

        self.update_fruit();
        self.update_faults();
        // An arm at rest keeps its tip: skip the geometry when nothing that
        // moves it has changed measurably since the last update.
        let key = [
            self.state.collar_bend_deg[0],
            self.state.collar_bend_deg[1],
            self.state.length_m,
            self.state.pressure_pa,
            self.state.payload_kg,
        ];
        let moved = key.iter().zip(&self.tip_key).any(|(a, b)| b.is_nan() || (a - b).abs() > TIP_KEY_TOLERANCE * (1.0 + b.abs()));
        if moved || self.state.fault.is_some() {
            self.tip_key = key;
            self.update_tip();
        }
        let (tip, rng) = (self.state.tip_position_m, &mut self.rng);
        self.mocap.advance(self.state.time_s, &tip, rng);
        let after = self.dynamic_state();
        let settled = before.iter().zip(&after).all(|(a, b)| (a - b).abs() <= REST_TOLERANCE);
        self.rest = (settled && self.state.fault.is_none() && self.fruit.is_none() && cmd.is_finite()).then_some(*cmd);
        &self.state
    }

    /// Everything that integrates over time, for the rest test.
    fn dynamic_state(&self) -> [f64; 10] {
        let s = &self.state;
        [
            s.pressure_pa,
            s.steer_motor_deg[0],
            s.steer_motor_deg[1],
            s.steer_motor_deg[2],
            s.collar_bend_deg[0],
            s.collar_bend_deg[1],
            s.rope_speed_mps,
            s.length_m,
            s.gripper_closure,
            s.payload_kg,
        ]
    }

    fn tip_mass_kg(&self) -> f64 {
        self.params.tip_mount_mass_kg + self.state.payload_kg
    }

    fn update_tip(&mut self) {
        let p = &self.params;
        let collar = self.state.collar_direction();
        // A buckled arm has lost its stiffness: sag as if unpressurised.
        let pressure = if matches!(self.state.fault, Some(ArmFault::Buckled { .. })) { 0.0 } else { self.state.pressure_pa };
        let sag = p.sag.sag_angle_rad(&collar, self.state.length_m, pressure, self.tip_mass_kg(), &p.gravity_arm);
        let tip_dir = vinebank_model::sag::rotate_towards(&collar, &p.gravity_arm, sag);
        self.state.sag_deg = sag.to_degrees();
        self.state.tip_position_m = tip_dir * self.state.length_m;
    }

    fn update_fruit(&mut self) {
        let closed = self.state.gripper_closure >= 1.0;
        let tip = self.state.tip_position_m;
        let p = self.params;
        let mut fruit_mass = 0.0;
        if let Some(f) = self.fruit.as_mut() {
            let dist = (tip - f.position_m).norm();
            f.state = match f.state {
                FruitState::OnTree if closed && f.graspable && dist <= p.grasp_radius_m => FruitState::GraspedOnStem,
                FruitState::GraspedOnStem if !closed => FruitState::OnTree,
                FruitState::GraspedOnStem if dist >= p.detach_distance_m => FruitState::Held,
                FruitState::Held if !closed => FruitState::Released,
                other => other,
            };
            if f.state == FruitState::Held {
                fruit_mass = f.mass_kg;
                // Off its stem it goes where the gripper goes, and stays
                // where the gripper let go of it.
                f.position_m = tip;
            }
        }
        self.state.payload_kg = p.gripper_mass_kg + self.extra_payload_kg + fruit_mass;
    }

    fn update_faults(&mut self) {
        let p = &self.params;
        let s = &mut self.state;
        if s.fault.is_some() {
            return;
        }
        if s.pressure_pa > p.burst_pressure_pa {
            s.fault = Some(ArmFault::Burst { pressure_pa: s.pressure_pa, limit_pa: p.burst_pressure_pa });
            return;
        }
        let limit_kg = p.payload_limit_kg(s.pressure_pa, s.length_m);
        if s.payload_kg > limit_kg {
            s.fault = Some(ArmFault::Buckled { payload_kg: s.payload_kg, limit_kg });
        }
    }

    /// What the arm's sensors report now: the latest tracker sample, encoders
    /// (quantised), pressure and the gripper's hold.
    #[must_use]
    pub fn sensors(&self) -> ArmSensors {
        let p = &self.params;
        let (tip, fresh) = self.mocap.latest();
        let q = |v: f64, r: f64| if r > 0.0 { round_fast(v / r) * r } else { v };
        let holding = self.state.gripper_closure >= 1.0
            && self.fruit.is_some_and(|f| matches!(f.state, FruitState::GraspedOnStem | FruitState::Held));
        ArmSensors {
            tip_position_m: tip,
            tip_sample_fresh: fresh,
            steer_motor_deg: self.state.steer_motor_deg.map(|a| q(a, p.encoder_resolution_deg)),
            length_m: q(self.state.length_m, p.length_encoder_resolution_m),
            pressure_pa: self.state.pressure_pa,
            gripper_holding: holding,
            fault: self.state.fault,
        }
    }
}

/// Rounds to the nearest integer (ties to even) without a libm call; exact
/// for |x| < 2^51, and larger values are returned as they are (already integral).
fn round_fast(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    if x.abs() < 2_251_799_813_685_248.0 { (x + MAGIC) - MAGIC } else { x }
}

/// Fraction of the way a first-order system with time constant `tau_s`
/// closes its gap in `dt_s`.
fn lag(dt_s: f64, tau_s: f64) -> f64 {
    if tau_s <= 0.0 { 1.0 } else { 1.0 - (-dt_s / tau_s).exp() }
}

/// A bend vector no longer than `cap_deg` (scaled back along itself).
/// Well inside the cap (its square a part in 10^12 below the cap's) the
/// root could not reach the cap, so it is not taken: the same answer as
/// always taking it, without a root and a division on every step.
fn capped_bend_deg(mut pull: [f64; 2], cap_deg: f64) -> [f64; 2] {
    let mag_sq = pull[0] * pull[0] + pull[1] * pull[1];
    if cap_deg <= 0.0 || cap_deg.is_nan() || mag_sq > cap_deg * cap_deg * (1.0 - 1e-12) {
        let mag = mag_sq.sqrt();
        if mag > cap_deg {
            let scale = cap_deg / mag;
            pull[0] *= scale;
            pull[1] *= scale;
        }
    }
    pull
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::test_params;
    use proptest::prelude::*;
    use vinebank_model::units::psi_to_pa;

    /// The cap as it was written first: always the root and the comparison.
    fn capped_by_root(mut pull: [f64; 2], cap_deg: f64) -> [f64; 2] {
        let mag = (pull[0] * pull[0] + pull[1] * pull[1]).sqrt();
        if mag > cap_deg {
            let scale = cap_deg / mag;
            pull[0] *= scale;
            pull[1] *= scale;
        }
        pull
    }

    proptest! {
        /// Skipping the root well inside the cap changes no bit, above all
        /// for bends within a part in 10^11 of the cap, and for a cap of
        /// zero or below.
        #[test]
        fn the_bend_cap_without_a_root_is_the_cap_with_one(
            angle in 0.0f64..std::f64::consts::TAU,
            near in -1e-11f64..1e-11,
            far in 0.0f64..2.0,
            cap_deg in prop_oneof![Just(60.0), Just(0.0), Just(-5.0), 1.0f64..90.0],
            at_the_cap in proptest::bool::ANY,
        ) {
            let scale = if at_the_cap { 1.0 + near } else { far };
            let mag = cap_deg.abs().max(1.0) * scale;
            let pull = [mag * angle.cos(), mag * angle.sin()];
            let fast = capped_bend_deg(pull, cap_deg).map(f64::to_bits);
            prop_assert_eq!(fast, capped_by_root(pull, cap_deg).map(f64::to_bits));
        }
    }

    fn run(plant: &mut Plant, cmd: &ArmCommand, seconds: f64) {
        let n = (seconds / 0.001).round() as usize;
        for _ in 0..n {
            plant.step(0.001, cmd);
        }
    }

    fn cmd(motors: [f64; 3], rope: f64, psi: f64) -> ArmCommand {
        ArmCommand { steer_motor_deg: motors, rope_speed_mps: rope, pressure_setpoint_pa: psi_to_pa(psi), gripper_closed: false }
    }

    #[test]
    fn a_paid_out_cable_pulls_nothing() {
        let mut a = Plant::new(test_params(), 0.8, psi_to_pa(8.0), 1);
        let mut b = Plant::new(test_params(), 0.8, psi_to_pa(8.0), 1);
        run(&mut a, &cmd([200.0, 0.0, 0.0], 0.0, 8.0), 2.0);
        run(&mut b, &cmd([200.0, -80.0, -80.0], 0.0, 8.0), 2.0);
        assert_eq!(a.state().collar_bend_deg, b.state().collar_bend_deg);
    }

    #[test]
    fn pitch_saturates_at_sixty_degrees() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 1);
        run(&mut p, &cmd([720.0, 720.0, 0.0], 0.0, 8.0), 3.0);
        let [y, z] = p.state().collar_bend_deg;
        let collar_pitch = (y * y + z * z).sqrt();
        assert!((collar_pitch - 60.0).abs() < 0.01, "{collar_pitch}");
    }

    #[test]
    fn direction_is_the_true_vector_sum_not_the_linear_blend() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 1);
        run(&mut p, &cmd([200.0, 100.0, 0.0], 0.0, 8.0), 3.0);
        let [y, z] = p.state().collar_bend_deg;
        let rot = z.atan2(y).to_degrees();
        // Vector sum: atan2(100 sin120, 200 + 100 cos120) = 30 deg; the paper's blend says 40.
        assert!((rot - 30.0).abs() < 0.1, "{rot}");
    }

    #[test]
    fn over_the_fabric_limit_it_bursts() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 1);
        run(&mut p, &cmd([0.0; 3], 0.0, 19.5), 3.0);
        assert!(matches!(p.state().fault, Some(ArmFault::Burst { .. })));
    }

    #[test]
    fn an_overload_buckles_the_arm() {
        let mut p = Plant::new(test_params(), 1.2, psi_to_pa(10.0), 1);
        p.set_extra_payload_kg(1.3);
        run(&mut p, &cmd([0.0; 3], 0.0, 10.0), 0.1);
        assert_eq!(p.state().fault, None);
        p.set_extra_payload_kg(1.5);
        run(&mut p, &cmd([0.0; 3], 0.0, 10.0), 0.1);
        assert!(matches!(p.state().fault, Some(ArmFault::Buckled { .. })));
    }

    #[test]
    fn same_seed_same_run_other_seed_other_noise() {
        let mut a = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 7);
        let mut b = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 7);
        let mut c = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 8);
        let k = cmd([100.0, 50.0, 0.0], 0.1, 8.0);
        run(&mut a, &k, 1.0);
        run(&mut b, &k, 1.0);
        run(&mut c, &k, 1.0);
        assert_eq!(a.sensors(), b.sensors());
        assert_ne!(a.sensors().tip_position_m, c.sensors().tip_position_m);
    }

    #[test]
    fn an_arm_at_rest_stays_put_keeps_tracking_and_wakes_on_a_new_command() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(5.0), 1);
        let hold = cmd([0.0; 3], 0.0, 5.0);
        run(&mut p, &hold, 6.0);
        let rested = *p.state();
        let mut fresh = 0;
        for _ in 0..1000 {
            p.step(0.001, &hold);
            fresh += usize::from(p.sensors().tip_sample_fresh);
        }
        assert!((119..=121).contains(&fresh), "the tracker must keep sampling at rest: {fresh}");
        assert_eq!(p.state().tip_position_m, rested.tip_position_m);
        assert!((p.state().time_s - rested.time_s - 1.0).abs() < 1e-9);
        run(&mut p, &cmd([200.0, 0.0, 0.0], 0.0, 5.0), 1.0);
        assert!(p.state().tip_position_m.y > rested.tip_position_m.y + 0.05, "a new command must move the arm");
    }

    #[test]
    fn the_tracker_runs_at_its_rate_with_its_latency() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 1);
        let mut fresh = 0;
        let k = cmd([0.0; 3], 0.0, 8.0);
        for _ in 0..1000 {
            p.step(0.001, &k);
            fresh += usize::from(p.sensors().tip_sample_fresh);
        }
        assert!((119..=121).contains(&fresh), "{fresh} samples in 1 s");
    }

    #[test]
    fn a_fruit_is_grasped_detached_and_released() {
        let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 1);
        let at = p.state().tip_position_m;
        p.place_fruit(Fruit::on_tree(at, 0.2));
        let mut k = cmd([0.0; 3], 0.0, 8.0);
        k.gripper_closed = true;
        run(&mut p, &k, 0.3);
        assert!(p.sensors().gripper_holding);
        assert_eq!(p.fruit().unwrap().state, FruitState::GraspedOnStem);
        k.rope_speed_mps = -0.2;
        run(&mut p, &k, 0.5);
        assert_eq!(p.fruit().unwrap().state, FruitState::Held);
        assert!((p.state().payload_kg - 0.2).abs() < 1e-12);
        assert!(
            (p.fruit().unwrap().position_m - p.state().tip_position_m).norm() < 0.001,
            "a held fruit is at the tip (as of the last step)"
        );
        let let_go_at = p.state().tip_position_m;
        k.gripper_closed = false;
        run(&mut p, &k, 0.3);
        assert_eq!(p.fruit().unwrap().state, FruitState::Released);
        assert_eq!(p.state().payload_kg, 0.0);
        assert!((p.fruit().unwrap().position_m - let_go_at).norm() < 0.01, "it fell from where it was let go");
        assert!((p.fruit().unwrap().position_m - at).norm() > 0.05, "not from where it hung");
    }

    proptest! {
        #[test]
        fn hostile_commands_never_make_the_state_non_finite(
            steps in proptest::collection::vec((any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>()), 1..60),
        ) {
            let mut p = Plant::new(test_params(), 0.5, psi_to_pa(8.0), 3);
            for (a, b, c, rope, pr, dt) in steps {
                let s = *p.step(dt.abs().min(0.5), &cmd([a, b, c], rope, pr / 6894.757));
                prop_assert!(s.tip_position_m.iter().all(|v| v.is_finite()));
                prop_assert!(s.length_m.is_finite() && s.pressure_pa.is_finite());
                prop_assert!(s.steer_motor_deg.iter().all(|v| v.is_finite()));
            }
        }
    }
}
