//! Calibration of a real (or emulated) arm, sans-IO: the paper's sweeps as
//! a state machine that turns sensors and tracker samples into set points,
//! and the fits of what they measured.
//!
//! * Speed against pressure: the arm grows with the rope let out faster
//!   than it can evert, at several pressures; the encoder's length rate is
//!   the eversion speed, a line in pressure above a threshold
//!   (`length_drive.extension_speed_per_psi_mps`, `eversion_threshold_psi`).
//! * Pitch against motor angle at several pressures and lengths: one motor
//!   pulled at a time, the tracker's tip at rest; `k` (the cable gain, the
//!   paper's model's `kinematics.model_k_deg_per_deg`) and the sag model's
//!   stiffness (`gravity.bending_stiffness_nm_per_rad_per_psi`) fitted
//!   together to the tip directions.
//!
//! The caller (`vinebank calibrate`) runs it at the link rate: each period
//! it hands in the sensors and any fresh tracker sample, and sends the
//! command it gets back, until [`Calibration::update`] returns `None`.

use crate::fit::line;
use crate::tuning::{
    MOVE_TIMEOUT_S, PITCH_MOTOR_DEG, PITCH_MOTORS, PITCH_POSES, PITCH_SETTLE_S, PITCH_WINDOW_S, SPEED_GROW_S, SPEED_PRESSURE_S, SPEED_PSI,
    SPEED_WINDOW_S,
};
use nalgebra::{Unit, Vector3};
use vinebank_config::ArmConfig;
use vinebank_model::units::psi_to_pa;
use vinebank_model::{ArmCommand, ArmFault, ArmMount, ArmSensors, EncoderTipModel, SagModel};

/// One step of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    /// Reach `length_m` with the motors slack, at `psi`.
    MoveTo { length_m: f64, psi: f64 },
    /// Hold at `psi`, rope still, for `for_s`.
    Hold { psi: f64, for_s: f64 },
    /// Grow with the rope let out fast at `psi`, reading the eversion speed.
    Grow { psi: f64 },
    /// Pull `motor` to `deg` at `psi` and read the tip at rest.
    Pitch { motor: usize, deg: f64, psi: f64 },
}

/// A pitch probe's reading: the mean encoder readings and tracker tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchProbe {
    /// Steering motor encoders, degrees.
    pub motor_deg: [f64; 3],
    /// Length, m.
    pub length_m: f64,
    /// Pressure, Pa.
    pub pressure_pa: f64,
    /// Tracker's tip (arm frame, m).
    pub tip_m: Vector3<f64>,
}

/// What the sweeps found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFit {
    /// The cable gain (the paper's k), deg of pitch per deg of motor.
    pub k_deg_per_deg: f64,
    /// The sag model's bending stiffness, N*m/rad/psi.
    pub bending_stiffness_nm_per_rad_per_psi: f64,
    /// RMS of the tip-direction residuals of that fit, degrees.
    pub pitch_rms_deg: f64,
    /// Pitch probes used.
    pub pitch_probes: usize,
    /// Eversion speed per psi above the threshold, m/s/psi.
    pub extension_speed_per_psi_mps: f64,
    /// Eversion threshold, psi.
    pub eversion_threshold_psi: f64,
    /// R^2 of the speed line.
    pub speed_r2: f64,
    /// (psi, m/s) measured.
    pub speeds: Vec<(f64, f64)>,
}

