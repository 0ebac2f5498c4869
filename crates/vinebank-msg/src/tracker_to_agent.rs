//! Tip tracker -> agent: where an arm's tip is, from motion capture.
//!
//! A real arm's agent cannot see its tip through the board; a tracker
//! (the paper's motion capture, at 120 Hz, or the firmware emulator playing
//! one) publishes it on `vinebank/<bank>/arm/<id>/tip`, in the codec's form
//! or as JSON `{"time_s": 12.5, "x": 0.61, "y": 0.02, "z": -0.05}`.

use crate::ids::ArmId;
use serde::{Deserialize, Serialize};

/// One tracker sample of one arm's tip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TipSample {
    /// Which arm.
    pub arm: ArmId,
    /// When the tracker took it, s since the Unix epoch (the tracker's clock).
    pub time_s: f64,
    /// Tip position in the arm frame, m.
    pub tip_arm_m: [f64; 3],
}
