//! The coordinator, sans-IO: messages and liveliness in, assignments out.
//!
//! * [`reach`]: where along the platform's path each arm can hold an apple
//!   (its *windows*), from the model crate's workspace check with gravity.
//! * [`policy`]: the planning policies (greedy baseline, optimal assignment,
//!   look-ahead with platform motion) behind one trait.
//! * [`interference`]: the rule that keeps neighbouring arms apart.
//! * `waiting`: the waiting apples indexed along the row, so a re-plan
//!   reads only those near each free arm.
//! * [`bound`]: the upper bounds a run is measured against.
//! * [`coordinator`]: the apple book (one state per apple, never lost, never
//!   on two arms) and the re-planning around it.
//! * [`tuning`]: the design's tuning constants, each with what it trades.

pub mod bound;
pub mod coordinator;
pub mod harvest_log;
pub mod interference;
pub mod policy;
pub mod reach;
pub mod tuning;
mod waiting;

#[cfg(test)]
mod properties;

pub use coordinator::{
    AppleHistory, AppleRecord, AppleState, ArmLink, ArmSlot, ArmWork, Coordinator, CoordinatorParams, CoordinatorStats, IntakeLimits,
    IntakeRefusal, NEVER_HEARD, PickTally,
};
pub use policy::{
    AssignmentPolicy, Candidate, GreedySoonest, LookAhead, OptimalAssignment, POLICY_NAMES, PlanInput, StopInput, UnknownPolicy,
    policy_by_name,
};
pub use reach::{ArmReach, Window, windows_for_all};
