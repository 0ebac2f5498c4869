//! The coordinator, sans-IO: messages and liveliness in, assignments out.
//!
//! * [`reach`]: where along the platform's path each arm can hold an apple
//!   (its *windows*), from the model crate's workspace check with gravity.
//! * [`policy`]: the assignment policy trait and the greedy baseline.
//! * [`coordinator`]: the apple book (one state per apple, never lost, never
//!   on two arms) and the re-planning around it.

pub mod coordinator;
pub mod policy;
pub mod reach;

pub use coordinator::{AppleRecord, AppleState, ArmSlot, Coordinator, CoordinatorParams, CoordinatorStats};
pub use policy::{AssignmentPolicy, Candidate, GreedySoonest};
pub use reach::{ArmReach, Window, windows_for_all};
