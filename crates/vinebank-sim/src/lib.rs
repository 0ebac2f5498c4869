//! A whole harvest in one process, deterministic for a seed.
//!
//! The same agent and coordinator cores as the distributed deployment run
//! here, exchanging encoded messages over the in-process transport; the
//! scene ([`Scene`], the core `vinebank scene` runs too) plays vision,
//! odometry and the ground truth; each arm's driver is a simulated plant.
//! An [`Observer`] sees the world after every step (read only), which is
//! where a visualisation plugs in without touching the core.

pub mod board_emulator;
mod observer;
mod report;
mod scene;
mod sim_driver;
pub mod tuning;
mod world;

pub use board_emulator::{BoardEmulator, EmulatorCounts, EmulatorFaults};
pub use observer::NoObserver;
pub use report::{ArmReport, Report};
pub use scene::{Scene, SceneReport};
pub use sim_driver::{SimArmDriver, deliver_to_arm};
pub use world::{GraspRecord, Observer, SimArm, SimOptions, World};
