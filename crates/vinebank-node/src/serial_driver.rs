//! A real arm on a serial link: the protocol's host side
//! ([`vinebank_serial::HostLink`]) over a port, with the tip from a tracker
//! or, when no tracker sample is fresh, from the encoders through the
//! arm's model ([`vinebank_model::EncoderTipModel`]).
//!
//! The control loop calls [`RunnerDriver::before_step`] once a period: the
//! driver reads whatever the port holds (never waiting), then the agent
//! reads sensors and sends its command, which goes out at once. The board
//! answers each command with one measurement, read in the next period: the
//! agent acts on measurements one link period old.

use crate::NodeError;
use crate::driver::{RunnerDriver, SerialSpec};
use crate::tuning::{OPEN_WAIT_S, TIP_AHEAD_S, TIP_STALE_S};
use std::io::{Read, Write};
use std::time::Duration;
use vinebank_agent::{Agent, ArmDriver};
use vinebank_model::{ArmCommand, ArmSensors};
use vinebank_msg::{ArmId, DriverReport, Message, TipSample};
use vinebank_serial::{HostLink, HostLinkParams, LinkState};

/// The tracker's samples for one arm: the newest, and whether it is new.
/// A sample is used only inside a two-sided window: not dated ahead of the
/// agent's clock by more than [`TIP_AHEAD_S`], not older than
/// [`TIP_STALE_S`], and in order (newer than the last one taken).
#[derive(Debug, Clone, Default)]
pub struct TipFeed {
    latest: Option<([f64; 3], f64)>,
    fresh: bool,
    samples: u64,
    refused: u64,
    last_age_s: Option<f64>,
}

impl TipFeed {
    /// Takes a sample that arrived at `now_s`. Refused (and counted): one
    /// not finite, one dated ahead of `now_s` by more than [`TIP_AHEAD_S`]
    /// (used until its time passed, it would also have hidden every real
    /// sample behind it), and one not newer than the last taken.
    pub fn offer(&mut self, sample: &TipSample, now_s: f64) {
        let finite = sample.tip_arm_m.iter().chain([&sample.time_s]).all(|v| v.is_finite());
        let ahead = sample.time_s > now_s + TIP_AHEAD_S;
        let in_order = self.latest.is_none_or(|(_, t)| sample.time_s > t);
        if !finite || ahead || !in_order {
            self.refused += 1;
            return;
        }
        self.latest = Some((sample.tip_arm_m, sample.time_s));
        self.fresh = true;
        self.samples += 1;
    }

    /// Puts the newest sample (if not stale at `now_s`) into `sensors`,
    /// fresh once; true if it did.
    pub fn apply(&mut self, sensors: &mut ArmSensors, now_s: f64) -> bool {
        let Some((tip, t)) = self.latest else { return false };
        let age = now_s - t;
        self.last_age_s = Some(age);
        if age > TIP_STALE_S {
            return false;
        }
        sensors.tip_position_m = Some(nalgebra::Vector3::from(tip));
        sensors.tip_sample_fresh = std::mem::take(&mut self.fresh);
        true
    }
}

/// Where a real arm's tip came from in the last period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TipSource {
    /// A tracker's sample (fresh within 0.25 s).
    Tracker,
    /// The encoders through the arm's model (no fresh tracker sample).
    Encoders,
    /// Neither (the board not heard yet).
    None,
}

impl TipSource {
    /// As the status spells it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Tracker => "tracker",
            Self::Encoders => "encoders",
            Self::None => "none",
        }
    }
}

/// The encoders' tip estimate at the tracker's rate (the steering loop's
/// gains are set for samples at that rate, not at the link's).
#[derive(Debug, Clone)]
pub struct EncoderTip {
    model: vinebank_model::EncoderTipModel,
    period_s: f64,
    last_s: f64,
}

