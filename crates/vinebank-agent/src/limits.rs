//! The agent's own check of every command before it reaches the arm: a
//! second line behind the controllers' clamps, so a controller bug, a bad
//! configuration or a NaN can never drive a motor or the regulator past
//! what the arm survives.
//!
//! Rules, checked every control period:
//! * every field finite (a field that is not is replaced by holding still);
//! * pressure never above the operating limit;
//! * pressure never below the pressure at which the present payload (the
//!   gripper, plus the heaviest expected fruit while the gripper holds
//!   something) would buckle the arm at its present length;
//! * steering motor angles inside their range, rope speed inside its limit.
//!
//! A command that breaks a rule is corrected (clamped, or held) and the
//! breach is returned so the agent counts it as a fault.

use serde::Serialize;
use vinebank_model::{ArmCommand, ArmSensors, PayloadLimit};

/// What the arm survives, from its configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafetyLimits {
    /// Highest pressure set point, Pa.
    pub operating_limit_pa: f64,
    /// The buckling payload law.
    pub buckling: PayloadLimit,
    /// Tip payload with an empty gripper, kg.
    pub empty_payload_kg: f64,
    /// Tip payload while the gripper holds a fruit (the heaviest expected), kg.
    pub holding_payload_kg: f64,
    /// Steering motor command range, degrees.
    pub steer_motor_range_deg: [f64; 2],
    /// Largest rope speed, m/s.
    pub rope_speed_max_mps: f64,
    /// The length range, m: at its end the rope only moves back, and with
    /// the length unknown (not finite) it stays still.
    pub length_range_m: [f64; 2],
}

/// A rule a command broke (it was corrected before it reached the arm).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LimitBreach {
    /// A field was NaN or infinite.
    #[error("command not finite ({field})")]
    NotFinite {
        /// Which field.
        field: &'static str,
    },
    /// Pressure above the operating limit.
    #[error("pressure {pa:.0} Pa above the operating limit {limit_pa:.0} Pa")]
    PressureAboveLimit {
        /// Commanded.
        pa: f64,
        /// Limit.
        limit_pa: f64,
    },
    /// Pressure below what keeps the present payload from buckling the arm.
    #[error("pressure {pa:.0} Pa below the {min_pa:.0} Pa at which the payload would buckle the arm at {length_m:.2} m")]
    PressureBelowBuckling {
        /// Commanded.
        pa: f64,
        /// The lowest safe pressure.
        min_pa: f64,
        /// At this length.
        length_m: f64,
    },
    /// A steering motor angle outside its range.
    #[error("steering motor {motor} at {deg:.1} deg outside its range")]
    SteerOutOfRange {
        /// Which motor (0-2).
        motor: usize,
        /// Commanded.
        deg: f64,
    },
    /// Rope speed above its limit.
    #[error("rope speed {mps:.3} m/s above the limit")]
    RopeTooFast {
        /// Commanded.
        mps: f64,
    },
    /// The rope driven on past an end of the length range.
    #[error("rope at {mps:.3} m/s past the end of the length range at {length_m:.3} m")]
    PastLengthEnd {
        /// Commanded.
        mps: f64,
        /// Measured.
        length_m: f64,
    },
    /// The rope driven while the length is unknown.
    #[error("rope at {mps:.3} m/s with the length unknown")]
    LengthUnknown {
        /// Commanded.
        mps: f64,
    },
}

impl SafetyLimits {
    /// The lowest pressure that keeps the present payload from buckling the
    /// arm at the present length (capped at the operating limit: above it
    /// nothing is safe, and the limit wins), Pa.
    #[must_use]
    pub fn buckling_floor_pa(&self, sensors: &ArmSensors) -> f64 {
        let payload = if sensors.gripper_holding { self.holding_payload_kg } else { self.empty_payload_kg };
        let length = if sensors.length_m.is_finite() { sensors.length_m } else { self.buckling.reference_length_m };
        self.buckling.buckling_pa(payload, length).min(self.operating_limit_pa)
    }

