//! The paper's specification (docs/reference/arm-figures.md) beside what the simulated
//! arm measures. Every `simulated` figure comes from running the plant, but
//! not every one is a finding: some are a calibrated input read back (the
//! plant was fitted to give exactly that figure), and only the others
//! emerge from the model. Each row says which ([`FigureKind`]).

use crate::fit;
use crate::rig::ArmRig;
use crate::step_response::{self, StepResponseOptions};
use serde::Serialize;
use vinebank_config::ArmConfig;
use vinebank_control::{ArmSetpoint, PickOutcome};
use vinebank_model::angles::{short_way_deg, wrap_360};
use vinebank_model::units::{pa_to_psi, psi_to_pa};
use vinebank_model::workspace::arcs_of;
use vinebank_model::{ArmCommand, ArmMount, ArmPose};
use vinebank_plant::{Fruit, Plant};

/// A value in the table: a number, a range, or words.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Figure {
    /// A number.
    Number(f64),
    /// `[low, high]`.
    Range([f64; 2]),
    /// Several ranges.
    Ranges(Vec<[f64; 2]>),
    /// A statement.
    Text(String),
    /// Not measured (the measurement failed).
    Missing,
}

/// Whether a simulated figure can tell anything about the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureKind {
    /// A calibrated input read back: the plant's parameters were fitted to
    /// this very figure, so agreeing with the paper proves only that the
    /// measurement reads the parameter right.
    Calibrated,
    /// Emerges from the simulation: nothing was fitted to it.
    Emergent,
}

/// One row of `vinebank spec`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecRow {
    /// What is measured.
    pub name: String,
    /// Calibrated input read back, or emergent.
    pub kind: FigureKind,
    /// The paper's figure.
    pub paper: Figure,
    /// The simulated arm's figure.
    pub simulated: Figure,
    /// Unit of both.
    pub unit: String,
}

fn row(name: &str, paper: Figure, simulated: Figure, unit: &str) -> SpecRow {
    SpecRow { name: name.into(), kind: FigureKind::Emergent, paper, simulated, unit: unit.into() }
}

/// A row whose figure is a calibrated input read back.
fn calibrated(name: &str, paper: Figure, simulated: Figure, unit: &str) -> SpecRow {
    SpecRow { kind: FigureKind::Calibrated, ..row(name, paper, simulated, unit) }
}

fn num(v: Option<f64>) -> Figure {
    v.filter(|x| x.is_finite()).map_or(Figure::Missing, Figure::Number)
}

const DT: f64 = 0.001;

fn plant(config: &ArmConfig, length_m: f64, pressure_psi: f64) -> Plant {
    Plant::new(vinebank_plant::PlantParams::from_arm_config(config, &ArmMount::default()), length_m, psi_to_pa(pressure_psi), 11)
}

fn hold(psi: f64) -> ArmCommand {
    ArmCommand::relaxed(psi_to_pa(psi))
}

/// Extension speed at a pressure: rope paid out at full speed, mean rate
/// between 0.3 m and 0.9 m.
#[must_use]
pub fn extension_speed_mps(config: &ArmConfig, pressure_psi: f64) -> Option<f64> {
    let mut p = plant(config, 0.05, pressure_psi);
    let cmd = ArmCommand { rope_speed_mps: config.control.max_rope_speed_mps, ..hold(pressure_psi) };
    timed_travel(&mut p, &cmd, 0.3, 0.9)
}

/// Retraction speed at a pressure: rope reeled in at full speed, mean rate
/// between 0.9 m and 0.3 m.
#[must_use]
pub fn retraction_speed_mps(config: &ArmConfig, pressure_psi: f64) -> Option<f64> {
    let mut p = plant(config, config.geometry.length_max_m, pressure_psi);
    let cmd = ArmCommand { rope_speed_mps: -config.control.max_rope_speed_mps, ..hold(pressure_psi) };
    timed_travel(&mut p, &cmd, 0.9, 0.3)
}

