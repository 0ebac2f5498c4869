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

/// The pick phases a [`PickReport`] times, in its `phases_s` order.
pub const PHASE_NAMES: [&str; 6] = ["aim", "extend", "grasp", "detach", "release", "retract"];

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
    pub stop: Option<crate::coordinator_to_agent::StopLatch>,
}
