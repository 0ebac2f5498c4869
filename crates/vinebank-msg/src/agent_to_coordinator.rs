//! Agent -> coordinator.

use crate::ids::{AppleId, ArmId};
use serde::{Deserialize, Serialize};

/// Pick phase on the wire (mirrors the sequencer's phases).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ArmPhase {
    /// Home, no target.
    Idle,
    /// Steering at the home length.
    Aim,
    /// Growing to the target.
    Extend,
    /// Closing the gripper.
    Grasp,
    /// Pulling the fruit off.
    Detach,
    /// Over the catcher.
    Release,
    /// Going home.
    Retract,
    /// Stopped by an emergency stop or a fault.
    Halted,
}

impl ArmPhase {
    /// Every phase, in the order of their state-frame numbers (`Idle` 0 .. `Halted` 7).
    pub const ALL: [Self; 8] = [Self::Idle, Self::Aim, Self::Extend, Self::Grasp, Self::Detach, Self::Release, Self::Retract, Self::Halted];

    /// The phases of a pick (`Aim` .. `Retract`), in a [`PickReport`]'s `phases_s` order.
    pub const PICK: [Self; 6] = [Self::Aim, Self::Extend, Self::Grasp, Self::Detach, Self::Release, Self::Retract];

    /// The phase's lower-case name (`idle`, `aim`, ..., `halted`): what
    /// timing keys, timeouts and drawings call it. (Its serde name, in the
    /// wire messages and the status JSON, is the variant's: `Idle`, ...)
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Aim => "aim",
            Self::Extend => "extend",
            Self::Grasp => "grasp",
            Self::Detach => "detach",
            Self::Release => "release",
            Self::Retract => "retract",
            Self::Halted => "halted",
        }
    }

    /// The phase a lower-case name names (the inverse of [`ArmPhase::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// One arm's state, published at the state rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmStatus {
    /// Which arm.
    pub arm: ArmId,
    /// Agent time, s.
    pub time_s: f64,
    /// Pick phase.
    pub phase: ArmPhase,
    /// The apple being picked.
    pub apple: Option<AppleId>,
    /// Measured tip in the arm frame, m.
    pub tip_arm_m: [f64; 3],
    /// Measured length, pitch, rotation (m, deg, deg).
    pub length_m: f64,
    /// Measured pitch, degrees.
    pub pitch_deg: f64,
    /// Measured rotation, degrees.
    pub rotation_deg: f64,
    /// Set point length, pitch, rotation (m, deg, deg).
    pub setpoint: [f64; 3],
    /// Steering motor angles, degrees.
    pub motor_deg: [f64; 3],
    /// Pressure, Pa.
    pub pressure_pa: f64,
    /// Picks completed so far.
    pub picks: u32,
    /// A latched fault, as text.
    pub fault: Option<String>,
}

impl ArmStatus {
    /// The state of a straight, short arm in `phase`, working on `apple`:
    /// what tools and benchmarks publish for arms they simulate without a plant.
    #[must_use]
    pub fn synthetic(arm: ArmId, time_s: f64, phase: ArmPhase, apple: Option<AppleId>) -> Self {
        Self {
            arm,
            time_s,
            phase,
            apple,
            tip_arm_m: [0.3, 0.0, 0.0],
            length_m: 0.3,
            pitch_deg: 0.0,
            rotation_deg: 0.0,
            setpoint: [0.3, 0.0, 0.0],
            motor_deg: [0.0; 3],
            pressure_pa: 20_000.0,
            picks: 0,
            fault: None,
        }
    }
}

/// How a pick ended, on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PickResult {
    /// In the catcher.
    Picked,
    /// Attempted and not picked; the arm is fine. The reason, as text.
    Missed(String),
    /// The arm failed during the pick (fault, abort, timeout). The reason, as text.
    Failed(String),
}

/// One pick's end, sent once per assignment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickReport {
    /// Which arm.
    pub arm: ArmId,
    /// Which apple.
    pub apple: AppleId,
    /// How it ended.
    pub result: PickResult,
    /// Agent time at the end, s.
    pub time_s: f64,
    /// From assignment to report, s.
    pub cycle_s: f64,
    /// Where the target was in the arm frame when the gripper closed (if it did), m.
    pub grasp_at_arm_m: Option<[f64; 3]>,
    /// Time in each phase, s, in the order of [`PHASE_NAMES`]; they sum to `cycle_s`.
    pub phases_s: [f64; 6],
    /// Grasp attempts (0 when the gripper never closed, more than 1 after retries).
    pub grasp_attempts: u32,
    /// The physical lower bound of this pick, s (actuator travel at the best
    /// pressure the limits allow; 0 when the pick never started).
    pub bound_s: f64,
}

/// The pick phases a [`PickReport`] times, in its `phases_s` order: the
/// names of [`ArmPhase::PICK`].
pub const PHASE_NAMES: [&str; 6] = {
    let mut names = [""; 6];
    let mut i = 0;
    while i < names.len() {
        names[i] = ArmPhase::PICK[i].name();
        i += 1;
    }
    names
};

impl PickReport {
    /// A report of a pick that never started (refused: busy, halted, ...).
    #[must_use]
    pub fn refused(arm: ArmId, apple: AppleId, time_s: f64, reason: &str) -> Self {
        Self {
            arm,
            apple,
            result: PickResult::Failed(reason.to_owned()),
            time_s,
            cycle_s: 0.0,
            grasp_at_arm_m: None,
            phases_s: [0.0; 6],
            grasp_attempts: 0,
            bound_s: 0.0,
        }
    }
}

/// Alive signal, from an agent (`arm` set) or the coordinator (`arm` empty).
///
/// It also carries what every participant must agree on: the sender's
/// epoch (a new one per start) and start count, and the emergency-stop
/// latch it knows. Its `time_s` against its arrival is how the coordinator
/// estimates an agent's clock offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// The arm, or `None` for the coordinator.
    pub arm: Option<ArmId>,
    /// Sender's sequence number.
    pub seq: u64,
    /// Sender's time, s.
    pub time_s: f64,
    /// The sender's epoch: its start time, us since the Unix epoch.
    pub epoch: u64,
    /// How many times this process has started (1 on the first start).
    pub starts: u32,
    /// The emergency-stop latch the sender knows (`None`: it does not know yet).
    pub stop: Option<crate::stop::StopLatch>,
    /// The coordinator's: the number of the last assignment it sent in
    /// this epoch (0 for an arm). An agent that knows no number of this
    /// epoch yet (restarted) takes it as the floor: a replay of an earlier
    /// assignment then starts nothing.
    pub assignments_sent: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_names_round_trip_and_the_pick_phases_are_the_timed_ones() {
        for p in ArmPhase::ALL {
            assert_eq!(ArmPhase::from_name(p.name()), Some(p));
            assert_eq!(p.name(), format!("{p:?}").to_lowercase());
        }
        assert_eq!(ArmPhase::from_name("Idle"), None, "the lower-case name only");
        assert_eq!(PHASE_NAMES, ["aim", "extend", "grasp", "detach", "release", "retract"]);
        assert_eq!(ArmPhase::PICK, ArmPhase::ALL[1..7]);
    }

    #[test]
    fn phases_keep_their_pascal_case_serde_names() {
        for p in ArmPhase::ALL {
            assert_eq!(serde_json::to_string(&p).unwrap(), format!("\"{p:?}\""));
        }
    }
}