fn timed_travel(p: &mut Plant, cmd: &ArmCommand, from_m: f64, to_m: f64) -> Option<f64> {
    let (mut t_from, mut t_to) = (None, None);
    let passed = |l: f64, mark: f64| if to_m > from_m { l >= mark } else { l <= mark };
    for _ in 0..60_000 {
        let s = p.step(DT, cmd);
        if t_from.is_none() && passed(s.length_m, from_m) {
            t_from = Some(s.time_s);
        }
        if passed(s.length_m, to_m) {
            t_to = Some(s.time_s);
            break;
        }
    }
    let (a, b) = (t_from?, t_to?);
    (b > a).then(|| (to_m - from_m).abs() / (b - a))
}

/// Longest arm the plant grows to at a pressure, m.
#[must_use]
pub fn max_length_m(config: &ArmConfig, pressure_psi: f64) -> f64 {
    let mut p = plant(config, 0.3, pressure_psi);
    let cmd = ArmCommand { rope_speed_mps: config.control.max_rope_speed_mps, ..hold(pressure_psi) };
    for _ in 0..20_000 {
        p.step(DT, &cmd);
    }
    p.state().length_m
}

/// The collar's steering limit: every cable of one sector pulled to the end of travel.
#[must_use]
pub fn max_pitch_deg(config: &ArmConfig) -> f64 {
    let mut p = plant(config, 0.8, 8.0);
    let top = config.steering_motors.range_deg[1];
    let cmd = ArmCommand { steer_motor_deg: [top, top, 0.0], ..hold(8.0) };
    for _ in 0..5_000 {
        p.step(DT, &cmd);
    }
    let [y, z] = p.state().collar_bend_deg;
    (y * y + z * z).sqrt()
}

/// k from the paper's single-cable sweep at one pressure and length: motor 1
/// pulled in steps, the arm's swing angle in the cable's (horizontal) plane
/// read from the tip tracker after each step settles, and the slope of swing
/// angle against encoder angle fitted through the origin (tared at rest).
#[must_use]
pub fn fit_k(config: &ArmConfig, pressure_psi: f64, length_m: f64) -> Option<f64> {
    let mut p = plant(config, length_m, pressure_psi);
    let swing = |p: &Plant| p.sensors().tip_position_m.map(|t| t.y.atan2(t.x).to_degrees());
    let settle = |p: &mut Plant, cmd: &ArmCommand| {
        for _ in 0..800 {
            p.step(DT, cmd);
        }
        // Average the tracker over 0.2 s.
        let (mut sum, mut n) = (0.0, 0);
        for _ in 0..200 {
            p.step(DT, cmd);
            if p.sensors().tip_sample_fresh
                && let Some(a) = swing(p)
            {
                sum += a;
                n += 1;
            }
        }
        (n > 0).then(|| sum / n as f64)
    };
    let rest = settle(&mut p, &hold(pressure_psi))?;
    let mut points = Vec::new();
    for step in 1..=8 {
        let phi = 50.0 * f64::from(step);
        let cmd = ArmCommand { steer_motor_deg: [phi, 0.0, 0.0], ..hold(pressure_psi) };
        let angle = settle(&mut p, &cmd)?;
        points.push((p.sensors().steer_motor_deg[0], angle - rest));
    }
    fit::slope_through_origin(&points)
}

/// k fitted at every pressure and length given.
#[must_use]
pub fn k_grid(config: &ArmConfig, pressures_psi: &[f64], lengths_m: &[f64]) -> Vec<(f64, f64, Option<f64>)> {
    let mut out = Vec::new();
    for &psi in pressures_psi {
        for &len in lengths_m {
            out.push((psi, len, fit_k(config, psi, len)));
        }
    }
    out
}

