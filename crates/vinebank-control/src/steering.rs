//! The steering controller (paper Fig. 6 and eq. 3).
//!
//! `mu_phi = PID(e_alpha, e_theta) + mu_phi_M(alpha_des, theta_des)`: a pitch
//! PID and a rotation PID whose outputs are corrections in pitch and rotation,
//! mapped onto the two motors that bound the sector of the desired rotation
//! (the paper's scheme); the third motor is released (0). With feedforward on,
//! the corrections are added to the paper's inverse model of the desired
//! point; with it off, the PIDs build the whole command from the sector's
//! lower motor, which is what makes the arm dip into S3 first (the paper's
//! non-minimum-phase look). Rotation error is taken the short way round.

use crate::pid::{Pid, PidGains};
use crate::tuning::BUMPLESS_JUMP_DEG;
use serde::{Deserialize, Serialize};
use vinebank_model::angles::{short_way_deg, wrap_360};
use vinebank_model::{ArmPose, PaperModel, Sector};

/// Tuning and model of the steering controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SteeringParams {
    /// The model used for feedforward and for mapping corrections onto motors.
    pub model: PaperModel,
    /// Use the paper's inverse model as feedforward.
    pub feedforward: bool,
    /// Map pitch and rotation onto the motors with the exact inverse of
    /// the cables' vector sum instead of eq. 2's linear blend in rotation
    /// (same k, same layout; eq. 2 is up to ~11 deg off between a sector's
    /// edges and its middle, which the rotation PID must then integrate away).
    #[serde(default)]
    pub vector_sum_inverse: bool,
    /// Both PIDs integrate only while their error is within this, degrees
    /// (`None`: always, the paper's PID).
    #[serde(default)]
    pub integral_band_deg: Option<f64>,
    /// Pitch PID: degrees of pitch error -> degrees of pitch command.
    pub pitch: PidGains,
    /// Rotation PID: degrees of rotation error -> degrees of rotation command.
    pub rotation: PidGains,
    /// Largest pitch the controller commands, degrees.
    pub max_pitch_command_deg: f64,
    /// Below this measured pitch the rotation is too ill-defined to feed back, degrees.
    pub min_pitch_for_rotation_deg: f64,
    /// Derivative filter time constant of both PIDs, s.
    pub derivative_filter_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Target {
    pitch_deg: f64,
    rotation_deg: f64,
    sector: Sector,
    /// Feedforward (or base) pitch and rotation within the sector, relative to motor 1.
    base_pitch_deg: f64,
    base_rotation_rel_deg: f64,
}

/// Pitch and rotation PIDs with the paper's model as feedforward.
#[derive(Debug, Clone, PartialEq)]
pub struct SteeringController {
    params: SteeringParams,
    pitch_pid: Pid,
    rotation_pid: Pid,
    target: Option<Target>,
    last_request: Option<(f64, f64)>,
    last_feedforward: Option<(f64, f64)>,
    unwrapped_rotation_deg: Option<f64>,
    last_rotation_deg: f64,
    command: [f64; 3],
}

impl SteeringController {
    /// A controller with no target (all motors released).
    #[must_use]
    pub fn new(params: SteeringParams) -> Self {
        let f = params.derivative_filter_s;
        let band = params.integral_band_deg.unwrap_or(f64::INFINITY);
        Self {
            params,
            pitch_pid: Pid::new(params.pitch, 0.0, 0.0).with_derivative_filter(f).with_integral_band(band),
            rotation_pid: Pid::new(params.rotation, 0.0, 0.0).with_derivative_filter(f).with_integral_band(band),
            target: None,
            last_request: None,
            last_feedforward: None,
            unwrapped_rotation_deg: None,
            last_rotation_deg: 0.0,
            command: [0.0; 3],
        }
    }

    /// Whether feedforward is on.
    #[must_use]
    pub fn feedforward(&self) -> bool {
        self.params.feedforward
    }

    /// The sector in use, if there is a target.
    #[must_use]
    pub fn sector(&self) -> Option<Sector> {
        self.target.map(|t| t.sector)
    }

    /// The last motor command.
    #[must_use]
    pub fn command(&self) -> [f64; 3] {
        self.command
    }

    /// Sets the desired pitch and rotation (degrees). A target in another
    /// sector, or more than [`BUMPLESS_JUMP_DEG`](crate::tuning::BUMPLESS_JUMP_DEG) away, resets both PIDs; the
    /// same target again changes nothing. Non-finite or
    /// negative pitch is ignored (the previous target stays).
    pub fn set_target(&mut self, pitch_deg: f64, rotation_deg: f64) {
        self.set_target_with_feedforward(pitch_deg, rotation_deg, None);
    }

