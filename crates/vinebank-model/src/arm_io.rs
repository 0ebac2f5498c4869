//! What crosses the boundary between a controller and an arm (simulated or real).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// One control period's command to an arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    /// Steering motor angle set points, degrees (negative pays the cable out: slack).
    pub steer_motor_deg: [f64; 3],
    /// Tip-rope speed set point, m/s (positive lets the arm grow).
    pub rope_speed_mps: f64,
    /// Pressure regulator set point, Pa.
    pub pressure_setpoint_pa: f64,
    /// Gripper closed (holding) or open.
    pub gripper_closed: bool,
}

impl ArmCommand {
    /// Everything released: motors at 0, rope still, the given pressure, gripper open.
    #[must_use]
    pub fn relaxed(pressure_pa: f64) -> Self {
        Self { steer_motor_deg: [0.0; 3], rope_speed_mps: 0.0, pressure_setpoint_pa: pressure_pa, gripper_closed: false }
    }

    /// True if no field is NaN or infinite. A command that is not finite must
    /// never reach a motor.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.steer_motor_deg.iter().all(|v| v.is_finite()) && self.rope_speed_mps.is_finite() && self.pressure_setpoint_pa.is_finite()
    }
}

/// A latched arm fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "fault", rename_all = "snake_case")]
pub enum ArmFault {
    /// Pressure went above the fabric's safe limit.
    #[error("burst: pressure {pressure_pa:.0} Pa exceeded the fabric limit {limit_pa:.0} Pa")]
    Burst {
        /// Pressure at the fault.
        pressure_pa: f64,
        /// The limit.
        limit_pa: f64,
    },
    /// The tip load exceeded the buckling limit at this pressure and length.
    #[error("buckled: payload {payload_kg:.2} kg exceeded the limit {limit_kg:.2} kg")]
    Buckled {
        /// Payload at the fault.
        payload_kg: f64,
        /// The limit at the fault's pressure and length.
        limit_kg: f64,
    },
    /// A real arm's board has not been heard for longer than its link allows
    /// (not latched: it clears when valid frames come again).
    #[error("board silent for {silent_ms} ms")]
    BoardSilent {
        /// Time since the last valid frame (or since the link was opened).
        silent_ms: u32,
    },
    /// A real arm's board reports a fault (its flags on the wire; not latched).
    #[error("board reports fault flags {flags:#06x}")]
    BoardFault {
        /// The board's fault flags.
        flags: u16,
    },
    /// The host will not drive the board on its link.
    #[error("board refused: {refusal}")]
    BoardRefused {
        /// Why.
        refusal: BoardRefusal,
    },
}

/// Why a host will not drive the board on the other end of its link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "refusal", rename_all = "snake_case")]
pub enum BoardRefusal {
    /// The board speaks another protocol version.
    Version {
        /// The board's.
        board: u8,
        /// The host's.
        host: u8,
    },
    /// The board is wired to another arm.
    WrongArm {
        /// The arm the board says it is.
        board: u16,
        /// The arm the host drives.
        host: u16,
    },
}

impl std::fmt::Display for BoardRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Version { board, host } => write!(f, "the board speaks protocol version {board}, this host {host}"),
            Self::WrongArm { board, host } => write!(f, "the board is arm {board}'s, this host drives arm {host}"),
        }
    }
}

impl ArmFault {
    /// A fault of a real arm's board or link: not latched, it clears when
    /// the board is heard again (the plant's burst and buckling are latched).
    #[must_use]
    pub fn is_board(&self) -> bool {
        matches!(self, Self::BoardSilent { .. } | Self::BoardFault { .. } | Self::BoardRefused { .. })
    }
}

/// What the arm's sensors report in one control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmSensors {
    /// Latest tip position from the tracker (arm frame, m), if any has arrived yet.
    pub tip_position_m: Option<Vector3<f64>>,
    /// True when `tip_position_m` is a sample that arrived during this period.
    pub tip_sample_fresh: bool,
    /// Steering motor encoders, degrees.
    pub steer_motor_deg: [f64; 3],
    /// Arm length from the rope encoder, m.
    pub length_m: f64,
    /// Measured pressure, Pa.
    pub pressure_pa: f64,
    /// The gripper holds something.
    pub gripper_holding: bool,
    /// A latched fault, if any.
    pub fault: Option<ArmFault>,
}
