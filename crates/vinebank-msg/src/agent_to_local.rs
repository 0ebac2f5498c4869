//! The full-rate state of one arm, for readers on the same host.
//!
//! Unlike every other message it is not encoded by [`crate::codec`]: the
//! iceoryx2 transport copies its fields into a fixed `#[repr(C)]` frame
//! (`vinebank::ArmStateFrame`, 128 bytes, layout in docs/reference/state-frame.md) that
//! readers map without decoding. It goes out every control period, beside
//! the 50 Hz [`crate::ArmStatus`], and never leaves the host.

use crate::{AppleId, ArmId, ArmPhase};

/// The frame layout's version.
pub const STATE_FRAME_VERSION: u32 = 1;

/// Fault bits of [`StateFrame::faults`].
pub mod fault_bits {
    /// The pressure went above the fabric's limit (latched by the arm).
    pub const BURST: u32 = 1 << 0;
    /// The tip load exceeded the buckling limit (latched by the arm).
    pub const BUCKLED: u32 = 1 << 1;
    /// The emergency stop holds the arm.
    pub const ESTOP: u32 = 1 << 2;
    /// The coordinator went quiet for longer than the watchdog: the arm holds.
    pub const COORDINATOR_LOST: u32 = 1 << 3;
    /// No tip sample arrived this period (the tracker is stale).
    pub const TIP_STALE: u32 = 1 << 4;
    /// A real arm's board is silent, faulted or refused (not latched).
    pub const BOARD: u32 = 1 << 5;
}

/// One arm's state in one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateFrame {
    /// Which arm.
    pub arm: ArmId,
    /// Per arm, +1 per frame, from 1.
    pub seq: u64,
    /// Agent clock, s since the Unix epoch.
    pub time_s: f64,
    /// The pick phase.
    pub phase: ArmPhase,
    /// [`fault_bits`] set.
    pub faults: u32,
    /// The apple being picked.
    pub target_apple: Option<AppleId>,
    /// Measured tip: length m, pitch deg, rotation deg (NaN before the first tip sample).
    pub measured: [f64; 3],
    /// Set point: length m, pitch deg, rotation deg.
    pub set_point: [f64; 3],
    /// Steering motor encoders 1-3, degrees.
    pub motor_deg: [f64; 3],
    /// The central (length) pulley's angle, degrees.
    pub length_motor_deg: f64,
    /// Measured pressure, Pa.
    pub pressure_pa: f64,
}

/// A phase's number in the frame: 0 idle, 1 aim, 2 extend, 3 grasp,
/// 4 detach, 5 release, 6 retract, 7 halted.
#[must_use]
pub fn phase_number(phase: ArmPhase) -> u32 {
    match phase {
        ArmPhase::Idle => 0,
        ArmPhase::Aim => 1,
        ArmPhase::Extend => 2,
        ArmPhase::Grasp => 3,
        ArmPhase::Detach => 4,
        ArmPhase::Release => 5,
        ArmPhase::Retract => 6,
        ArmPhase::Halted => 7,
    }
}

/// The phase a frame number names.
#[must_use]
pub fn phase_of_number(n: u32) -> Option<ArmPhase> {
    Some(match n {
        0 => ArmPhase::Idle,
        1 => ArmPhase::Aim,
        2 => ArmPhase::Extend,
        3 => ArmPhase::Grasp,
        4 => ArmPhase::Detach,
        5 => ArmPhase::Release,
        6 => ArmPhase::Retract,
        7 => ArmPhase::Halted,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_numbers_round_trip_and_follow_the_published_table() {
        let table = [
            ArmPhase::Idle,
            ArmPhase::Aim,
            ArmPhase::Extend,
            ArmPhase::Grasp,
            ArmPhase::Detach,
            ArmPhase::Release,
            ArmPhase::Retract,
            ArmPhase::Halted,
        ];
        for (n, p) in table.into_iter().enumerate() {
            assert_eq!(phase_number(p), n as u32);
            assert_eq!(phase_of_number(n as u32), Some(p));
        }
        assert_eq!(phase_of_number(8), None);
        assert_eq!(ArmPhase::ALL, table, "ArmPhase::ALL is in frame-number order");
    }
}