    /// Corrects `cmd` to the rules; returns the first rule it broke.
    /// `hold_pa` replaces a pressure that is not finite (the last good one).
    pub fn enforce(&self, cmd: &mut ArmCommand, sensors: &ArmSensors, hold_pa: f64) -> Option<LimitBreach> {
        let mut breach = None;
        let mut note = |b: LimitBreach| {
            breach.get_or_insert(b);
        };
        let [lo, hi] = self.steer_motor_range_deg;
        for (motor, deg) in cmd.steer_motor_deg.iter_mut().enumerate() {
            if !deg.is_finite() {
                note(LimitBreach::NotFinite { field: "steer_motor_deg" });
                let held = sensors.steer_motor_deg[motor];
                *deg = if held.is_finite() { held.clamp(lo, hi) } else { 0.0 };
            } else if *deg < lo || *deg > hi {
                note(LimitBreach::SteerOutOfRange { motor, deg: *deg });
                *deg = deg.clamp(lo, hi);
            }
        }
        if !cmd.rope_speed_mps.is_finite() {
            note(LimitBreach::NotFinite { field: "rope_speed_mps" });
            cmd.rope_speed_mps = 0.0;
        } else if cmd.rope_speed_mps.abs() > self.rope_speed_max_mps {
            note(LimitBreach::RopeTooFast { mps: cmd.rope_speed_mps });
            cmd.rope_speed_mps = cmd.rope_speed_mps.clamp(-self.rope_speed_max_mps, self.rope_speed_max_mps);
        }
        let [shortest, longest] = self.length_range_m;
        let length = sensors.length_m;
        if cmd.rope_speed_mps != 0.0 {
            if !length.is_finite() {
                note(LimitBreach::LengthUnknown { mps: cmd.rope_speed_mps });
                cmd.rope_speed_mps = 0.0;
            } else if (length >= longest && cmd.rope_speed_mps > 0.0) || (length <= shortest && cmd.rope_speed_mps < 0.0) {
                note(LimitBreach::PastLengthEnd { mps: cmd.rope_speed_mps, length_m: length });
                cmd.rope_speed_mps = 0.0;
            }
        }
        if !cmd.pressure_setpoint_pa.is_finite() {
            note(LimitBreach::NotFinite { field: "pressure_setpoint_pa" });
            cmd.pressure_setpoint_pa = if hold_pa.is_finite() { hold_pa } else { self.operating_limit_pa };
        }
        if cmd.pressure_setpoint_pa > self.operating_limit_pa {
            note(LimitBreach::PressureAboveLimit { pa: cmd.pressure_setpoint_pa, limit_pa: self.operating_limit_pa });
            cmd.pressure_setpoint_pa = self.operating_limit_pa;
        }
        let floor = self.buckling_floor_pa(sensors);
        if cmd.pressure_setpoint_pa < floor {
            note(LimitBreach::PressureBelowBuckling { pa: cmd.pressure_setpoint_pa, min_pa: floor, length_m: sensors.length_m });
            cmd.pressure_setpoint_pa = floor;
        }
        breach
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limits() -> SafetyLimits {
        SafetyLimits {
            operating_limit_pa: 68_947.0,
            buckling: PayloadLimit { kg_per_psi: 0.05, reference_length_m: 1.0 },
            empty_payload_kg: 0.05,
            holding_payload_kg: 0.4,
            steer_motor_range_deg: [-30.0, 400.0],
            rope_speed_max_mps: 0.5,
            length_range_m: [0.2, 1.5],
        }
    }

    fn sensors(length_m: f64, holding: bool) -> ArmSensors {
        ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: [10.0, 20.0, 30.0],
            length_m,
            pressure_pa: 40_000.0,
            gripper_holding: holding,
            fault: None,
        }
    }

    fn good() -> ArmCommand {
        ArmCommand { steer_motor_deg: [10.0, 20.0, 30.0], rope_speed_mps: 0.1, pressure_setpoint_pa: 60_000.0, gripper_closed: false }
    }

    #[test]
    fn a_good_command_passes_untouched() {
        let mut c = good();
        assert_eq!(limits().enforce(&mut c, &sensors(0.5, false), 50_000.0), None);
        assert_eq!(c, good());
    }