/// Why calibration could not finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// The arm did not reach a length in time.
    #[error("the arm did not reach {length_m:.2} m within {MOVE_TIMEOUT_S} s (at {at_m:.3} m)")]
    MoveTimedOut {
        /// Target.
        length_m: f64,
        /// Where it was.
        at_m: f64,
    },
    /// A pitch probe had no tracker sample: calibration needs a tracker.
    #[error("no tracker sample during a pitch probe: calibration needs the tip from a tracker")]
    NoTracker,
    /// The arm's sensors report a fault.
    #[error("the arm reports a fault")]
    Fault(#[source] ArmFault),
    /// Too few readings to fit.
    #[error("too few readings to fit {0}")]
    TooFew(&'static str),
}

/// The calibration run: its plan, where it is, what it read.
#[derive(Debug, Clone)]
pub struct Calibration {
    config: ArmConfig,
    mount: ArmMount,
    plan: Vec<Step>,
    at: usize,
    step_start_s: Option<f64>,
    window: Vec<(f64, ArmSensors, Option<Vector3<f64>>)>,
    speeds: Vec<(f64, f64)>,
    probes: Vec<PitchProbe>,
    error: Option<CalibrationError>,
}

impl Calibration {
    /// The sweeps for an arm of `config` on `mount` (the masses, the
    /// density, the layout and the limits come from the config).
    #[must_use]
    pub fn new(config: &ArmConfig, mount: &ArmMount) -> Self {
        let mut plan = vec![Step::Hold { psi: 8.0, for_s: 1.0 }];
        for psi in SPEED_PSI {
            plan.push(Step::MoveTo { length_m: 0.35, psi: 8.0 });
            plan.push(Step::Hold { psi, for_s: SPEED_PRESSURE_S });
            plan.push(Step::Grow { psi });
        }
        for (length_m, psi) in PITCH_POSES {
            for motor in PITCH_MOTORS {
                for deg in PITCH_MOTOR_DEG {
                    plan.push(Step::MoveTo { length_m, psi });
                    plan.push(Step::Pitch { motor, deg, psi });
                }
            }
        }
        plan.push(Step::MoveTo { length_m: config.length_drive.initial_length_m.max(0.3), psi: 8.0 });
        Self {
            config: config.clone(),
            mount: *mount,
            plan,
            at: 0,
            step_start_s: None,
            window: Vec::new(),
            speeds: Vec::new(),
            probes: Vec::new(),
            error: None,
        }
    }

    /// How far through the plan, 0..1.
    #[must_use]
    pub fn progress(&self) -> f64 {
        self.at as f64 / self.plan.len() as f64
    }

    fn next(&mut self) {
        self.at += 1;
        self.step_start_s = None;
        self.window.clear();
    }

    fn command(&self, psi: f64) -> ArmCommand {
        let limit = vinebank_control::ArmControllerParams::from_arm_config(&self.config).operating_pressure_max_pa;
        ArmCommand {
            steer_motor_deg: [0.0; 3],
            rope_speed_mps: 0.0,
            pressure_setpoint_pa: psi_to_pa(psi).min(limit),
            gripper_closed: false,
        }
    }

    /// One period at `now_s`: the sensors and a fresh tracker sample (if
    /// one came); the command to send, or None when the run is over (see
    /// [`Calibration::finish`]).
    pub fn update(&mut self, now_s: f64, sensors: &ArmSensors, tip: Option<Vector3<f64>>) -> Option<ArmCommand> {
        if self.error.is_some() {
            return None;
        }
        if let Some(f) = sensors.fault {
            self.error = Some(CalibrationError::Fault(f));
            return None;
        }
        let step = *self.plan.get(self.at)?;
        let start = *self.step_start_s.get_or_insert(now_s);
        let t = now_s - start;
        let max_rope = vinebank_control::ArmControllerParams::from_arm_config(&self.config).max_rope_speed_mps;
        match step {
            Step::Hold { psi, for_s } => {
                if t >= for_s {
                    self.next();
                }
                Some(self.command(psi))
            }
            Step::MoveTo { length_m, psi } => {
                let err = length_m - sensors.length_m;
                if err.abs() < 0.004 {
                    self.next();
                    return Some(self.command(psi));
                }
                if t > MOVE_TIMEOUT_S {
                    self.error = Some(CalibrationError::MoveTimedOut { length_m, at_m: sensors.length_m });
                    return None;
                }
                Some(ArmCommand { rope_speed_mps: (3.0 * err).clamp(-0.2, 0.2), ..self.command(psi) })
            }
            Step::Grow { psi } => {
                if t >= SPEED_GROW_S - SPEED_WINDOW_S {
                    self.window.push((now_s, *sensors, None));
                }
                if t >= SPEED_GROW_S {
                    let pts: Vec<(f64, f64)> = self.window.iter().map(|(t, s, _)| (*t, s.length_m)).collect();
                    if let Some((v, _, _)) = line(&pts) {
                        self.speeds.push((psi, v));
                    }
                    self.next();
                    return Some(self.command(psi));
                }
                Some(ArmCommand { rope_speed_mps: max_rope, ..self.command(psi) })
            }
            Step::Pitch { motor, deg, psi } => {
                if t >= PITCH_SETTLE_S {
                    self.window.push((now_s, *sensors, tip));
                }
                if t >= PITCH_SETTLE_S + PITCH_WINDOW_S {
                    let tips: Vec<Vector3<f64>> = self.window.iter().filter_map(|(_, _, tip)| *tip).collect();
                    if tips.is_empty() {
                        self.error = Some(CalibrationError::NoTracker);
                        return None;
                    }
                    let n = self.window.len() as f64;
                    let mean = |f: &dyn Fn(&ArmSensors) -> f64| self.window.iter().map(|(_, s, _)| f(s)).sum::<f64>() / n;
                    self.probes.push(PitchProbe {
                        motor_deg: [mean(&|s| s.steer_motor_deg[0]), mean(&|s| s.steer_motor_deg[1]), mean(&|s| s.steer_motor_deg[2])],
                        length_m: mean(&|s| s.length_m),
                        pressure_pa: mean(&|s| s.pressure_pa),
                        tip_m: tips.iter().sum::<Vector3<f64>>() / tips.len() as f64,
                    });
                    self.next();
                    return Some(self.command(psi));
                }
                let mut c = self.command(psi);
                c.steer_motor_deg[motor] = deg;
                Some(c)
            }
        }
    }

    /// The fits of what the run read.
    ///
    /// # Errors
    /// Why the run stopped, or too few readings.
    pub fn finish(&self) -> Result<CalibrationFit, CalibrationError> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        let (a, b, speed_r2) = line(&self.speeds).filter(|_| self.speeds.len() >= 2).ok_or(CalibrationError::TooFew("the speed line"))?;
        if self.probes.len() < 4 {
            return Err(CalibrationError::TooFew("k and the sag stiffness"));
        }
        let (k, stiffness, rms) = fit_k_and_stiffness(&self.config, &self.mount, &self.probes);
        Ok(CalibrationFit {
            k_deg_per_deg: k,
            bending_stiffness_nm_per_rad_per_psi: stiffness,
            pitch_rms_deg: rms,
            pitch_probes: self.probes.len(),
            extension_speed_per_psi_mps: a,
            eversion_threshold_psi: if a > 0.0 { -b / a } else { f64::NAN },
            speed_r2,
            speeds: self.speeds.clone(),
        })
    }
}

