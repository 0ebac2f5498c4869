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

/// The board's own range for every set point, in the units on the wire:
/// applied to whatever the host sends, before the loops see it (the
/// host's limits are the tighter rule; these are the firmware's envelope,
/// from the arm's build, so a host with a bug, or a frame that slipped
/// past the CRC, cannot drive a motor past its stop or the pressure out of
/// its range).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardLimits {
    /// Each steering motor's range, millidegrees.
    pub steer_motor_mdeg: [i32; 2],
    /// The largest rope speed either way, micrometres per second.
    pub rope_speed_max_um_s: u32,
    /// The length range, micrometres: at its end the rope only moves back.
    pub length_um: [u32; 2],
    /// The pressure set point's range, Pa: the floor keeps the empty arm
    /// from buckling at its shortest, the ceiling is the operating limit.
    pub pressure_pa: [u32; 2],
}

impl BoardLimits {
    /// No limit at all (a board without a configured range; tests).
    pub const NONE: Self = Self {
        steer_motor_mdeg: [i32::MIN, i32::MAX],
        rope_speed_max_um_s: u32::MAX,
        length_um: [0, u32::MAX],
        pressure_pa: [0, u32::MAX],
    };

    /// `c` inside the range, with the board's last measured length
    /// (`None`: unknown, the rope stays still); whether anything was changed.
    #[must_use]
    pub fn apply(&self, c: BoardCommand, length_um: Option<u32>) -> (BoardCommand, bool) {
        let [lo, hi] = self.steer_motor_mdeg;
        let steer = c.steer_motor_mdeg.map(|m| m.clamp(lo, hi));
        let max = i32::try_from(self.rope_speed_max_um_s).unwrap_or(i32::MAX);
        let mut rope = c.rope_speed_um_s.clamp(-max, max);
        match length_um {
            Some(l) if (l >= self.length_um[1] && rope > 0) || (l <= self.length_um[0] && rope < 0) => rope = 0,
            // Unknown length: still, unless the board has no range at all.
            None if self.length_um != Self::NONE.length_um => rope = 0,
            None => {}
            Some(_) => {}
        }
        let pressure = c.pressure_setpoint_pa.clamp(self.pressure_pa[0], self.pressure_pa[1]);
        let limited = BoardCommand { steer_motor_mdeg: steer, rope_speed_um_s: rope, pressure_setpoint_pa: pressure, ..c };
        // A rope held still for want of a measured length is not the host's fault.
        let changed =
            steer != c.steer_motor_mdeg || pressure != c.pressure_setpoint_pa || (rope != c.rope_speed_um_s && length_um.is_some());
        (limited, changed)
    }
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
    limits: BoardLimits,
    /// The length the board last measured, micrometres.
    length_um: Option<u32>,
    /// Commands the limits changed, and whether the one followed now was.
    limited_commands: u64,
    limiting: bool,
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
            limits: BoardLimits::NONE,
            length_um: None,
            limited_commands: 0,
            limiting: false,
        }
    }

    /// The same board with its own set-point range.
    #[must_use]
    pub fn with_limits(mut self, limits: BoardLimits) -> Self {
        self.limits = limits;
        self
    }

    /// Host commands the board's range changed so far.
    #[must_use]
    pub fn limited_commands(&self) -> u64 {
        self.limited_commands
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
                    let (within, changed) = self.limits.apply(c, self.length_um);
                    self.limited_commands += u64::from(changed);
                    self.limiting = changed;
                    self.last_command = Some(within);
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
        if self.limiting {
            f |= board_faults::LIMITED;
        }
        f
    }

    /// The frames owed to the host (an acknowledgement per hello, a
    /// measurement per command or heartbeat), encoded for the wire.
    pub fn answer(&mut self, now_us: u64, sensors: &ArmSensors) -> Vec<u8> {
        self.length_um = (sensors.length_m.is_finite() && sensors.length_m >= 0.0)
            .then(|| (sensors.length_m * 1e6).round().min(f64::from(u32::MAX)) as u32);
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

    fn limits() -> BoardLimits {
        BoardLimits {
            steer_motor_mdeg: [-30_000, 400_000],
            rope_speed_max_um_s: 50_000,
            length_um: [200_000, 1_500_000],
            pressure_pa: [5_000, 14_000],
        }
    }

    fn configured(limits: BoardLimits) -> BoardLink {
        let mut b = BoardLink::new(BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 }).with_limits(limits);
        b.receive(0, &encode(&Frame { seq: 1, body: HostFrame::Hello { arm: 0 } }));
        b
    }

    fn send(b: &mut BoardLink, seq: u16, c: BoardCommand) -> u16 {
        b.receive(u64::from(seq), &encode(&Frame { seq, body: HostFrame::Command(c) }));
        let wire = b.answer(u64::from(seq), &sensors());
        let mut faults = 0;
        FrameReader::default().push::<BoardFrame>(&wire, &mut |f| {
            if let Ok(Frame { body: BoardFrame::Measurement(m), .. }) = f {
                faults = m.faults;
            }
        });
        faults
    }

    #[test]
    fn a_board_follows_an_out_of_range_command_clamped_to_its_own_range_and_says_so() {
        let mut b = configured(limits());
        let _ = b.answer(0, &sensors()); // the board measures its length (0.8 m)
        let wild = BoardCommand {
            steer_motor_mdeg: [-90_000, 999_000, 1_000],
            rope_speed_um_s: -900_000,
            pressure_setpoint_pa: 90_000,
            gripper_closed: true,
        };
        let faults = send(&mut b, 2, wild);
        assert!(faults & board_faults::LIMITED != 0, "the measurement says the command was limited");
        let BoardOrder::Follow(c) = b.order(2) else { panic!("follows") };
        assert_eq!(c.steer_motor_deg, [-30.0, 400.0, 1.0]);
        assert_eq!(c.rope_speed_mps, -0.05);
        assert_eq!(c.pressure_setpoint_pa, 14_000.0);
        assert!(c.gripper_closed);
        assert_eq!(b.limited_commands(), 1);
        // A command inside the range clears the flag.
        let good = BoardCommand {
            steer_motor_mdeg: [0, 1_000, 2_000],
            rope_speed_um_s: 10_000,
            pressure_setpoint_pa: 9_000,
            gripper_closed: false,
        };
        assert_eq!(send(&mut b, 3, good) & board_faults::LIMITED, 0);
        assert_eq!(b.limited_commands(), 1);
    }

    #[test]
    fn at_the_end_of_its_length_the_rope_only_moves_back_and_with_no_length_it_stays_still() {
        let mut b = configured(BoardLimits { length_um: [200_000, 800_000], ..limits() });
        let _ = b.answer(0, &sensors()); // 0.8 m: the longest
        let grow = BoardCommand { steer_motor_mdeg: [0; 3], rope_speed_um_s: 20_000, pressure_setpoint_pa: 9_000, gripper_closed: false };
        assert!(send(&mut b, 2, grow) & board_faults::LIMITED != 0);
        assert!(matches!(b.order(2), BoardOrder::Follow(c) if c.rope_speed_mps == 0.0), "no growing past the end");
        let back = BoardCommand { rope_speed_um_s: -20_000, ..grow };
        assert_eq!(send(&mut b, 3, back) & board_faults::LIMITED, 0);
        assert!(matches!(b.order(3), BoardOrder::Follow(c) if c.rope_speed_mps == -0.02));
        let mut blind = configured(limits()); // has measured nothing yet
        blind.receive(5, &encode(&Frame { seq: 2, body: HostFrame::Command(grow) }));
        assert!(matches!(blind.order(5), BoardOrder::Follow(c) if c.rope_speed_mps == 0.0), "length unknown: the rope stays still");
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