/// Largest payload the arm holds at a pressure and length before buckling,
/// loaded in 10 g steps.
#[must_use]
pub fn payload_limit_kg(config: &ArmConfig, pressure_psi: f64, length_m: f64) -> Option<f64> {
    let mut p = plant(config, length_m, pressure_psi);
    let base = config.tip.gripper_mass_kg;
    let mut held = None;
    for i in 0..=500 {
        let extra = 0.01 * f64::from(i);
        p.set_extra_payload_kg(extra);
        for _ in 0..20 {
            p.step(DT, &hold(pressure_psi));
        }
        if p.state().fault.is_some() {
            return held;
        }
        held = Some(base + extra);
    }
    None
}

/// Pressure at which the fabric bursts, ramping the set point up 0.1 psi at a time.
#[must_use]
pub fn burst_pressure_psi(config: &ArmConfig) -> Option<f64> {
    let mut p = plant(config, 0.5, 8.0);
    for i in 0..200 {
        let psi = 8.0 + 0.1 * f64::from(i);
        for _ in 0..2000 {
            p.step(DT, &hold(psi));
            if p.state().fault.is_some() {
                return Some(pa_to_psi(p.state().pressure_pa));
            }
        }
    }
    None
}

/// Result of the rotation sweep of the paper's controller.
#[derive(Debug, Clone, PartialEq)]
pub struct RotationSweep {
    /// Arcs of target rotation that were not held, `[low, high)`, degrees.
    pub unheld_arcs: Vec<(f64, f64)>,
    /// Step of the sweep, degrees.
    pub step_deg: f64,
}

impl RotationSweep {
    /// The widest arc not held.
    #[must_use]
    pub fn widest(&self) -> Option<(f64, f64)> {
        self.unheld_arcs.iter().copied().max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
    }
}

/// The paper's circle test in closed loop: the paper's controller (PID +
/// feedforward, the target's sector) holds the arm at `length_m`,
/// `pressure_psi` and `pitch_deg` while the target rotation steps round the
/// circle; a rotation counts as held when, after `settle_s`, the mean pitch
/// and rotation errors over the last 0.3 s are both under 2 degrees.
#[must_use]
pub fn rotation_sweep(config: &ArmConfig, length_m: f64, pressure_psi: f64, pitch_deg: f64, step_deg: f64, settle_s: f64) -> RotationSweep {
    let mut rig = ArmRig::with_start(config, 5, length_m, psi_to_pa(pressure_psi));
    let n = (360.0 / step_deg).round() as usize;
    let settle_steps = (settle_s / rig.dt_s()).round() as usize;
    let window = (0.3 / rig.dt_s()).round() as usize;
    let mut unheld = vec![false; n];
    for (i, flag) in unheld.iter_mut().enumerate() {
        let rotation = wrap_360(step_deg * i as f64 + step_deg / 2.0);
        let pose = ArmPose { length_m, pitch_deg, rotation_deg: rotation };
        let sp = ArmSetpoint { pose, pressure_pa: psi_to_pa(pressure_psi), gripper_closed: false };
        let (mut e_rot, mut e_pitch) = (0.0, 0.0);
        // The first target starts from the straight arm: give it time to get there.
        let steps = if i == 0 { 3 * settle_steps } else { settle_steps };
        for k in 0..steps {
            let s = rig.step_to(&sp);
            if k + window >= steps {
                e_rot += short_way_deg(s.tip_pose().rotation_deg, rotation).abs();
                e_pitch += (s.tip_pose().pitch_deg - pitch_deg).abs();
            }
        }
        let w = window.max(1) as f64;
        *flag = e_rot / w > 2.0 || e_pitch / w > 2.0;
    }
    RotationSweep { unheld_arcs: arcs_of(&unheld, step_deg), step_deg }
}

