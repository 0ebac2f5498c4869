//! The world the bank works in (docs/reference/arm-figures.md), sans-IO.
//!
//! * [`orchard`]: a seeded fruiting-wall row: trees, apples with size and mass.
//! * [`platform`]: the platform driving along the row, continuously or stop-and-go.
//! * [`vision`]: detections with position noise and a miss rate.
//!
//! Row frame: +x along the row (the platform's driving direction), +y
//! towards the canopy, +z up, origin on the ground where the row starts.
//! The platform frame is the row frame shifted by the platform's x.

pub mod orchard;
pub mod platform;
pub mod vision;

pub use orchard::{Apple, Orchard, OrchardParams};
pub use platform::{Platform, PlatformMode, PlatformParams};
pub use vision::{Vision, VisionParams};