    /// As [`Self::set_target`], with the feedforward taken from another pose
    /// than the target (pitch, rotation, degrees): the collar pose a gravity
    /// model says puts the tip on the target. Feedback still acts on the
    /// tip's error from the target. Ignored when feedforward is off.
    pub fn set_target_with_feedforward(&mut self, pitch_deg: f64, rotation_deg: f64, feedforward: Option<(f64, f64)>) {
        if !(pitch_deg.is_finite() && rotation_deg.is_finite()) || pitch_deg < 0.0 {
            return;
        }
        let feedforward = feedforward.filter(|(p, r)| p.is_finite() && r.is_finite() && *p >= 0.0);
        if self.last_request == Some((pitch_deg, rotation_deg)) && self.last_feedforward == feedforward {
            return;
        }
        self.last_request = Some((pitch_deg, rotation_deg));
        self.last_feedforward = feedforward;
        let pitch_deg = pitch_deg.min(self.params.max_pitch_command_deg);
        let rotation_deg = wrap_360(rotation_deg);
        let offset = self.params.model.layout.offset_deg;
        let rel = wrap_360(rotation_deg - offset);
        let sector = Sector::of_relative_rotation(rel);
        let (base_pitch_deg, base_rotation_rel_deg) = match feedforward {
            _ if !self.params.feedforward => (0.0, sector.lower_deg()),
            None => (pitch_deg, rel),
            // The collar pose, expressed in the target's sector (it may lie
            // just across a sector edge: the PIDs' limits still bound it).
            Some((ff_pitch, ff_rotation)) => {
                let lower = sector.lower_deg();
                let ff_rel = lower + short_way_deg(lower, wrap_360(ff_rotation - offset));
                (ff_pitch.min(self.params.max_pitch_command_deg), ff_rel.clamp(lower, lower + 120.0))
            }
        };
        if let Some(t) = self.target
            && t.pitch_deg == pitch_deg
            && t.rotation_deg == rotation_deg
            && t.base_pitch_deg == base_pitch_deg
            && t.base_rotation_rel_deg == base_rotation_rel_deg
        {
            return;
        }
        let target = Target { pitch_deg, rotation_deg, sector, base_pitch_deg, base_rotation_rel_deg };
        // A nearby target in the same sector keeps the integrals (bumpless:
        // they hold the gravity and model-error correction, which changes
        // little between nearby targets, e.g. an apple drifting as the
        // platform moves); a new sector or a jump starts from scratch.
        let jump = self.target.is_none_or(|t| {
            t.sector != sector || (t.pitch_deg - pitch_deg).abs() + short_way_deg(t.rotation_deg, rotation_deg).abs() > BUMPLESS_JUMP_DEG
        });
        if jump {
            self.pitch_pid.reset();
            self.rotation_pid.reset();
        }
        self.target = Some(target);
        self.pitch_pid.set_output_limits(-base_pitch_deg, self.params.max_pitch_command_deg - base_pitch_deg);
        let lower = sector.lower_deg();
        self.rotation_pid.set_output_limits(lower - base_rotation_rel_deg, lower + 120.0 - base_rotation_rel_deg);
        // A bumpless change keeps the corrections the PIDs hold.
        self.command = if jump { self.map(0.0, 0.0) } else { self.map(self.pitch_pid.output(), self.rotation_pid.output()) };
    }

    /// Releases every motor and forgets the target.
    pub fn release(&mut self) {
        self.target = None;
        self.last_request = None;
        self.last_feedforward = None;
        self.pitch_pid.reset();
        self.rotation_pid.reset();
        self.command = [0.0; 3];
    }

    /// One feedback update from a measured tip pose over `dt_s`. Returns the
    /// three motor angles (degrees); the released motor is 0.
    pub fn update(&mut self, measured: &ArmPose, dt_s: f64) -> [f64; 3] {
        let Some(t) = self.target else {
            return self.command;
        };
        if !(measured.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return self.command;
        }
        let e_pitch = t.pitch_deg - measured.pitch_deg;
        let u_pitch = self.pitch_pid.update(e_pitch, measured.pitch_deg, dt_s);
        let u_rot = if measured.pitch_deg >= self.params.min_pitch_for_rotation_deg {
            let unwrapped = match self.unwrapped_rotation_deg {
                Some(u) => u + short_way_deg(self.last_rotation_deg, measured.rotation_deg),
                None => measured.rotation_deg,
            };
            self.unwrapped_rotation_deg = Some(unwrapped);
            self.last_rotation_deg = measured.rotation_deg;
            let e_rot = short_way_deg(measured.rotation_deg, t.rotation_deg);
            self.rotation_pid.update(e_rot, unwrapped, dt_s)
        } else {
            self.unwrapped_rotation_deg = None;
            self.rotation_pid.output()
        };
        self.command = self.map(u_pitch, u_rot);
        self.command
    }

