//! The soft-growing manipulator of Dorosh et al. as pure geometry.
//!
//! * [`paper`]: the paper's kinematic model (eq. 1 and 2) and its closed-form
//!   inverse, the reference feedforward of every steering controller.
//! * [`pose`]: arm-frame spherical coordinates (length, pitch, rotation).
//! * [`mount`]: where an arm sits on the platform (arm frame <-> platform frame).
//! * [`sag`]: how gravity bends the arm (shared by the simulated plant and the
//!   workspace check, so both agree on what is reachable).
//! * [`body`]: the arm's sagging body as one curve (the world's interference
//!   check, the coordinator's rule and the viewer), and the bodies of a pick.
//! * [`workspace`]: cone workspace membership that says why a point is out.
//! * [`drive`]: the length drive's speed laws and the buckling payload (one
//!   definition for the plant, the pressure schedule and the pick bound).
//! * [`pick_time`]: the physical lower bound of one pick (actuator travel at
//!   the best pressure the limits allow), the yardstick of every pick cycle.
//! * [`catcher`]: the padded surfaces a picked fruit is dropped onto, and
//!   where an arm lets go of it (the quickest pose within the largest drop).
//! * [`arm_io`]: the command and sensor records that cross the arm boundary.
//! * [`tuning`]: the design's tuning constants, each with what it trades.
//!
//! Units are SI inside (m, s, kg, Pa); angles are degrees where the paper uses
//! degrees, and every name says which.

pub mod angles;
pub mod arm_io;
pub mod body;
pub mod catcher;
pub mod drive;
pub mod mount;
pub mod paper;
pub mod pick_time;
pub mod pose;
pub mod sag;
pub mod tip_estimate;
pub mod tuning;
pub mod units;
pub mod workspace;

pub use arm_io::{ArmCommand, ArmFault, ArmSensors, BoardRefusal};
pub use body::{ArmBody, BodyBox, PickLoads};
pub use catcher::{CatchSurface, Catcher, ReleasePlan, ReleasePlanner};
pub use drive::{LengthDriveLaws, LoadedPressure, PayloadLimit};
pub use mount::ArmMount;
pub use paper::{ModelError, MotorLayout, PaperModel, Sector};
pub use pick_time::{PickBound, PickTimeModel};
pub use pose::ArmPose;
pub use sag::SagModel;
pub use tip_estimate::EncoderTipModel;
pub use workspace::{GravityConditions, OutOfReach, Workspace};
