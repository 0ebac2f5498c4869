//! The host's side of the link: it opens the link with a hello, checks the
//! board's protocol version and arm, sends set points, turns measurements
//! into the agent's sensors and says when the board is silent or faulted.

use crate::board_faults;
use crate::frame::{BoardCommand, BoardFrame, BoardMeasurement, Frame, FrameError, FrameReader, HostFrame, encode};
use crate::tuning::{ROUND_TRIPS_KEPT, SENT_KEPT};
use std::collections::VecDeque;
use vinebank_model::{ArmCommand, ArmFault, ArmSensors, BoardRefusal};

/// The host's link settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HostLinkParams {
    /// The arm this host drives (the board must say the same).
    pub arm: u16,
    /// No valid board frame for this long and the arm is faulted, s.
    pub silent_timeout_s: f64,
    /// How often a hello is repeated while the board has not answered, s.
    pub hello_period_s: f64,
}

impl HostLinkParams {
    /// Arm `arm` with a 100 ms watchdog and a hello every 50 ms.
    #[must_use]
    pub fn for_arm(arm: u16) -> Self {
        Self { arm, silent_timeout_s: 0.1, hello_period_s: 0.05 }
    }
}

/// Where the link is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// Hello sent, no answer yet (or the board restarted).
    Opening,
    /// The board answered for our arm in our version.
    Open {
        /// The board's firmware build.
        firmware: u16,
        /// The board's own watchdog, ms.
        board_watchdog_ms: u16,
    },
    /// The board will not do: the link stays shut until the host restarts.
    Refused(BoardRefusal),
}

/// What the link has seen, for status and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Valid frames from the board.
    pub frames_in: u64,
    /// Frames sent to the board.
    pub frames_out: u64,
    /// Frames dropped as corrupt (bad COBS, CRC, length, kind): never acted on.
    pub corrupt_frames: u64,
    /// Board frames missed, from gaps in their sequence numbers.
    pub missed_frames: u64,
    /// Times the board was seen to restart.
    pub board_resets: u64,
    /// Times the board went silent past the timeout.
    pub silences: u64,
    /// Commands refused before the wire (not finite or out of range).
    pub unsendable_commands: u64,
    /// Measurements that said the board clamped the command it follows to
    /// its own range (`limited`: the board's envelope caught what the
    /// host's limits let through; not a fault, the arm goes on).
    pub limited_by_board: u64,
}

/// The link at a glance, for the agent's status.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkStatus {
    /// Where the link is.
    pub state: LinkState,
    /// Counters.
    pub counters: LinkCounters,
    /// Time since the last valid board frame, s (None before the first).
    pub silent_s: Option<f64>,
    /// The board's fault flags, by name.
    pub board_faults: Vec<&'static str>,
    /// Command-to-measurement round trips seen lately, s (oldest first).
    pub round_trips_s: Vec<f64>,
}

/// The host's side of one serial link.
#[derive(Debug, Clone)]
pub struct HostLink {
    params: HostLinkParams,
    state: LinkState,
    reader: FrameReader,
    out: Vec<u8>,
    seq: u16,
    opened_s: Option<f64>,
    last_hello_s: Option<f64>,
    last_heard_s: Option<f64>,
    last_board_seq: Option<u16>,
    latest: Option<BoardMeasurement>,
    silent: bool,
    counters: LinkCounters,
    sent: VecDeque<(u16, f64)>,
    round_trips_s: VecDeque<f64>,
}

impl HostLink {
    /// A link not yet opened: the first [`HostLink::command`] sends the hello.
    #[must_use]
    pub fn new(params: HostLinkParams) -> Self {
        Self {
            params,
            state: LinkState::Opening,
            reader: FrameReader::default(),
            out: Vec::new(),
            seq: 0,
            opened_s: None,
            last_hello_s: None,
            last_heard_s: None,
            last_board_seq: None,
            latest: None,
            silent: false,
            counters: LinkCounters::default(),
            sent: VecDeque::new(),
            round_trips_s: VecDeque::new(),
        }
    }

    /// Where the link is.
    #[must_use]
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// The counters.
    #[must_use]
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    fn send(&mut self, now_s: f64, body: HostFrame) {
        self.seq = self.seq.wrapping_add(1);
        self.out.extend_from_slice(&encode(&Frame { seq: self.seq, body }));
        self.counters.frames_out += 1;
        if self.sent.len() == SENT_KEPT {
            self.sent.pop_front();
        }
        self.sent.push_back((self.seq, now_s));
    }