/// Mean absolute rotation error of the feedforward alone (no feedback) over
/// rotations the scheme holds (S1 and S2), at a length, pressure and pitch:
/// the paper's "bias against the model" (gravity plus the linear blend).
#[must_use]
pub fn feedforward_rotation_bias_deg(config: &ArmConfig, length_m: f64, pressure_psi: f64, pitch_deg: f64) -> Option<f64> {
    let model = config.model();
    let (mut sum, mut n) = (0.0, 0);
    for rotation in (20..=100).step_by(10).chain((140..=220).step_by(10)) {
        let rotation = f64::from(rotation);
        let mut p = plant(config, length_m, pressure_psi);
        let phi = model.inverse(pitch_deg, rotation).ok()?.phi_deg;
        let cmd = ArmCommand { steer_motor_deg: phi, ..hold(pressure_psi) };
        for _ in 0..3000 {
            p.step(DT, &cmd);
        }
        let tip = p.state().tip_pose();
        sum += short_way_deg(rotation, tip.rotation_deg).abs();
        n += 1;
    }
    (n > 0).then(|| sum / f64::from(n))
}

/// Mean figures of the feedforward comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// Mean settling time over targets that settled, s.
    pub mean_settling_time_s: f64,
    /// How many targets settled.
    pub settled: usize,
    /// Mean steady-state tip error, m.
    pub mean_steady_state_error_m: f64,
    /// Targets run.
    pub targets: usize,
}

/// Runs every comparison target with and without feedforward (same gains)
/// at the operating pressure. Returns (with, without).
#[must_use]
pub fn feedforward_comparison(config: &ArmConfig) -> (ControllerSummary, ControllerSummary) {
    let targets = step_response::comparison_targets();
    let summarise = |ff: bool| {
        let mut settle = Vec::new();
        let mut settled = 0;
        let mut sse = 0.0;
        for t in &targets {
            let mut o = StepResponseOptions::new(config, t.to_cartesian());
            o.feedforward = ff;
            o.sample_every = 0;
            let r = step_response::run(config, &o);
            // A target that never settles counts as the whole run.
            if r.settling_time_s.is_some() {
                settled += 1;
            }
            settle.push(r.settling_time_s.unwrap_or(o.duration_s));
            sse += r.steady_state_error_m;
        }
        ControllerSummary {
            mean_settling_time_s: settle.iter().sum::<f64>() / settle.len().max(1) as f64,
            settled,
            mean_steady_state_error_m: sse / targets.len() as f64,
            targets: targets.len(),
        }
    };
    (summarise(true), summarise(false))
}

/// One pick of a fruit at `target`: time until the tip is at the fruit, and
/// until the fruit is in the catcher and the arm is home.
#[must_use]
pub fn pick_times_s(config: &ArmConfig, target: ArmPose) -> (Option<f64>, Option<f64>) {
    let mut rig = ArmRig::new(config, 3);
    rig.plant.place_fruit(Fruit::on_tree(target.to_cartesian(), 0.2));
    if rig.start_pick(target).is_err() {
        return (None, None);
    }
    let mut reached = None;
    for _ in 0..60_000 {
        let (phase, outcome) = rig.step_pick();
        if reached.is_none() && phase == vinebank_control::PickPhase::Grasp {
            reached = Some(rig.plant.state().time_s);
        }
        if let Some(o) = outcome {
            return (reached, (o == PickOutcome::Picked).then(|| rig.plant.state().time_s));
        }
    }
    (reached, None)
}

