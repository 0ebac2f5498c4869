//! Which time line a recording's frames are on.

/// Which time line the frames are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewClock {
    /// `sim_time`, simulated seconds (a simulation).
    Sim,
    /// `time`, Unix seconds (a live deployment).
    Wall,
}
