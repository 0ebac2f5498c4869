//! A PID controller with explicit `dt`.
//!
//! * derivative on measurement (no kick when the set point jumps), low-pass
//!   filtered;
//! * output limits with conditional-integration anti-windup: the integral
//!   does not grow while the output is saturated in the error's direction;
//! * a non-finite error, measurement or `dt` leaves the state untouched and
//!   returns the previous output, so NaN never propagates.

use serde::{Deserialize, Serialize};

/// Proportional, integral and derivative gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, per second.
    pub ki: f64,
    /// Derivative gain, seconds.
    pub kd: f64,
}

/// A PID controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    gains: PidGains,
    out_min: f64,
    out_max: f64,
    derivative_filter_s: f64,
    integral_band: f64,
    integral: f64,
    prev_measurement: Option<f64>,
    derivative: f64,
    output: f64,
}

impl Pid {
    /// A PID with output limits `[out_min, out_max]` and no derivative filter.
    #[must_use]
    pub fn new(gains: PidGains, out_min: f64, out_max: f64) -> Self {
        let mut pid = Self {
            gains,
            out_min: 0.0,
            out_max: 0.0,
            derivative_filter_s: 0.0,
            integral_band: f64::INFINITY,
            integral: 0.0,
            prev_measurement: None,
            derivative: 0.0,
            output: 0.0,
        };
        pid.set_output_limits(out_min, out_max);
        pid
    }

    /// Low-pass filters the derivative term with time constant `tau_s`.
    #[must_use]
    pub fn with_derivative_filter(mut self, tau_s: f64) -> Self {
        self.derivative_filter_s = if tau_s.is_finite() { tau_s.max(0.0) } else { 0.0 };
        self
    }

    /// Integrates only while `|error| <= band` (integral separation): with
    /// a good feedforward the integral is there for small residuals, and a
    /// large transient would only wind it up, to be unwound later as a slow
    /// overshoot. A non-finite or negative band means always.
    #[must_use]
    pub fn with_integral_band(mut self, band: f64) -> Self {
        self.integral_band = if band.is_finite() && band >= 0.0 { band } else { f64::INFINITY };
        self
    }

    /// Changes the output limits; the integral is clamped into them. Ignored
    /// unless both are finite and `min <= max`.
    pub fn set_output_limits(&mut self, out_min: f64, out_max: f64) {
        if out_min.is_finite() && out_max.is_finite() && out_min <= out_max {
            self.out_min = out_min;
            self.out_max = out_max;
            self.integral = self.integral.clamp(out_min, out_max);
            self.output = self.output.clamp(out_min, out_max);
        }
    }

    /// Forgets the integral, the derivative history and the last output.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_measurement = None;
        self.derivative = 0.0;
        self.output = 0.0_f64.clamp(self.out_min, self.out_max);
    }

    /// The last output.
    #[must_use]
    pub fn output(&self) -> f64 {
        self.output
    }

    /// The integral term's current contribution.
    #[must_use]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// One update: `error` is set point minus measurement; `measurement`
    /// feeds the derivative (pass an unwrapped value for angles).
    pub fn update(&mut self, error: f64, measurement: f64, dt_s: f64) -> f64 {
        if !(error.is_finite() && measurement.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return self.output;
        }
        let g = self.gains;
        let raw_d = match self.prev_measurement {
            Some(prev) => -(measurement - prev) / dt_s,
            None => 0.0,
        };
        self.prev_measurement = Some(measurement);
        let alpha = if self.derivative_filter_s > 0.0 { dt_s / (self.derivative_filter_s + dt_s) } else { 1.0 };
        self.derivative += (raw_d - self.derivative) * alpha;

        let p = g.kp * error;
        let d = g.kd * self.derivative;
        let candidate = self.integral + g.ki * error * dt_s;
        let unsaturated = p + candidate + d;
        let winding_up = (unsaturated > self.out_max && error > 0.0) || (unsaturated < self.out_min && error < 0.0);
        if !winding_up && error.abs() <= self.integral_band {
            self.integral = candidate.clamp(self.out_min, self.out_max);
        }
        let out = (p + self.integral + d).clamp(self.out_min, self.out_max);
        if out.is_finite() {
            self.output = out;
        }
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pid(kp: f64, ki: f64, kd: f64) -> Pid {
        Pid::new(PidGains { kp, ki, kd }, -10.0, 10.0)
    }

    #[test]
    fn proportional_and_integral_act_on_error() {
        let mut c = pid(2.0, 1.0, 0.0);
        let u = c.update(1.0, 0.0, 0.1);
        assert!((u - 2.1).abs() < 1e-12);
        let u = c.update(1.0, 0.0, 0.1);
        assert!((u - 2.2).abs() < 1e-12);
    }

    #[test]
    fn derivative_is_on_measurement_so_setpoint_jumps_do_not_kick() {
        let mut c = pid(0.0, 0.0, 1.0);
        c.update(0.0, 5.0, 0.01);
        // Set point jumps (error jumps), measurement unchanged: no derivative kick.
        assert_eq!(c.update(100.0, 5.0, 0.01), 0.0);
        // Measurement rises: derivative opposes it.
        assert!(c.update(0.0, 5.1, 0.01) < 0.0);
    }

    #[test]
    fn anti_windup_stops_integrating_while_saturated() {
        let mut c = pid(1.0, 10.0, 0.0);
        for _ in 0..1000 {
            c.update(100.0, 0.0, 0.01);
        }
        assert_eq!(c.output(), 10.0);
        assert!(c.integral() <= 10.0);
        // Once the error reverses, the output leaves saturation at once.
        let u = c.update(-1.0, 0.0, 0.01);
        assert!(u < 10.0, "windup kept the output saturated: {u}");
    }

    #[test]
    fn outside_its_band_the_integral_holds_and_inside_it_integrates() {
        let mut c = pid(0.0, 1.0, 0.0).with_integral_band(2.0);
        c.update(5.0, 0.0, 0.1);
        assert_eq!(c.integral(), 0.0, "a large error must not wind the integral up");
        c.update(1.0, 0.0, 0.1);
        assert!((c.integral() - 0.1).abs() < 1e-12);
        c.update(-5.0, 0.0, 0.1);
        assert!((c.integral() - 0.1).abs() < 1e-12, "held, not reset, outside the band");
        // No band (or a meaningless one) integrates everything.
        let mut always = pid(0.0, 1.0, 0.0).with_integral_band(f64::NAN);
        always.update(5.0, 0.0, 0.1);
        assert!((always.integral() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_hold_the_last_output() {
        let mut c = pid(1.0, 1.0, 1.0);
        let u = c.update(1.0, 0.0, 0.01);
        assert_eq!(c.update(f64::NAN, 0.0, 0.01), u);
        assert_eq!(c.update(1.0, f64::INFINITY, 0.01), u);
        assert_eq!(c.update(1.0, 0.0, 0.0), u);
        assert_eq!(c.update(1.0, 0.0, -1.0), u);
        assert_eq!(c.update(1.0, 0.0, f64::NAN), u);
    }

    proptest! {
        #[test]
        fn output_is_finite_and_within_limits(
            steps in proptest::collection::vec((any::<f64>(), any::<f64>(), any::<f64>()), 1..50),
        ) {
            let mut c = Pid::new(PidGains { kp: 3.0, ki: 2.0, kd: 0.5 }, -5.0, 5.0).with_derivative_filter(0.02);
            for (e, m, dt) in steps {
                let u = c.update(e, m, dt);
                prop_assert!(u.is_finite() && (-5.0..=5.0).contains(&u));
            }
        }
    }
}