impl EncoderTip {
    /// The estimate of `model`, fresh every `period_s`.
    #[must_use]
    pub fn new(model: vinebank_model::EncoderTipModel, period_s: f64) -> Self {
        Self { model, period_s, last_s: f64::NEG_INFINITY }
    }

    /// Puts the estimate from `sensors`' encoders into them; true if it could.
    pub fn apply(&mut self, sensors: &mut ArmSensors, now_s: f64) -> bool {
        let Some(tip) = self.model.tip_m(sensors.steer_motor_deg, sensors.length_m, sensors.pressure_pa, sensors.gripper_holding) else {
            return false;
        };
        sensors.tip_position_m = Some(tip);
        sensors.tip_sample_fresh = now_s - self.last_s >= self.period_s;
        if sensors.tip_sample_fresh {
            self.last_s = now_s;
        }
        true
    }
}

/// A real arm's board on a serial port.
pub struct SerialArmDriver {
    name: String,
    arm: ArmId,
    port: Box<dyn serialport::SerialPort>,
    link: HostLink,
    tip: TipFeed,
    encoders: EncoderTip,
    tip_source: TipSource,
    now_s: f64,
    buf: Vec<u8>,
    io_errors: u64,
    period_s: f64,
}

impl std::fmt::Debug for SerialArmDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialArmDriver").field("name", &self.name).field("link", &self.link.state()).finish_non_exhaustive()
    }
}

impl SerialArmDriver {
    /// Opens the port for arm `arm`; the link is opened on the control
    /// thread ([`RunnerDriver::start`]).
    ///
    /// # Errors
    /// [`NodeError::SerialPort`] if the port cannot be opened.
    pub fn open(spec: &SerialSpec, arm: u16, encoders: EncoderTip) -> Result<Self, NodeError> {
        let port = serialport::new(&spec.device, spec.baud)
            .timeout(Duration::from_millis(1))
            .open()
            .map_err(|source| NodeError::SerialPort { device: spec.device.clone(), source })?;
        let mut params = HostLinkParams::for_arm(arm);
        params.silent_timeout_s = f64::from(spec.silent_timeout_ms) / 1000.0;
        Ok(Self {
            name: format!("serial:{}", spec.device),
            arm: ArmId(arm),
            port,
            link: HostLink::new(params),
            tip: TipFeed::default(),
            encoders,
            tip_source: TipSource::None,
            now_s: 0.0,
            buf: vec![0; 4096],
            io_errors: 0,
            period_s: 1.0 / spec.rate_hz,
        })
    }

    /// Opens the link and reads the arm once before the control loop
    /// starts (so the first period acts on a measurement, not on nothing),
    /// waiting up to `wait`; a board that does not answer by then is
    /// waited for by the loop, the arm faulted meanwhile.
    fn open_link(&mut self, wait: Duration, period_s: f64) {
        let start = std::time::Instant::now();
        while start.elapsed() < wait && !self.link.has_measurement() && !matches!(self.link.state(), LinkState::Refused(_)) {
            self.now_s = crate::clock::wall_now_s();
            self.link.keep_alive(self.now_s);
            let out = self.link.take_output();
            if !out.is_empty() && self.port.write_all(&out).is_err() {
                self.io_errors += 1;
            }
            std::thread::sleep(Duration::from_secs_f64(period_s));
            self.now_s = crate::clock::wall_now_s();
            self.read_port();
        }
    }

    /// Reads what the port holds at `now_s` (never waiting); the next
    /// [`ArmDriver::sensors`] and [`ArmDriver::command`] are at `now_s`.
    pub fn poll(&mut self, now_s: f64) {
        self.now_s = now_s;
        self.read_port();
    }

    /// Opens the link (as the control loop's start does), waiting up to 2 s
    /// for the board's first measurement.
    pub fn open_link_now(&mut self) {
        self.open_link(Duration::from_secs_f64(OPEN_WAIT_S), self.period_s);
    }

    /// Whether the link is open and the board measured at least once.
    #[must_use]
    pub fn link_ready(&self) -> bool {
        matches!(self.link.state(), LinkState::Open { .. }) && self.link.has_measurement()
    }

