//! The board's side of the link, as its firmware implements it (and the
//! emulator runs it): it answers a hello for its own arm, follows commands
//! only once configured, answers every command or heartbeat with one
//! measurement, and holds when its watchdog runs out or the hardware stop
//! is pressed.

use crate::PROTOCOL_VERSION;
use crate::board_faults;
use crate::frame::{BoardCommand, BoardFrame, BoardMeasurement, Frame, FrameReader, HostFrame, encode_as};
use vinebank_model::{ArmCommand, ArmSensors};

/// The board's identity and watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardLinkParams {
    /// The arm the board is wired to.
    pub arm: u16,
    /// The firmware's build number.
    pub firmware: u16,
    /// No valid host frame for this long: hold, ms.
    pub watchdog_ms: u16,
}

/// What the board's loops do this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoardOrder {
    /// Follow the host's last command.
    Follow(ArmCommand),
    /// Hold: see [`hold_command`].
    Hold,
}

/// The command a holding board follows: motors where they are, the rope
/// still, the gripper as it was (an arm holding fruit does not drop it),
/// and the pressure kept between `floor_pa` (where the payload would buckle
/// the arm at its length) and `max_pa` (the operating limit).
#[must_use]
pub fn hold_command(now: &ArmSensors, last: Option<&ArmCommand>, floor_pa: f64, max_pa: f64) -> ArmCommand {
    let pressure = last.map_or(now.pressure_pa, |c| c.pressure_setpoint_pa);
    let pressure = if pressure.is_finite() { pressure } else { floor_pa };
    ArmCommand {
        steer_motor_deg: now.steer_motor_deg,
        rope_speed_mps: 0.0,
        pressure_setpoint_pa: pressure.max(floor_pa).min(max_pa),
        gripper_closed: last.map_or(now.gripper_holding, |c| c.gripper_closed),
    }
}

/// The board's side of one serial link.
#[derive(Debug, Clone)]
pub struct BoardLink {
    params: BoardLinkParams,
    reader: FrameReader,
    out: Vec<u8>,
    seq: u16,
    version_out: u8,
    configured: bool,
    last_valid_us: Option<u64>,
    last_command: Option<BoardCommand>,
    echo_seq: u16,
    replies_owed: u32,
    acks_owed: u32,
    watchdog_tripped: bool,
    estop_input: bool,
    corrupt_frames: u64,
    frames_in: u64,
}

impl BoardLink {
    /// A board just started: not configured until a hello for its arm.
    #[must_use]
    pub fn new(params: BoardLinkParams) -> Self {
        Self {
            params,
            reader: FrameReader::default(),
            out: Vec::new(),
            seq: 0,
            version_out: PROTOCOL_VERSION,
            configured: false,
            last_valid_us: None,
            last_command: None,
            echo_seq: 0,
            replies_owed: 0,
            acks_owed: 0,
            watchdog_tripped: false,
            estop_input: false,
            corrupt_frames: 0,
            frames_in: 0,
        }
    }

    /// Frames in the board's answers carry this version (a firmware of
    /// another version; the emulator's switch).
    pub fn speak_version(&mut self, version: u8) {
        self.version_out = version;
    }

    /// The hardware emergency-stop input.
    pub fn set_estop_input(&mut self, pressed: bool) {
        self.estop_input = pressed;
    }

    /// Valid frames and dropped ones so far.
    #[must_use]
    pub fn frame_counts(&self) -> (u64, u64) {
        (self.frames_in, self.corrupt_frames)
    }

    /// Bytes from the host.
    pub fn receive(&mut self, now_us: u64, bytes: &[u8]) {
        let mut frames = Vec::new();
        self.reader.push::<HostFrame>(bytes, &mut |f| frames.push(f));
        for f in frames {
            match f {
                Ok(frame) => self.take(now_us, frame),
                // Another version or a corrupt frame: never acted on.
                Err(_) => self.corrupt_frames += 1,
            }
        }
    }

    fn take(&mut self, now_us: u64, frame: Frame<HostFrame>) {
        self.frames_in += 1;
        self.last_valid_us = Some(now_us);
        self.echo_seq = frame.seq;
        match frame.body {
            HostFrame::Hello { arm } => {
                if arm == self.params.arm {
                    self.configured = true;
                }
                self.acks_owed += 1;
            }
            HostFrame::Command(c) => {
                if self.configured {
                    self.last_command = Some(c);
                }
                self.replies_owed += 1;
            }
            HostFrame::Heartbeat => self.replies_owed += 1,
        }
    }

    fn watchdog_expired(&self, now_us: u64) -> bool {
        self.last_valid_us.is_none_or(|t| now_us.saturating_sub(t) > u64::from(self.params.watchdog_ms) * 1000)
    }

    /// What the loops do now.
    pub fn order(&mut self, now_us: u64) -> BoardOrder {
        if self.configured && self.last_command.is_some() && self.watchdog_expired(now_us) {
            self.watchdog_tripped = true;
        }
        match self.last_command {
            Some(c) if self.configured && !self.watchdog_expired(now_us) && !self.estop_input => BoardOrder::Follow(c.to_arm()),
            _ => BoardOrder::Hold,
        }
    }

    /// The last command followed, in the agent's units (a holding board
    /// keeps its pressure set point and gripper).
    #[must_use]
    pub fn last_command(&self) -> Option<ArmCommand> {
        self.last_command.map(|c| c.to_arm())
    }