/// One pick of a fruit at `target` by a harvest arm (the 0.45 kg gripper)
/// over catching belts under the default bank (`config/bank-4.toml`, its
/// arm 0's mount, with [`vinebank_config::BELTS_UNDER_THE_ROWS`]): seconds from the start of the reach until the arm is
/// free for its next pick (the fruit let go over the belt and the gripper
/// open), and how far the fruit fell, m. `None` when it was not picked.
#[must_use]
pub fn pick_cycle_over_belt_s(config: &ArmConfig, target: ArmPose) -> Option<(f64, f64)> {
    let mut bank = vinebank_config::BankConfig::embedded_default();
    bank.catcher = Some(vinebank_config::BELTS_UNDER_THE_ROWS);
    let arm = bank.arms.first()?;
    let mut config = config.clone();
    config.tip.gripper_mass_kg = config.tip.gripper_mass_kg.max(HARVEST_GRIPPER_KG);
    let planner = vinebank_model::ReleasePlanner {
        mount: arm.mount,
        catcher: bank.catcher()?,
        workspace: config.workspace(),
        speeds: config.pick_time_model(),
        payload_kg: config.tip.gripper_mass_kg + config.tip.fruit_mass_max_kg,
    };
    let mut rig = ArmRig::new(&config, 3);
    rig.sequencer = rig.sequencer.clone().with_catcher(planner);
    rig.plant.place_fruit(Fruit::on_tree(target.to_cartesian(), 0.2));
    rig.start_pick(target).ok()?;
    let started = rig.plant.state().time_s;
    for _ in 0..60_000 {
        let (_, outcome) = rig.step_pick();
        if let Some(o) = outcome {
            let fell_from = rig.plant.fruit().map(|f| arm.mount.to_platform(&f.position_m))?;
            let drop_m = planner.catcher.drop_at_m(&fell_from)?;
            return (o == PickOutcome::Picked).then(|| (rig.plant.state().time_s - started, drop_m));
        }
    }
    None
}

/// Targets over the three sectors, the canopy's lengths and pitches, for
/// the time a pick spends growing to its fruit.
#[must_use]
pub fn extend_targets() -> Vec<ArmPose> {
    [(0.8, 25.0, 40.0), (0.7, 15.0, 200.0), (0.9, 35.0, 300.0), (0.75, 30.0, 100.0), (0.85, 20.0, 160.0), (0.65, 40.0, 260.0)]
        .into_iter()
        .map(|(length_m, pitch_deg, rotation_deg)| ArmPose { length_m, pitch_deg, rotation_deg })
        .collect()
}

/// How the steering of [`extend_time_s`] is fed forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Steering {
    /// The paper's PID and eq. 2, with the gravity feedforward only.
    PaperWithGravity,
    /// What a harvest arm runs (`ArmControllerParams::working_arm`): as configured.
    Working,
}

/// Seconds a pick of a fruit at `target` spends in Extend (from the end of
/// aiming until the tip is within the reach tolerance), carrying the harvest
/// gripper (0.45 kg) on a level mount; `None` if it never gets there.
#[must_use]
pub fn extend_time_s(config: &ArmConfig, target: ArmPose, steering: Steering) -> Option<f64> {
    let mut config = config.clone();
    config.tip.gripper_mass_kg = config.tip.gripper_mass_kg.max(HARVEST_GRIPPER_KG);
    if steering == Steering::PaperWithGravity {
        config.control.vector_sum_feedforward = false;
        config.control.integral_band_deg = None;
    }
    let mut rig = ArmRig::new(&config, 3);
    rig.controller =
        vinebank_control::ArmController::new(vinebank_control::ArmControllerParams::working_arm(&config, &ArmMount::default()));
    rig.plant.place_fruit(Fruit::on_tree(target.to_cartesian(), 0.2));
    rig.start_pick(target).ok()?;
    let mut started = None;
    for _ in 0..20_000 {
        let (phase, _) = rig.step_pick();
        let now = rig.plant.state().time_s;
        match phase {
            vinebank_control::PickPhase::Extend if started.is_none() => started = Some(now),
            vinebank_control::PickPhase::Grasp => return started.map(|t| now - t),
            vinebank_control::PickPhase::Retract => return None,
            _ => {}
        }
    }
    None
}

/// The growth alone of [`extend_time_s`]: from home to the target's length
/// at the extension speed of the operating limit, s.
#[must_use]
pub fn growth_time_s(config: &ArmConfig, target: ArmPose) -> f64 {
    let speed = extension_speed_mps(config, config.pressure.operating_limit_psi).unwrap_or(f64::NAN).min(config.control.max_rope_speed_mps);
    (target.length_m - config.sequencer.home_length_m).max(0.0) / speed
}