fn tip_model(config: &ArmConfig, mount: &ArmMount, k: f64, stiffness: f64) -> EncoderTipModel {
    let mut m = config.encoder_tip_model(mount);
    m.cable_gain_deg_per_deg = k;
    m.sag = Some(SagModel { bending_stiffness_nm_per_rad_per_psi: stiffness, ..config.sag() });
    m
}

/// RMS angle between the model's tip directions and the tracker's, degrees.
fn residual_deg(model: &EncoderTipModel, probes: &[PitchProbe]) -> f64 {
    let sum: f64 = probes
        .iter()
        .map(|p| match model.tip_m(p.motor_deg, p.length_m, p.pressure_pa, false) {
            Some(pred) => {
                let (a, b) = (Unit::new_normalize(pred), Unit::new_normalize(p.tip_m));
                a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees().powi(2)
            }
            None => 1e6,
        })
        .sum();
    (sum / probes.len() as f64).sqrt()
}

/// Least squares over (k, stiffness): a coarse grid (stiffness on a log
/// scale), then two finer grids around the best.
fn fit_k_and_stiffness(config: &ArmConfig, mount: &ArmMount, probes: &[PitchProbe]) -> (f64, f64, f64) {
    let (mut k_lo, mut k_hi) = (0.02, 0.4);
    let (mut s_lo, mut s_hi) = (0.2f64.ln(), 50.0f64.ln());
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for _ in 0..4 {
        const N: usize = 24;
        for i in 0..=N {
            let k = k_lo + (k_hi - k_lo) * i as f64 / N as f64;
            for j in 0..=N {
                let s = (s_lo + (s_hi - s_lo) * j as f64 / N as f64).exp();
                let r = residual_deg(&tip_model(config, mount, k, s), probes);
                if r < best.0 {
                    best = (r, k, s.ln());
                }
            }
        }
        let (dk, ds) = ((k_hi - k_lo) / N as f64 * 2.0, (s_hi - s_lo) / N as f64 * 2.0);
        (k_lo, k_hi) = ((best.1 - dk).max(1e-3), best.1 + dk);
        (s_lo, s_hi) = (best.2 - ds, best.2 + ds);
    }
    (best.1, best.2.exp(), best.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole run against the firmware emulator's core through the
    /// serial protocol, in memory: an arm whose cable gain, sag stiffness
    /// and eversion law are not the nominal config's is calibrated from
    /// the nominal config, with the tracker's noise and latency.
    #[test]
    fn a_run_against_the_emulator_recovers_an_arm_that_is_not_the_nominal_one() {
        use vinebank_serial::{HostLink, HostLinkParams};
        use vinebank_sim::{BoardEmulator, EmulatorFaults};
        let bank = vinebank_config::BankConfig::embedded_default();
        let nominal = bank.arms[0].clone();
        let mut real = nominal.clone();
        real.config.kinematics.cable_gain_deg_per_deg = 0.12;
        real.config.gravity.bending_stiffness_nm_per_rad_per_psi = 3.6;
        real.config.length_drive.extension_speed_per_psi_mps = 0.045;
        real.config.length_drive.eversion_threshold_psi = 1.4;
        let mut emu = BoardEmulator::new(&real, 100, EmulatorFaults::default(), 3);
        let mut host = HostLink::new(HostLinkParams::for_arm(nominal.id));
        let mut cal = Calibration::new(&nominal.config, &nominal.mount);
        let mut tip = None;
        let mut ms = 0u64;
        let mut cmd = ArmCommand::relaxed(psi_to_pa(8.0));
        loop {
            ms += 1;
            let t = ms as f64 * 1e-3;
            if ms.is_multiple_of(5) {
                let s = host.sensors(t);
                if host.has_measurement() {
                    match cal.update(t, &s, tip.take()) {
                        Some(c) => cmd = c,
                        None => break,
                    }
                }
                host.command(t, &cmd);
                emu.receive(&host.take_output());
            }
            let back = emu.step(1e-3, t);
            host.receive(t, &back);
            if let Some(p) = emu.tip_sample() {
                tip = Some(Vector3::from(p));
            }
            assert!(ms < 200_000, "the run did not end in 200 s: at step {} of {}", cal.at, cal.plan.len());
        }
        let fit = cal.finish().expect("a fit");
        println!("{fit:?} after {:.1} s", ms as f64 / 1000.0);
        assert!((fit.k_deg_per_deg / 0.12 - 1.0).abs() < 0.01, "k {} (true 0.12): {fit:?}", fit.k_deg_per_deg);
        assert!((fit.bending_stiffness_nm_per_rad_per_psi / 3.6 - 1.0).abs() < 0.05, "stiffness (true 3.6): {fit:?}");
        assert!((fit.extension_speed_per_psi_mps / 0.045 - 1.0).abs() < 0.02, "speed per psi (true 0.045): {fit:?}");
        assert!((fit.eversion_threshold_psi - 1.4).abs() < 0.1, "threshold (true 1.4): {fit:?}");
        assert!(fit.pitch_rms_deg < 1.0 && fit.speed_r2 > 0.99, "{fit:?}");
    }

    #[test]
    fn the_fit_recovers_k_and_stiffness_from_exact_probes() {
        let bank_cfg = ArmConfig::embedded_default();
        let mount = ArmMount::new([0.0, 0.45, 1.25], 90.0, 0.0, 0.0);
        let truth = tip_model(&bank_cfg, &mount, 0.125, 3.2);
        let probes: Vec<PitchProbe> = [[120.0, 0.0, 0.0], [240.0, 0.0, 0.0], [0.0, 120.0, 0.0], [0.0, 240.0, 0.0]]
            .into_iter()
            .flat_map(|phi| [(0.6, 6.0), (1.0, 8.0)].map(move |(l, psi)| (phi, l, psi)))
            .map(|(phi, l, psi)| PitchProbe {
                motor_deg: phi,
                length_m: l,
                pressure_pa: psi_to_pa(psi),
                tip_m: truth.tip_m(phi, l, psi_to_pa(psi), false).unwrap(),
            })
            .collect();
        let (k, s, rms) = fit_k_and_stiffness(&bank_cfg, &mount, &probes);
        assert!((k - 0.125).abs() < 0.002, "k {k}");
        assert!((s / 3.2 - 1.0).abs() < 0.03, "stiffness {s}");
        assert!(rms < 0.05, "rms {rms}");
    }
}
