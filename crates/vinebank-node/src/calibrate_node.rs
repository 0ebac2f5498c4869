//! `vinebank calibrate` as a runner: the calibration core
//! ([`vinebank_lab::calibrate::Calibration`]) on a real arm's serial link
//! at the link rate, with the tracker's tip samples from the bus.

use crate::NodeError;
use crate::clock::{StopFlag, wall_now_s};
use crate::driver::SerialSpec;
use crate::serial_driver::{EncoderTip, SerialArmDriver};
use std::time::{Duration, Instant};
use vinebank_agent::ArmDriver;
use vinebank_config::BankConfig;
use vinebank_lab::calibrate::{Calibration, CalibrationFit};
use vinebank_msg::{ArmId, Message, TopicFilter, TopicKind};
use vinebank_pump::{Incoming, decode_received};
use vinebank_transport::{Received, Transport};

/// Runs the sweeps on arm `arm`'s board until they end (or `stop`);
/// `progress` hears how far (0..1) now and then, and how many commands the
/// arm's safety limits corrected so far. Every command goes through the
/// limits the agent applies; a press of the emergency stop (heard on the
/// bank's engage key every period) holds the arm where it is and ends the
/// run.
///
/// # Errors
/// [`NodeError::SerialPort`], [`NodeError::CalibrationNoLink`],
/// [`NodeError::CalibrationStopped`], [`NodeError::CalibrationEmergencyStop`]
/// or [`NodeError::Calibration`]: the port, the link, or why the sweeps stopped.
pub fn run_calibration<T: Transport>(
    mut transport: T,
    bank: &BankConfig,
    arm: u16,
    serial: &SerialSpec,
    stop: &StopFlag,
    progress: &mut dyn FnMut(f64, u64),
) -> Result<CalibrationFit, NodeError> {
    let entry = bank.arm(arm).ok_or(NodeError::NoSuchArm(arm))?;
    let encoders = EncoderTip::new(entry.config.encoder_tip_model(&entry.mount), 1.0);
    let mut driver = SerialArmDriver::open(serial, arm, encoders)?;
    let tips = transport.subscribe(TopicFilter::arm(TopicKind::ArmTip, ArmId(arm)))?;
    let presses = transport.subscribe(TopicFilter::all(TopicKind::Estop))?;
    let limits = vinebank_agent::safety_limits(&entry.config);
    let mut corrected = 0u64;
    let mut last_pa = f64::NAN;
    driver.open_link_now();
    if !driver.link_ready() {
        return Err(NodeError::CalibrationNoLink { state: driver.link_state() });
    }
    let mut cal = Calibration::new(&entry.config, &entry.mount);
    let period = Duration::from_secs_f64(1.0 / serial.rate_hz);
    let start = Instant::now();
    let mut rx: Vec<Received> = Vec::new();
    let mut last_said = -1.0;
    for k in 1u32.. {
        if stop.is_set() {
            return Err(NodeError::CalibrationStopped);
        }
        if let Some(left) = (start + period * k).checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
        let now_s = wall_now_s();
        rx.clear();
        transport.poll(tips, &mut rx)?;
        let tip = rx.iter().rev().find_map(|r| match decode_received(r) {
            Ok(Incoming::Message(Message::TipSample(t))) if t.arm == ArmId(arm) && t.tip_arm_m.iter().all(|v| v.is_finite()) => {
                Some(nalgebra::Vector3::from(t.tip_arm_m))
            }
            _ => None,
        });
        driver.poll(now_s);
        let sensors = driver.sensors();
        rx.clear();
        transport.poll(presses, &mut rx)?;
        if rx.iter().any(|r| matches!(decode_received(r), Ok(Incoming::Message(Message::EmergencyStop(_))))) {
            driver.command(&hold_as_measured(&sensors, last_pa));
            return Err(NodeError::CalibrationEmergencyStop);
        }
        match cal.update(now_s, &sensors, tip) {
            Some(mut cmd) => {
                let hold_pa = if last_pa.is_finite() { last_pa } else { sensors.pressure_pa };
                if limits.enforce(&mut cmd, &sensors, hold_pa).is_some() {
                    corrected += 1;
                }
                last_pa = cmd.pressure_setpoint_pa;
                driver.command(&cmd);
            }
            None => break,
        }
        if cal.progress() - last_said >= 0.1 {
            last_said = cal.progress();
            progress(last_said, corrected);
        }
    }
    cal.finish().map_err(NodeError::Calibration)
}

/// The command that holds the arm where the sensors find it: cables at
/// their encoder angles, the rope still, the pressure commanded last (as
/// measured before any), the gripper as it is.
fn hold_as_measured(sensors: &vinebank_model::ArmSensors, last_pa: f64) -> vinebank_model::ArmCommand {
    let pressure = if last_pa.is_finite() { last_pa } else { sensors.pressure_pa };
    vinebank_model::ArmCommand {
        steer_motor_deg: sensors.steer_motor_deg,
        rope_speed_mps: 0.0,
        pressure_setpoint_pa: pressure,
        gripper_closed: sensors.gripper_holding,
    }
}