    /// The link's state, for a caller's message.
    #[must_use]
    pub fn link_state(&self) -> LinkState {
        self.link.state()
    }

    fn read_port(&mut self) {
        loop {
            let waiting = match self.port.bytes_to_read() {
                Ok(n) => n as usize,
                Err(_) => {
                    self.io_errors += 1;
                    return;
                }
            };
            if waiting == 0 {
                return;
            }
            let n = waiting.min(self.buf.len());
            match self.port.read(&mut self.buf[..n]) {
                Ok(0) => return,
                Ok(got) => self.link.receive(self.now_s, &self.buf[..got]),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return,
                Err(_) => {
                    self.io_errors += 1;
                    return;
                }
            }
        }
    }
}

impl ArmDriver for SerialArmDriver {
    fn sensors(&mut self) -> ArmSensors {
        let mut s = self.link.sensors(self.now_s);
        self.tip_source = if self.tip.apply(&mut s, self.now_s) {
            TipSource::Tracker
        } else if self.encoders.apply(&mut s, self.now_s) {
            TipSource::Encoders
        } else {
            TipSource::None
        };
        s
    }

    fn command(&mut self, cmd: &ArmCommand) {
        self.link.command(self.now_s, cmd);
        let out = self.link.take_output();
        if !out.is_empty() && self.port.write_all(&out).is_err() {
            self.io_errors += 1;
        }
    }
}

impl RunnerDriver for SerialArmDriver {
    fn take(&mut self, msg: &Message) -> bool {
        match msg {
            Message::TipSample(t) if t.arm == self.arm => {
                self.tip.offer(t, self.now_s);
                true
            }
            Message::TipSample(_) | Message::AppleTruth(_) => true, // not ours: a real arm meets the real apple
            _ => false,
        }
    }

    fn start(&mut self) {
        self.open_link(Duration::from_secs_f64(OPEN_WAIT_S), self.period_s);
    }

    fn before_step(&mut self, _agent: &Agent, t_s: f64) {
        self.poll(t_s);
    }