    /// This period's command: sent if the link is open, otherwise a hello
    /// (repeated every `hello_period_s`) goes instead. A command that cannot
    /// be put on the wire is counted and a heartbeat keeps the board's
    /// watchdog fed (the board holds its last set points).
    pub fn command(&mut self, now_s: f64, cmd: &ArmCommand) {
        self.send_period(now_s, Some(cmd));
    }

    /// Keeps the link alive without a command: a hello while opening, a
    /// heartbeat once open (the board answers with a measurement and holds
    /// its last set points). A driver uses it to open the link and read the
    /// arm before its first command.
    pub fn keep_alive(&mut self, now_s: f64) {
        self.send_period(now_s, None);
    }

    /// One period's frame: a hello when due while opening; once open, the
    /// command (a heartbeat without one, or for one that cannot be sent).
    fn send_period(&mut self, now_s: f64, cmd: Option<&ArmCommand>) {
        self.opened_s.get_or_insert(now_s);
        match self.state {
            LinkState::Refused(_) => {}
            LinkState::Opening => {
                if self.last_hello_s.is_none_or(|t| now_s - t >= self.params.hello_period_s) {
                    self.last_hello_s = Some(now_s);
                    self.send(now_s, HostFrame::Hello { arm: self.params.arm });
                }
            }
            LinkState::Open { .. } => match cmd.map(BoardCommand::from_arm) {
                Some(Ok(c)) => self.send(now_s, HostFrame::Command(c)),
                Some(Err(_)) => {
                    self.counters.unsendable_commands += 1;
                    self.send(now_s, HostFrame::Heartbeat);
                }
                None => self.send(now_s, HostFrame::Heartbeat),
            },
        }
    }

    /// Whether a measurement has come since the link opened (or ever).
    #[must_use]
    pub fn has_measurement(&self) -> bool {
        self.latest.is_some()
    }

    /// The bytes to write to the port (taken: the next call starts empty).
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    /// Bytes read from the port, in whatever pieces they came.
    pub fn receive(&mut self, now_s: f64, bytes: &[u8]) {
        let mut frames = Vec::new();
        self.reader.push::<BoardFrame>(bytes, &mut |f| frames.push(f));
        for f in frames {
            match f {
                Ok(frame) => self.take_frame(now_s, frame),
                Err(FrameError::UnknownVersion { found, ours }) => {
                    self.state = LinkState::Refused(BoardRefusal::Version { board: found, host: ours });
                }
                Err(_) => self.counters.corrupt_frames += 1,
            }
        }
    }

    fn take_frame(&mut self, now_s: f64, frame: Frame<BoardFrame>) {
        if let LinkState::Refused(_) = self.state {
            return;
        }
        self.counters.frames_in += 1;
        if let Some(last) = self.last_board_seq {
            let gap = frame.seq.wrapping_sub(last);
            // A small forward gap is frames lost on the way; anything else
            // is a board that restarted its count.
            if (2..1000).contains(&gap) {
                self.counters.missed_frames += u64::from(gap - 1);
            }
        }
        self.last_board_seq = Some(frame.seq);
        self.last_heard_s = Some(now_s);
        self.silent = false;
        match frame.body {
            BoardFrame::HelloAck { arm, firmware, watchdog_ms } => {
                if arm == self.params.arm {
                    self.state = LinkState::Open { firmware, board_watchdog_ms: watchdog_ms };
                } else {
                    self.state = LinkState::Refused(BoardRefusal::WrongArm { board: arm, host: self.params.arm });
                }
            }
            BoardFrame::Measurement(m) => {
                if m.faults & board_faults::LIMITED != 0 {
                    self.counters.limited_by_board += 1;
                }
                if m.faults & board_faults::NOT_CONFIGURED != 0 && matches!(self.state, LinkState::Open { .. }) {
                    // The board restarted under us: open again.
                    self.counters.board_resets += 1;
                    self.state = LinkState::Opening;
                    self.last_hello_s = None;
                }
                if let Some(&(_, sent_s)) = self.sent.iter().find(|(seq, _)| *seq == m.echo_seq) {
                    if self.round_trips_s.len() == ROUND_TRIPS_KEPT {
                        self.round_trips_s.pop_front();
                    }
                    self.round_trips_s.push_back(now_s - sent_s);
                    self.sent.retain(|(seq, _)| seq.wrapping_sub(m.echo_seq) < 0x8000 && *seq != m.echo_seq);
                }
                self.latest = Some(m);
            }
        }
    }

