//! The length controller: arm length error -> central rope speed.

use crate::pid::{Pid, PidGains};

/// PID on the arm length, output a rope speed in m/s.
///
/// Within a deadband around the set point (a couple of encoder counts) the
/// rope stands still and the PID starts afresh, so the arm does not hunt
/// between encoder steps at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct LengthController {
    pid: Pid,
    deadband_m: f64,
    resting: bool,
}

impl LengthController {
    /// A length controller whose rope speed command stays within
    /// `+-max_speed_mps`, still within `deadband_m` of the set point.
    #[must_use]
    pub fn new(gains: PidGains, max_speed_mps: f64, deadband_m: f64) -> Self {
        let max = max_speed_mps.abs();
        let deadband_m = if deadband_m.is_finite() { deadband_m.max(0.0) } else { 0.0 };
        Self { pid: Pid::new(gains, -max, max), deadband_m, resting: false }
    }

    /// Whether the last update was inside the deadband (rope still).
    #[must_use]
    pub fn resting(&self) -> bool {
        self.resting
    }

    /// Rope speed for the length set point and the measured length.
    pub fn update(&mut self, length_setpoint_m: f64, length_measured_m: f64, dt_s: f64) -> f64 {
        let error = length_setpoint_m - length_measured_m;
        if error.abs() <= self.deadband_m {
            if !self.resting {
                self.pid.reset();
                self.resting = true;
            }
            return 0.0;
        }
        self.resting = false;
        self.pid.update(error, length_measured_m, dt_s)
    }

    /// Forgets the integral and derivative history.
    pub fn reset(&mut self) {
        self.pid.reset();
        self.resting = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drives_towards_the_setpoint_and_saturates() {
        let mut c = LengthController::new(PidGains { kp: 4.0, ki: 0.0, kd: 0.0 }, 0.3, 0.0);
        assert!(c.update(1.0, 0.5, 0.001) > 0.0);
        assert_eq!(c.update(1.0, 0.0, 0.001), 0.3);
        assert_eq!(c.update(0.0, 1.0, 0.001), -0.3);
    }

    #[test]
    fn integrating_a_simple_length_converges() {
        let mut c = LengthController::new(PidGains { kp: 5.0, ki: 0.5, kd: 0.0 }, 0.3, 0.0005);
        let mut len = 0.3;
        for _ in 0..5000 {
            len += c.update(1.0, len, 0.001) * 0.001;
        }
        assert!((len - 1.0).abs() < 1e-3, "{len}");
    }

    #[test]
    fn inside_the_deadband_the_rope_stands_still() {
        let mut c = LengthController::new(PidGains { kp: 5.0, ki: 0.5, kd: 0.0 }, 0.3, 0.001);
        assert_eq!(c.update(1.0, 0.9995, 0.001), 0.0);
        assert!(c.resting());
        assert!(c.update(1.0, 0.99, 0.001) > 0.0);
        assert!(!c.resting());
    }
}
