//! Between the agent's units (degrees, metres, pascals as `f64`) and the
//! wire's integers (millidegrees, micrometres, pascals).

use crate::board::BoardLimits;
use crate::frame::{BoardCommand, BoardMeasurement, FrameError};
use vinebank_model::{ArmCommand, ArmSensors};

fn to_i32(what: &'static str, value: f64, scale: f64) -> Result<i32, FrameError> {
    let v = (value * scale).round();
    if v.is_finite() && v >= f64::from(i32::MIN) && v <= f64::from(i32::MAX) {
        Ok(v as i32)
    } else {
        Err(FrameError::Unsendable { what, value })
    }
}

fn to_u32(what: &'static str, value: f64, scale: f64) -> Result<u32, FrameError> {
    let v = (value * scale).round();
    if v.is_finite() && v >= 0.0 && v <= f64::from(u32::MAX) { Ok(v as u32) } else { Err(FrameError::Unsendable { what, value }) }
}

impl BoardCommand {
    /// The wire form of an agent's command; a value that is not finite or
    /// does not fit its field is refused, so it never reaches a motor.
    ///
    /// # Errors
    /// [`FrameError::Unsendable`] naming the field.
    pub fn from_arm(cmd: &ArmCommand) -> Result<Self, FrameError> {
        let m = |i: usize| to_i32("steer_motor_deg", cmd.steer_motor_deg[i], 1000.0);
        Ok(Self {
            steer_motor_mdeg: [m(0)?, m(1)?, m(2)?],
            rope_speed_um_s: to_i32("rope_speed_mps", cmd.rope_speed_mps, 1e6)?,
            pressure_setpoint_pa: to_u32("pressure_setpoint_pa", cmd.pressure_setpoint_pa, 1.0)?,
            gripper_closed: cmd.gripper_closed,
        })
    }

    /// The command in the agent's units (what the board's loops follow).
    #[must_use]
    pub fn to_arm(&self) -> ArmCommand {
        ArmCommand {
            steer_motor_deg: self.steer_motor_mdeg.map(|m| f64::from(m) / 1000.0),
            rope_speed_mps: f64::from(self.rope_speed_um_s) / 1e6,
            pressure_setpoint_pa: f64::from(self.pressure_setpoint_pa),
            gripper_closed: self.gripper_closed,
        }
    }
}

impl BoardLimits {
    /// The board's range in the agent's units: each steering motor's range,
    /// deg; the largest rope speed, m/s; the length range, m; the pressure
    /// set point's floor and ceiling, Pa (rounded inwards to the wire's units).
    #[must_use]
    pub fn from_units(steer_motor_deg: [f64; 2], rope_speed_max_mps: f64, length_m: [f64; 2], pressure_pa: [f64; 2]) -> Self {
        let i = |v: f64| (v * 1000.0).clamp(f64::from(i32::MIN), f64::from(i32::MAX));
        let u = |v: f64| v.clamp(0.0, f64::from(u32::MAX));
        Self {
            steer_motor_mdeg: [i(steer_motor_deg[0]).ceil() as i32, i(steer_motor_deg[1]).floor() as i32],
            rope_speed_max_um_s: u(rope_speed_max_mps * 1e6).floor() as u32,
            length_um: [u(length_m[0] * 1e6).ceil() as u32, u(length_m[1] * 1e6).floor() as u32],
            pressure_pa: [u(pressure_pa[0]).ceil() as u32, u(pressure_pa[1]).floor() as u32],
        }
    }
}

impl BoardMeasurement {
    /// The wire form of what a board measures (the emulator's side).
    /// Values outside a field's range are clamped to it: a sensor reading
    /// saturates, it does not stop the board.
    #[must_use]
    pub fn from_sensors(s: &ArmSensors, board_time_us: u32, echo_seq: u16, faults: u16) -> Self {
        let sat_i = |v: f64| (v * 1000.0).round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        let sat_u = |v: f64| if v.is_finite() { v.round().clamp(0.0, f64::from(u32::MAX)) as u32 } else { 0 };
        Self {
            board_time_us,
            echo_seq,
            steer_motor_mdeg: s.steer_motor_deg.map(sat_i),
            length_um: sat_u(s.length_m * 1e6),
            pressure_pa: sat_u(s.pressure_pa),
            gripper_holding: s.gripper_holding,
            faults,
        }
    }

    /// The measurement in the agent's units, without tip or fault (the
    /// host's link adds its own view of faults; the tip comes from a tracker).
    #[must_use]
    pub fn to_sensors(&self) -> ArmSensors {
        ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: self.steer_motor_mdeg.map(|m| f64::from(m) / 1000.0),
            length_m: f64::from(self.length_um) / 1e6,
            pressure_pa: f64::from(self.pressure_pa),
            gripper_holding: self.gripper_holding,
            fault: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_survives_the_wire_to_its_resolution() {
        let c = ArmCommand {
            steer_motor_deg: [12.3456, 0.0, -3.0],
            rope_speed_mps: -0.0123,
            pressure_setpoint_pa: 13_789.4,
            gripper_closed: true,
        };
        let back = BoardCommand::from_arm(&c).unwrap().to_arm();
        for i in 0..3 {
            assert!((back.steer_motor_deg[i] - c.steer_motor_deg[i]).abs() <= 0.0005);
        }
        assert!((back.rope_speed_mps - c.rope_speed_mps).abs() <= 5e-7);
        assert!((back.pressure_setpoint_pa - c.pressure_setpoint_pa).abs() <= 0.5);
        assert!(back.gripper_closed);
    }

    #[test]
    fn nan_and_out_of_range_never_reach_the_wire() {
        let ok = ArmCommand::relaxed(10_000.0);
        for (bad, field) in [
            (ArmCommand { rope_speed_mps: f64::NAN, ..ok }, "rope_speed_mps"),
            (ArmCommand { steer_motor_deg: [0.0, f64::INFINITY, 0.0], ..ok }, "steer_motor_deg"),
            (ArmCommand { pressure_setpoint_pa: -1.0, ..ok }, "pressure_setpoint_pa"),
            (ArmCommand { steer_motor_deg: [3e6, 0.0, 0.0], ..ok }, "steer_motor_deg"),
        ] {
            match BoardCommand::from_arm(&bad) {
                Err(FrameError::Unsendable { what, .. }) => assert_eq!(what, field),
                other => panic!("{bad:?} gave {other:?}"),
            }
        }
    }
}
