//! The drivers an agent process can run its arm with, behind one trait the
//! control loop is written against: the simulated arm (with the scene's
//! ground truth, so a grasp succeeds only at the real apple) or a real arm
//! on a serial link ([`crate::serial_driver`]).

use std::str::FromStr;
use vinebank_agent::{Agent, ArmDriver};
use vinebank_msg::{DriverReport, Message};
use vinebank_sim::SimArmDriver;

/// What the agent's control loop needs of a driver beyond reading sensors
/// and taking commands. Every hook has a default, so a driver implements
/// only what it uses; the loop never asks which driver it has.
pub trait RunnerDriver: ArmDriver + Send {
    /// Takes a message meant for the driver, not the agent core (the
    /// scene's truth for a simulated arm, a tracker's tip sample for a real
    /// one); true if it took it.
    fn take(&mut self, _msg: &Message) -> bool {
        false
    }
    /// Called once on the control thread before the first period: a real
    /// driver opens its link here, so the loop starts right after.
    fn start(&mut self) {}
    /// Called before each agent step at `t_s` (wall-clock, s since the
    /// Unix epoch): a real driver reads its port here.
    fn before_step(&mut self, _agent: &Agent, _t_s: f64) {}
    /// Called after each agent step of `dt_s`: the simulated arm moves here.
    fn after_step(&mut self, _dt_s: f64) {}
    /// Whether the loop replays the periods a stall missed: a simulated
    /// arm must catch up with the wall clock; a real arm moved on its own.
    fn replays_missed_periods(&self) -> bool {
        false
    }
    /// The driver and its link for the status report (None for the simulated arm).
    fn report(&self, _now_s: f64) -> Option<DriverReport> {
        None
    }
}

impl RunnerDriver for SimArmDriver {
    fn take(&mut self, msg: &Message) -> bool {
        match msg {
            Message::AppleTruth(t) => {
                self.set_truth(t);
                true
            }
            _ => false,
        }
    }
    fn before_step(&mut self, agent: &Agent, t_s: f64) {
        self.sync_fruit(agent.current_apple(), agent.platform_x_m(t_s));
    }
    fn after_step(&mut self, dt_s: f64) {
        self.advance(dt_s);
    }
    fn replays_missed_periods(&self) -> bool {
        true
    }
}

/// Which driver an agent runs, as `--driver` spells it.
#[derive(Debug, Clone, PartialEq)]
pub enum DriverSpec {
    /// `sim`: the simulated arm.
    Sim,
    /// `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]`: a real arm's board.
    Serial(SerialSpec),
}

/// A serial link's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialSpec {
    /// The device (`/dev/ttyACM0`, or the emulator's pty link).
    pub device: String,
    /// Baud rate (a pty ignores it).
    pub baud: u32,
    /// Link rate: set points out and measurements in, Hz; the agent's
    /// controllers run at this rate.
    pub rate_hz: f64,
    /// No valid board frame for this long and the arm is faulted, ms.
    pub silent_timeout_ms: u32,
}

impl Default for SerialSpec {
    fn default() -> Self {
        Self { device: String::new(), baud: 921_600, rate_hz: 200.0, silent_timeout_ms: 100 }
    }
}

impl FromStr for DriverSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "sim" {
            return Ok(Self::Sim);
        }
        let Some(rest) = s.strip_prefix("serial:") else {
            return Err(format!("unknown driver {s:?}: expected `sim` or `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]`"));
        };
        let mut parts = rest.split(',');
        let device = parts.next().unwrap_or_default();
        if device.is_empty() {
            return Err("serial driver: no device given (serial:/dev/ttyACM0)".into());
        }
        let mut spec = SerialSpec { device: device.to_owned(), ..SerialSpec::default() };
        for part in parts {
            let (key, value) = part.split_once('=').ok_or_else(|| format!("serial driver: {part:?} is not key=value"))?;
            let bad = |why: &str| format!("serial driver: {key}={value}: {why}");
            match key {
                "baud" => spec.baud = value.parse().ok().filter(|b| *b > 0).ok_or_else(|| bad("not a positive integer"))?,
                "rate" => {
                    spec.rate_hz = value
                        .parse()
                        .ok()
                        .filter(|r: &f64| r.is_finite() && *r >= 1.0 && *r <= 1000.0)
                        .ok_or_else(|| bad("not a rate in 1..=1000 Hz"))?
                }
                "timeout_ms" => {
                    spec.silent_timeout_ms = value.parse().ok().filter(|t| *t >= 5).ok_or_else(|| bad("not an integer of at least 5 ms"))?
                }
                _ => return Err(format!("serial driver: unknown setting {key:?} (baud, rate, timeout_ms)")),
            }
        }
        Ok(Self::Serial(spec))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driver_specs_parse_and_bad_ones_say_why() {
        assert_eq!("sim".parse(), Ok(DriverSpec::Sim));
        let DriverSpec::Serial(s) = "serial:/dev/ttyACM0,baud=115200,rate=100".parse().unwrap() else { panic!() };
        assert_eq!((s.device.as_str(), s.baud, s.rate_hz, s.silent_timeout_ms), ("/dev/ttyACM0", 115_200, 100.0, 100));
        for (bad, says) in [
            ("usb", "unknown driver"),
            ("serial:", "no device"),
            ("serial:/dev/x,rate=0", "rate=0"),
            ("serial:/dev/x,speed=3", "unknown setting"),
            ("serial:/dev/x,baud", "not key=value"),
        ] {
            let e = bad.parse::<DriverSpec>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
