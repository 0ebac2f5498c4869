//! The length controller: arm length error -> central rope speed.

use crate::pid::{Pid, PidGains};

/// PID on the arm length, output a rope speed in m/s.
#[derive(Debug, Clone, PartialEq)]
pub struct LengthController {
    pid: Pid,
}

impl LengthController {
    /// A length controller whose rope speed command stays within `+-max_speed_mps`.
    #[must_use]
    pub fn new(gains: PidGains, max_speed_mps: f64) -> Self {
        let max = max_speed_mps.abs();
        Self { pid: Pid::new(gains, -max, max) }
    }

    /// Rope speed for the length set point and the measured length.
    pub fn update(&mut self, length_setpoint_m: f64, length_measured_m: f64, dt_s: f64) -> f64 {
        self.pid.update(length_setpoint_m - length_measured_m, length_measured_m, dt_s)
    }

    /// Forgets the integral and derivative history.
    pub fn reset(&mut self) {
        self.pid.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drives_towards_the_setpoint_and_saturates() {
        let mut c = LengthController::new(PidGains { kp: 4.0, ki: 0.0, kd: 0.0 }, 0.3);
        assert!(c.update(1.0, 0.5, 0.001) > 0.0);
        assert_eq!(c.update(1.0, 0.0, 0.001), 0.3);
        assert_eq!(c.update(0.0, 1.0, 0.001), -0.3);
    }

    #[test]
    fn integrating_a_simple_length_converges() {
        let mut c = LengthController::new(PidGains { kp: 5.0, ki: 0.5, kd: 0.0 }, 0.3);
        let mut len = 0.3;
        for _ in 0..5000 {
            len += c.update(1.0, len, 0.001) * 0.001;
        }
        assert!((len - 1.0).abs() < 1e-3, "{len}");
    }
}
