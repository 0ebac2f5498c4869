//! The simulated arm: `Plant::step(dt, &command) -> &PlantState`.
//!
//! Deterministic for a seed (the only randomness is sensor noise, drawn from
//! a seeded PCG). No clock, threads or I/O: time comes in as `dt`.
//!
//! * [`params`]: every physical parameter, with the curves it uses.
//! * [`plant`]: the state and the integration step.
//! * [`mocap`]: a 120 Hz tip tracker with latency and noise.
//! * [`fruit`]: one fruit that the gripper can grasp, detach and drop.
//! * [`from_config`]: the parameters of an arm's configuration.

pub mod from_config;
pub mod fruit;
pub mod mocap;
pub mod params;
pub mod plant;

pub use fruit::{Fruit, FruitState};
pub use params::PlantParams;
pub use plant::{Plant, PlantState};