    /// The fault the link puts on the arm now, if any: refused, silent past
    /// the timeout (or never heard), not open yet, or the board's own flags.
    #[must_use]
    pub fn fault(&mut self, now_s: f64) -> Option<ArmFault> {
        if let LinkState::Refused(refusal) = self.state {
            return Some(ArmFault::BoardRefused { refusal });
        }
        let since = self.last_heard_s.or(self.opened_s).unwrap_or(now_s);
        let silent_s = now_s - since;
        if silent_s > self.params.silent_timeout_s || self.last_heard_s.is_none() {
            if !self.silent && self.last_heard_s.is_some() {
                self.counters.silences += 1;
            }
            self.silent = self.last_heard_s.is_some();
            return Some(ArmFault::BoardSilent { silent_ms: (silent_s * 1000.0).round().clamp(0.0, f64::from(u32::MAX)) as u32 });
        }
        match (self.state, self.latest) {
            (LinkState::Opening, _) | (_, None) => Some(ArmFault::BoardFault { flags: board_faults::NOT_CONFIGURED }),
            // `limited` is the board's report, not a fault: it follows the clamped command.
            (_, Some(m)) if m.faults & !board_faults::LIMITED != 0 => Some(ArmFault::BoardFault { flags: m.faults }),
            _ => None,
        }
    }

    /// The agent's sensors now: the latest measurement (straight and still
    /// before the first) with the link's fault; no tip (a tracker gives that).
    #[must_use]
    pub fn sensors(&mut self, now_s: f64) -> ArmSensors {
        let fault = self.fault(now_s);
        let mut s = self.latest.map_or(
            ArmSensors {
                tip_position_m: None,
                tip_sample_fresh: false,
                steer_motor_deg: [0.0; 3],
                length_m: f64::NAN,
                pressure_pa: f64::NAN,
                gripper_holding: false,
                fault: None,
            },
            |m| m.to_sensors(),
        );
        s.fault = fault;
        s
    }