    #[test]
    fn a_nan_never_reaches_a_motor_and_is_reported() {
        let mut c = ArmCommand { steer_motor_deg: [f64::NAN, 20.0, 30.0], rope_speed_mps: f64::INFINITY, ..good() };
        let b = limits().enforce(&mut c, &sensors(0.5, false), 50_000.0);
        assert_eq!(b, Some(LimitBreach::NotFinite { field: "steer_motor_deg" }));
        assert!(c.is_finite());
        assert_eq!(c.steer_motor_deg[0], 10.0, "held at its encoder");
        assert_eq!(c.rope_speed_mps, 0.0);
    }

    #[test]
    fn the_rope_only_moves_back_at_an_end_of_the_length_and_stays_still_with_the_length_unknown() {
        let l = limits();
        let mut grow = ArmCommand { rope_speed_mps: 0.1, ..good() };
        assert!(matches!(l.enforce(&mut grow, &sensors(1.5, false), 50_000.0), Some(LimitBreach::PastLengthEnd { .. })));
        assert_eq!(grow.rope_speed_mps, 0.0);
        let mut back = ArmCommand { rope_speed_mps: -0.1, ..good() };
        assert_eq!(l.enforce(&mut back, &sensors(1.5, false), 50_000.0), None, "at the longest it may reel in");
        let mut reel = ArmCommand { rope_speed_mps: -0.1, ..good() };
        assert!(matches!(l.enforce(&mut reel, &sensors(0.2, false), 50_000.0), Some(LimitBreach::PastLengthEnd { .. })));
        let mut blind = ArmCommand { rope_speed_mps: 0.1, ..good() };
        assert!(matches!(l.enforce(&mut blind, &sensors(f64::NAN, false), 50_000.0), Some(LimitBreach::LengthUnknown { .. })));
        assert_eq!(blind.rope_speed_mps, 0.0, "the rope held, not the last speed kept");
    }

    #[test]
    fn pressure_is_held_between_the_buckling_floor_and_the_operating_limit() {
        let l = limits();
        let mut c = ArmCommand { pressure_setpoint_pa: 1e6, ..good() };
        assert!(matches!(l.enforce(&mut c, &sensors(0.5, false), 0.0), Some(LimitBreach::PressureAboveLimit { .. })));
        assert_eq!(c.pressure_setpoint_pa, 68_947.0);
        // A held fruit at full length needs more pressure than an empty gripper.
        let holding = sensors(1.2, true);
        let floor = l.buckling_floor_pa(&holding);
        assert!(floor > l.buckling_floor_pa(&sensors(1.2, false)));
        let mut c = ArmCommand { pressure_setpoint_pa: floor * 0.5, ..good() };
        assert!(matches!(l.enforce(&mut c, &holding, 0.0), Some(LimitBreach::PressureBelowBuckling { .. })));
        assert_eq!(c.pressure_setpoint_pa, floor);
    }

    proptest! {
        #[test]
        fn whatever_comes_in_what_goes_out_is_inside_every_limit(
            steer in proptest::array::uniform3(prop_oneof![Just(f64::NAN), -1e4f64..1e4]),
            rope in prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), -10.0f64..10.0],
            pa in prop_oneof![Just(f64::NAN), -1e6f64..1e6],
            length in 0.0f64..2.0,
            holding in any::<bool>(),
        ) {
            let l = limits();
            let s = sensors(length, holding);
            let mut c = ArmCommand { steer_motor_deg: steer, rope_speed_mps: rope, pressure_setpoint_pa: pa, gripper_closed: holding };
            let before = c;
            let breach = l.enforce(&mut c, &s, 50_000.0);
            prop_assert!(c.is_finite());
            prop_assert!(c.steer_motor_deg.iter().all(|d| (-30.0..=400.0).contains(d)));
            prop_assert!(c.rope_speed_mps.abs() <= 0.5);
            prop_assert!(c.pressure_setpoint_pa <= l.operating_limit_pa);
            prop_assert!(c.pressure_setpoint_pa >= l.buckling_floor_pa(&s) - 1e-9);
            prop_assert_eq!(breach.is_none(), c == before, "a breach is reported exactly when the command was changed");
        }
    }
}