    fn report(&self, now_s: f64) -> Option<DriverReport> {
        let st = self.link.status(now_s);
        let mut trips: Vec<f64> = st.round_trips_s.iter().map(|s| s * 1000.0).collect();
        trips.sort_by(f64::total_cmp);
        let (link, firmware) = match st.state {
            LinkState::Opening => ("opening".to_owned(), None),
            LinkState::Open { firmware, .. } => ("open".to_owned(), Some(firmware)),
            LinkState::Refused(why) => (format!("refused: {why}"), None),
        };
        Some(DriverReport {
            driver: self.name.clone(),
            link,
            firmware,
            frames_in: st.counters.frames_in,
            frames_out: st.counters.frames_out,
            corrupt_frames: st.counters.corrupt_frames,
            missed_frames: st.counters.missed_frames,
            board_resets: st.counters.board_resets,
            silences: st.counters.silences,
            board_faults: st.board_faults.iter().map(|s| (*s).to_owned()).collect(),
            round_trip_p50_ms: trips.get(trips.len() / 2).copied(),
            round_trip_max_ms: trips.last().copied(),
            tip_source: self.tip_source.name().to_owned(),
            tip_samples: self.tip.samples,
            tip_refused: self.tip.refused,
            tip_age_s: self.tip.last_age_s,
            io_errors: self.io_errors,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_encoder_estimate_is_fresh_at_the_trackers_rate_and_needs_readings() {
        let bank = vinebank_config::BankConfig::embedded_default();
        let arm = &bank.arms[0];
        let mut est = EncoderTip::new(arm.config.encoder_tip_model(&arm.mount), 1.0 / 120.0);
        let base = ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: [0.0; 3],
            length_m: 0.5,
            pressure_pa: 50_000.0,
            gripper_holding: false,
            fault: None,
        };
        let fresh: Vec<bool> = (0..10)
            .map(|i| {
                let mut s = base;
                assert!(est.apply(&mut s, f64::from(i) * 0.005));
                assert!((s.tip_position_m.unwrap().norm() - 0.5).abs() < 1e-9);
                s.tip_sample_fresh
            })
            .collect();
        assert_eq!(fresh.iter().filter(|f| **f).count(), 5, "every other 5 ms period at 120 Hz: {fresh:?}");
        let mut unknown = ArmSensors { length_m: f64::NAN, ..base };
        assert!(!est.apply(&mut unknown, 1.0), "no estimate without a length");
    }

    /// Sensors of an arm at 0.5 m that know no tip.
    fn no_tip() -> ArmSensors {
        ArmSensors {
            tip_position_m: None,
            tip_sample_fresh: false,
            steer_motor_deg: [0.0; 3],
            length_m: 0.5,
            pressure_pa: 1.0,
            gripper_holding: false,
            fault: None,
        }
    }

    #[test]
    fn a_tip_sample_is_fresh_once_and_a_stale_one_is_not_used() {
        let mut feed = TipFeed::default();
        let mut s = no_tip();
        feed.offer(&TipSample { arm: ArmId(0), time_s: 10.0, tip_arm_m: [0.5, 0.0, 0.1] }, 10.0);
        feed.apply(&mut s, 10.01);
        assert!(s.tip_sample_fresh && s.tip_position_m.is_some());
        let mut again = ArmSensors { tip_position_m: None, tip_sample_fresh: false, ..s };
        feed.apply(&mut again, 10.02);
        assert!(!again.tip_sample_fresh, "the same sample is not fresh twice");
        let mut late = ArmSensors { tip_position_m: None, tip_sample_fresh: false, ..s };
        feed.apply(&mut late, 10.5);
        assert!(late.tip_position_m.is_none(), "stale");
        feed.offer(&TipSample { arm: ArmId(0), time_s: f64::NAN, tip_arm_m: [0.5, 0.0, 0.1] }, 10.5);
        assert_eq!(feed.samples, 1, "a non-finite sample is dropped");
        assert_eq!(feed.refused, 1);
    }

    #[test]
    fn a_tip_sample_from_the_future_or_out_of_order_is_refused_and_hides_no_real_one() {
        let mut feed = TipFeed::default();
        let blank = no_tip();
        // Dated a minute ahead (a forger, or a tracker whose clock is off): refused.
        feed.offer(&TipSample { arm: ArmId(0), time_s: 70.0, tip_arm_m: [9.0, 9.0, 9.0] }, 10.0);
        let mut s = blank;
        assert!(!feed.apply(&mut s, 10.0), "not used until its time passes");
        // The real tracker's samples after it are taken.
        feed.offer(&TipSample { arm: ArmId(0), time_s: 10.0, tip_arm_m: [0.5, 0.0, 0.1] }, 10.001);
        let mut s = blank;
        assert!(feed.apply(&mut s, 10.002));
        assert_eq!(s.tip_position_m, Some(nalgebra::Vector3::new(0.5, 0.0, 0.1)));
        // One older than the last taken (a late or replayed sample): refused.
        feed.offer(&TipSample { arm: ArmId(0), time_s: 9.9, tip_arm_m: [7.0, 7.0, 7.0] }, 10.003);
        let mut s = blank;
        assert!(feed.apply(&mut s, 10.004));
        assert_eq!(s.tip_position_m, Some(nalgebra::Vector3::new(0.5, 0.0, 0.1)));
        assert_eq!((feed.samples, feed.refused), (1, 2));
        // A little ahead (inside the clocks' agreement) is fine.
        feed.offer(&TipSample { arm: ArmId(0), time_s: 10.004 + TIP_AHEAD_S * 0.5, tip_arm_m: [0.6, 0.0, 0.1] }, 10.004);
        assert_eq!(feed.samples, 2);
    }
}