    /// The link at a glance.
    #[must_use]
    pub fn status(&self, now_s: f64) -> LinkStatus {
        LinkStatus {
            state: self.state,
            counters: self.counters,
            silent_s: self.last_heard_s.map(|t| now_s - t),
            board_faults: self.latest.map(|m| board_faults::names(m.faults)).unwrap_or_default(),
            round_trips_s: self.round_trips_s.iter().copied().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::{BoardLink, BoardLinkParams};
    use crate::frame::encode_as;

    fn board_sensors() -> ArmSensors {
        ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: [1.0, 0.0, 0.0],
            length_m: 0.5,
            pressure_pa: 10_000.0,
            gripper_holding: false,
            fault: None,
        }
    }

    /// One exchange: the host's command out, through the board, its answer back.
    fn exchange(host: &mut HostLink, board: &mut BoardLink, now_s: f64, cmd: &ArmCommand) -> Option<ArmCommand> {
        host.command(now_s, cmd);
        let bytes = host.take_output();
        board.receive((now_s * 1e6) as u64, &bytes);
        let order = board.order((now_s * 1e6) as u64);
        let answer = board.answer((now_s * 1e6) as u64, &board_sensors());
        host.receive(now_s + 0.001, &answer);
        match order {
            crate::BoardOrder::Follow(c) => Some(c),
            crate::BoardOrder::Hold => None,
        }
    }

    #[test]
    fn a_link_opens_with_a_hello_and_then_carries_commands() {
        let mut host = HostLink::new(HostLinkParams::for_arm(2));
        let mut board = BoardLink::new(BoardLinkParams { arm: 2, firmware: 7, watchdog_ms: 100 });
        let cmd = ArmCommand { rope_speed_mps: 0.02, ..ArmCommand::relaxed(10_000.0) };
        assert!(exchange(&mut host, &mut board, 0.0, &cmd).is_none(), "the first frame is the hello");
        assert_eq!(host.state(), LinkState::Open { firmware: 7, board_watchdog_ms: 100 });
        let followed = exchange(&mut host, &mut board, 0.005, &cmd).expect("the board follows once open");
        assert!((followed.rope_speed_mps - 0.02).abs() < 1e-6);
        assert_eq!(host.fault(0.006), None);
        let s = host.sensors(0.006);
        assert_eq!(s.length_m, 0.5);
        assert_eq!(host.status(0.006).round_trips_s.len(), 1, "the command timed by its echo");
    }

    #[test]
    fn a_silent_board_is_a_fault_within_the_timeout_and_clears_when_heard() {
        let mut host = HostLink::new(HostLinkParams::for_arm(0));
        let mut board = BoardLink::new(BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 });
        let cmd = ArmCommand::relaxed(10_000.0);
        exchange(&mut host, &mut board, 0.0, &cmd);
        exchange(&mut host, &mut board, 0.005, &cmd);
        assert_eq!(host.fault(0.05), None);
        match host.fault(0.107) {
            Some(ArmFault::BoardSilent { silent_ms }) => assert!((100..=102).contains(&silent_ms), "{silent_ms}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(host.counters().silences, 1);
        assert_eq!(board.order(150_000), crate::BoardOrder::Hold, "the board's loop holds meanwhile");
        exchange(&mut host, &mut board, 0.2, &cmd);
        // The board's own watchdog tripped meanwhile: it says so, and holds
        // until a command comes.
        assert!(matches!(host.fault(0.202), Some(ArmFault::BoardFault { flags }) if flags & board_faults::WATCHDOG != 0));
        exchange(&mut host, &mut board, 0.205, &cmd);
        assert_eq!(host.fault(0.207), None);
    }

    #[test]
    fn a_board_of_another_version_or_arm_is_refused_by_name() {
        let mut host = HostLink::new(HostLinkParams::for_arm(1));
        host.command(0.0, &ArmCommand::relaxed(1.0));
        host.receive(0.001, &encode_as(&Frame { seq: 1, body: BoardFrame::HelloAck { arm: 1, firmware: 1, watchdog_ms: 100 } }, 3));
        assert_eq!(
            host.fault(0.002),
            Some(ArmFault::BoardRefused { refusal: BoardRefusal::Version { board: 3, host: crate::PROTOCOL_VERSION } })
        );
        let text = host.fault(0.002).unwrap().to_string();
        assert!(text.contains("version 3") && text.contains("host 2"), "{text}");

        let mut host = HostLink::new(HostLinkParams::for_arm(1));
        let mut board = BoardLink::new(BoardLinkParams { arm: 4, firmware: 1, watchdog_ms: 100 });
        assert!(exchange(&mut host, &mut board, 0.0, &ArmCommand::relaxed(1.0)).is_none());
        assert_eq!(host.fault(0.002), Some(ArmFault::BoardRefused { refusal: BoardRefusal::WrongArm { board: 4, host: 1 } }));
        assert!(exchange(&mut host, &mut board, 0.005, &ArmCommand::relaxed(1.0)).is_none(), "nothing is sent to the wrong board");
    }

    #[test]
    fn keep_alive_opens_the_link_and_reads_the_arm_without_commanding_it() {
        let mut host = HostLink::new(HostLinkParams::for_arm(0));
        let mut board = BoardLink::new(BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 });
        for i in 0..2 {
            let t = f64::from(i) * 0.005;
            host.keep_alive(t);
            board.receive((t * 1e6) as u64, &host.take_output());
            assert_eq!(board.order((t * 1e6) as u64), crate::BoardOrder::Hold, "no command yet");
            host.receive(t + 0.001, &board.answer((t * 1e6) as u64, &board_sensors()));
        }
        assert!(host.has_measurement());
        assert_eq!(host.sensors(0.007).length_m, 0.5);
    }

    #[test]
    fn a_restarted_board_is_opened_again() {
        let mut host = HostLink::new(HostLinkParams::for_arm(0));
        let params = BoardLinkParams { arm: 0, firmware: 1, watchdog_ms: 100 };
        let mut board = BoardLink::new(params);
        let cmd = ArmCommand::relaxed(10_000.0);
        exchange(&mut host, &mut board, 0.0, &cmd);
        assert!(exchange(&mut host, &mut board, 0.005, &cmd).is_some());
        board = BoardLink::new(params);
        assert!(exchange(&mut host, &mut board, 0.010, &cmd).is_none(), "a fresh board ignores commands");
        assert_eq!(host.counters().board_resets, 1);
        assert_eq!(host.state(), LinkState::Opening);
        exchange(&mut host, &mut board, 0.015, &cmd);
        assert!(exchange(&mut host, &mut board, 0.020, &cmd).is_some(), "open again after the hello");
    }

    #[test]
    fn corrupt_bytes_are_counted_and_never_acted_on() {
        let mut host = HostLink::new(HostLinkParams::for_arm(0));
        host.command(0.0, &ArmCommand::relaxed(1.0));
        let mut ack = encode(&Frame { seq: 1, body: BoardFrame::HelloAck { arm: 0, firmware: 1, watchdog_ms: 100 } });
        ack[3] ^= 0x10;
        host.receive(0.001, &ack);
        assert_eq!(host.counters().corrupt_frames, 1);
        assert_eq!(host.state(), LinkState::Opening);
    }
}