    /// The fault flags now.
    #[must_use]
    pub fn faults(&self, now_us: u64) -> u16 {
        let mut f = 0;
        if self.estop_input {
            f |= board_faults::ESTOP_INPUT;
        }
        if !self.configured {
            f |= board_faults::NOT_CONFIGURED;
        }
        if self.watchdog_tripped || (self.configured && self.last_command.is_some() && self.watchdog_expired(now_us)) {
            f |= board_faults::WATCHDOG;
        }
        f
    }

    /// The frames owed to the host (an acknowledgement per hello, a
    /// measurement per command or heartbeat), encoded for the wire.
    pub fn answer(&mut self, now_us: u64, sensors: &ArmSensors) -> Vec<u8> {
        let mut faults = self.faults(now_us);
        if matches!(sensors.fault, Some(vinebank_model::ArmFault::Burst { .. })) {
            faults |= board_faults::OVERPRESSURE;
        }
        // A trip is reported once in the answer to the frame that ended
        // it, then cleared.
        if self.replies_owed > 0 && self.configured && !self.watchdog_expired(now_us) {
            self.watchdog_tripped = false;
        }
        for _ in 0..std::mem::take(&mut self.acks_owed) {
            self.seq = self.seq.wrapping_add(1);
            let body = BoardFrame::HelloAck { arm: self.params.arm, firmware: self.params.firmware, watchdog_ms: self.params.watchdog_ms };
            self.out.extend_from_slice(&encode_as(&Frame { seq: self.seq, body }, self.version_out));
        }
        let time_us = (now_us & u64::from(u32::MAX)) as u32;
        for _ in 0..std::mem::take(&mut self.replies_owed) {
            self.seq = self.seq.wrapping_add(1);
            let body = BoardFrame::Measurement(BoardMeasurement::from_sensors(sensors, time_us, self.echo_seq, faults));
            self.out.extend_from_slice(&encode_as(&Frame { seq: self.seq, body }, self.version_out));
        }
        std::mem::take(&mut self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::encode;

    fn sensors() -> ArmSensors {
        ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: [5.0, 2.0, 0.0],
            length_m: 0.8,
            pressure_pa: 9_000.0,
            gripper_holding: true,
            fault: None,
        }
    }

    fn command_frame(seq: u16) -> Vec<u8> {
        let c =
            BoardCommand { steer_motor_mdeg: [1000, 0, 0], rope_speed_um_s: 10_000, pressure_setpoint_pa: 12_000, gripper_closed: true };
        encode(&Frame { seq, body: HostFrame::Command(c) })
    }

    #[test]
    fn a_board_follows_only_once_configured_and_holds_when_the_host_goes_quiet() {
        let mut b = BoardLink::new(BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 });
        b.receive(0, &command_frame(1));
        assert_eq!(b.order(0), BoardOrder::Hold, "no hello yet");
        assert!(b.faults(0) & board_faults::NOT_CONFIGURED != 0);
        b.receive(1_000, &encode(&Frame { seq: 2, body: HostFrame::Hello { arm: 0 } }));
        b.receive(2_000, &command_frame(3));
        assert!(matches!(b.order(2_000), BoardOrder::Follow(c) if c.rope_speed_mps > 0.0));
        assert_eq!(b.order(102_000), BoardOrder::Follow(b.last_command().unwrap()), "at the watchdog time: still following");
        assert_eq!(b.order(102_001), BoardOrder::Hold, "past it: hold");
        assert!(b.faults(102_001) & board_faults::WATCHDOG != 0);
    }

    #[test]
    fn the_hardware_stop_holds_the_board_and_is_reported() {
        let mut b = BoardLink::new(BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 });
        b.receive(0, &encode(&Frame { seq: 1, body: HostFrame::Hello { arm: 0 } }));
        b.receive(1, &command_frame(2));
        b.set_estop_input(true);
        assert_eq!(b.order(2), BoardOrder::Hold);
        assert_eq!(b.faults(2) & board_faults::ESTOP_INPUT, board_faults::ESTOP_INPUT);
    }

    #[test]
    fn a_holding_board_keeps_the_pressure_between_buckling_and_the_limit_and_keeps_its_fruit() {
        let last = ArmCommand { steer_motor_deg: [9.0; 3], rope_speed_mps: 0.1, pressure_setpoint_pa: 2_000.0, gripper_closed: true };
        let h = hold_command(&sensors(), Some(&last), 6_000.0, 14_000.0);
        assert_eq!(h.steer_motor_deg, [5.0, 2.0, 0.0], "motors hold where they are");
        assert_eq!(h.rope_speed_mps, 0.0);
        assert_eq!(h.pressure_setpoint_pa, 6_000.0, "raised to the buckling floor");
        assert!(h.gripper_closed, "does not drop the fruit");
        let over = ArmCommand { pressure_setpoint_pa: 20_000.0, ..last };
        assert_eq!(hold_command(&sensors(), Some(&over), 6_000.0, 14_000.0).pressure_setpoint_pa, 14_000.0);
    }

    #[test]
    fn every_command_gets_one_measurement_echoing_it() {
        let mut b = BoardLink::new(BoardLinkParams { arm: 3, firmware: 1, watchdog_ms: 100 });
        b.receive(0, &encode(&Frame { seq: 10, body: HostFrame::Hello { arm: 3 } }));
        b.receive(1, &command_frame(11));
        b.receive(2, &command_frame(12));
        let wire = b.answer(3, &sensors());
        let mut got = Vec::new();
        FrameReader::default().push::<BoardFrame>(&wire, &mut |f| got.push(f.unwrap().body));
        assert!(matches!(got[0], BoardFrame::HelloAck { arm: 3, .. }));
        assert_eq!(got.len(), 3);
        assert!(matches!(got[2], BoardFrame::Measurement(m) if m.echo_seq == 12 && m.length_um == 800_000));
    }
}