/// The whole table.
#[must_use]
pub fn spec_table(config: &ArmConfig) -> Vec<SpecRow> {
    use Figure::{Number, Range, Text};
    let mut rows = vec![
        calibrated("arm length (max)", Number(1.2), Number(max_length_m(config, 8.0)), "m"),
        calibrated("steering limit (pitch)", Number(60.0), Number(max_pitch_deg(config)), "deg"),
        calibrated("extension speed at 8 psi", Number(0.27), num(extension_speed_mps(config, 8.0)), "m/s"),
        calibrated("retraction speed at 3 psi", Number(0.25), num(retraction_speed_mps(config, 3.0)), "m/s"),
        row("extension speed at 5 psi", Text("not reported".into()), num(extension_speed_mps(config, 5.0)), "m/s"),
        row("retraction speed at 8 psi", Text("not reported".into()), num(retraction_speed_mps(config, 8.0)), "m/s"),
    ];
    let mut loaded = config.clone();
    loaded.tip.gripper_mass_kg = HARVEST_GRIPPER_KG;
    rows.push(row("extension speed at 8 psi, 0.45 kg gripper", Text("not reported".into()), num(extension_speed_mps(&loaded, 8.0)), "m/s"));
    rows.push(row(
        "retraction speed at 8 psi, 0.45 kg gripper",
        Text("not reported".into()),
        num(retraction_speed_mps(&loaded, 8.0)),
        "m/s",
    ));

    let grid = k_grid(config, &K_PRESSURES_PSI, &K_LENGTHS_M);
    let ks: Vec<f64> = grid.iter().filter_map(|g| g.2).collect();
    let k_mean = (!ks.is_empty()).then(|| ks.iter().sum::<f64>() / ks.len() as f64);
    rows.push(calibrated("model coefficient k (mean of 3..9 psi x 0.4..1.2 m)", Number(0.104), num(k_mean), "deg/deg"));
    let spread = k_mean.map(|m| {
        let (lo, hi) = ks.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), k| (a.min(*k), b.max(*k)));
        100.0 * (hi - lo) / m
    });
    rows.push(row("k spread over 3..9 psi and 0.4..1.2 m", Text("independent of pressure and length".into()), num(spread), "%"));

    rows.push(calibrated("payload at 1.2 m and 10 psi", Number(1.4), num(payload_limit_kg(config, 10.0, 1.2)), "kg"));
    let payload_points: Vec<(f64, f64)> =
        [4.0, 6.0, 8.0, 10.0].iter().filter_map(|&psi| payload_limit_kg(config, psi, 1.2).map(|kg| (psi, kg))).collect();
    let linear = fit::line(&payload_points);
    rows.push(row(
        "payload vs pressure, slope (R^2 of a line)",
        Text("linear in pressure".into()),
        linear.map_or(Figure::Missing, |(a, _, r2)| Text(format!("{a:.4} kg/psi, R^2 = {r2:.4}"))),
        "kg/psi",
    ));
    rows.push(calibrated("fabric safe limit (burst)", Number(18.0), num(burst_pressure_psi(config)), "psi"));

    let sweep = rotation_sweep(config, 1.12, 3.0, BAND_PITCH_DEG, 2.0, 2.5);
    // The sag stiffness was fitted to this band.
    rows.push(calibrated(
        "rotation band not reached at 1.12 m, 3 psi (30 deg pitch)",
        Range([-33.0, 0.0]),
        sweep.widest().map_or(Figure::Missing, |(lo, hi)| Range([lo, hi])),
        "deg",
    ));
    let widest = sweep.widest();
    let others: Vec<[f64; 2]> = sweep.unheld_arcs.iter().filter(|a| Some(**a) != widest).map(|(lo, hi)| [*lo, *hi]).collect();
    rows.push(row("other rotation bands not held there", Text("not reported".into()), Figure::Ranges(others), "deg"));
    rows.push(row(
        "mean |rotation bias| of the model alone at 1.12 m, 3 psi",
        Text("bias against the model".into()),
        num(feedforward_rotation_bias_deg(config, 1.12, 3.0, BAND_PITCH_DEG)),
        "deg",
    ));

    let (with_ff, without_ff) = feedforward_comparison(config);
    rows.push(row(
        &format!("settling time, PID + feedforward (mean of {} targets, {} settled)", with_ff.targets, with_ff.settled),
        Text("shorter than PID alone".into()),
        Number(with_ff.mean_settling_time_s),
        "s",
    ));
    rows.push(row(
        &format!("settling time, PID alone (same gains, {} settled)", without_ff.settled),
        Text("longer".into()),
        Number(without_ff.mean_settling_time_s),
        "s",
    ));
    rows.push(row(
        "steady-state error, PID + feedforward",
        Text("smaller than PID alone".into()),
        Number(with_ff.mean_steady_state_error_m),
        "m",
    ));
    rows.push(row("steady-state error, PID alone", Text("larger".into()), Number(without_ff.mean_steady_state_error_m), "m"));

    let targets = extend_targets();
    let mean = |steering: Steering| {
        let t: Option<Vec<f64>> = targets.iter().map(|t| extend_time_s(config, *t, steering)).collect();
        t.map(|t| t.iter().sum::<f64>() / t.len() as f64)
    };
    let growth = targets.iter().map(|t| growth_time_s(config, *t)).sum::<f64>() / targets.len() as f64;
    rows.push(row(
        &format!("time growing to a fruit, harvest steering (mean of {}; growth alone {growth:.2} s)", targets.len()),
        Text("not reported".into()),
        num(mean(Steering::Working)),
        "s",
    ));
    rows.push(row(
        "time growing to a fruit, paper's PID with gravity feedforward only",
        Text("not reported".into()),
        num(mean(Steering::PaperWithGravity)),
        "s",
    ));

    let target = ArmPose { length_m: 0.9, pitch_deg: 25.0, rotation_deg: 60.0 };
    let (reach, cycle) = pick_times_s(config, target);
    rows.push(row("time to reach a fruit 0.9 m out (from home)", Text("-".into()), num(reach), "s"));
    // The paper's 2 s is a whole-pick target.
    rows.push(row("whole pick cycle (reach, grasp, detach, reel to the collar, home)", Number(2.0), num(cycle), "s"));
    // The paper's platform drops each fruit onto a catcher below the arm right after picking.
    let over_belt = pick_cycle_over_belt_s(config, BELT_TARGET);
    rows.push(row(
        &format!(
            "whole pick cycle over a belt (reach, grasp, detach, let go within {:.2} m of the padding; 0.45 kg gripper)",
            over_belt.map_or(f64::NAN, |(_, d)| d)
        ),
        Number(2.0),
        num(over_belt.map(|(t, _)| t)),
        "s",
    ));
    rows
}

/// The fruit of the whole-cycle row over a belt: 0.9 m out, 25 deg to the
/// side and a little up (arm frame of a level arm facing the canopy).
pub const BELT_TARGET: ArmPose = ArmPose { length_m: 0.9, pitch_deg: 25.0, rotation_deg: 60.0 };

/// The harvest's soft gripper (the banks' `arm_overrides`), kg.
pub const HARVEST_GRIPPER_KG: f64 = 0.45;

/// Pressures of the k sweep, psi.
pub const K_PRESSURES_PSI: [f64; 3] = [3.0, 6.0, 9.0];
/// Lengths of the k sweep, m.
pub const K_LENGTHS_M: [f64; 3] = [0.4, 0.8, 1.2];
/// Pitch of the rotation-band circle, degrees.
pub const BAND_PITCH_DEG: f64 = 30.0;