    /// Base plus corrections, onto the sector's two motors.
    fn map(&self, u_pitch: f64, u_rot: f64) -> [f64; 3] {
        let Some(t) = self.target else {
            return [0.0; 3];
        };
        let pitch = (t.base_pitch_deg + u_pitch).clamp(0.0, self.params.max_pitch_command_deg);
        let offset_deg = t.base_rotation_rel_deg + u_rot - t.sector.lower_deg();
        let phi = if self.params.vector_sum_inverse {
            self.params.model.vector_sum_inverse_in_sector(pitch, t.sector, offset_deg)
        } else {
            self.params.model.inverse_in_sector(pitch, t.sector, offset_deg / 120.0)
        };
        if phi.iter().all(|p| p.is_finite()) { phi } else { self.command }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(feedforward: bool) -> SteeringParams {
        SteeringParams {
            model: PaperModel::default(),
            feedforward,
            vector_sum_inverse: false,
            integral_band_deg: None,
            pitch: PidGains { kp: 0.5, ki: 2.0, kd: 0.0 },
            rotation: PidGains { kp: 0.5, ki: 2.0, kd: 0.0 },
            max_pitch_command_deg: 60.0,
            min_pitch_for_rotation_deg: 1.5,
            derivative_filter_s: 0.02,
        }
    }

    #[test]
    fn feedforward_alone_is_the_paper_inverse() {
        let mut c = SteeringController::new(params(true));
        c.set_target(30.0, 60.0);
        let expected = PaperModel::default().inverse(30.0, 60.0).unwrap().phi_deg;
        assert_eq!(c.command(), expected);
        assert_eq!(c.command()[2], 0.0, "the third motor is released");
    }

    #[test]
    fn the_vector_sum_inverse_is_the_feedforward_when_asked() {
        let mut c = SteeringController::new(SteeringParams { vector_sum_inverse: true, ..params(true) });
        c.set_target(30.0, 30.0);
        let expected = PaperModel::default().vector_sum_inverse_in_sector(30.0, Sector::S1, 30.0);
        assert_eq!(c.command(), expected);
        // A quarter of the way through the sector the two inverses differ.
        let paper = PaperModel::default().inverse(30.0, 30.0).unwrap().phi_deg;
        assert!((c.command()[1] - paper[1]).abs() > 1.0, "{:?} vs {paper:?}", c.command());
    }

    #[test]
    fn without_feedforward_the_command_starts_at_zero() {
        let mut c = SteeringController::new(params(false));
        c.set_target(30.0, 60.0);
        assert_eq!(c.command(), [0.0; 3]);
        // With a pitch error only the sector's lower motor moves at first.
        let cmd = c.update(&ArmPose { length_m: 1.0, pitch_deg: 0.0, rotation_deg: 0.0 }, 0.01);
        assert!(cmd[0] > 0.0 && cmd[1] == 0.0 && cmd[2] == 0.0, "{cmd:?}");
    }

    #[test]
    fn rotation_error_is_taken_the_short_way() {
        let mut c = SteeringController::new(params(true));
        c.set_target(20.0, 10.0);
        // Measured at 350 deg: the error is +20, not -340: motor 2 pulls more.
        let before = c.command();
        let after = c.update(&ArmPose { length_m: 1.0, pitch_deg: 20.0, rotation_deg: 350.0 }, 0.01);
        assert!(after[1] > before[1], "{before:?} -> {after:?}");
    }

    #[test]
    fn corrections_never_leave_the_sector() {
        let mut c = SteeringController::new(params(true));
        c.set_target(20.0, 100.0);
        for _ in 0..10_000 {
            let cmd = c.update(&ArmPose { length_m: 1.0, pitch_deg: 20.0, rotation_deg: 60.0 }, 0.01);
            assert_eq!(cmd[2], 0.0, "S1 must leave motor 3 released");
        }
        assert_eq!(c.sector(), Some(Sector::S1));
    }
}
