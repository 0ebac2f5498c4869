//! The tuning of `vinebank-lab`: choices of the design, not of a deployment, each
//! documented with what it trades against what (ARCHITECTURE, invariant
//! 7). What a deployer sets lives in the config instead.

// `calibrate`: the sweep plan. More poses and longer windows fit better and
// keep the arm on the bench longer.

/// Pressures of the speed sweep, psi: spread over the working range, above
/// the eversion threshold, under the operating limit.
pub const SPEED_PSI: [f64; 3] = [3.0, 5.0, 7.0];

/// (length m, pressure psi) of the pitch sweep: two pressures at one length
/// and a second length, which is what separates the cable gain from the sag
/// stiffness in the fit.
pub const PITCH_POSES: [(f64, f64); 3] = [(0.6, 6.0), (0.6, 10.0), (1.0, 8.0)];

/// Motors pulled in the pitch sweep: one pulling horizontally, one towards
/// the sky, so that gravity acts differently on the two probes.
pub const PITCH_MOTORS: [usize; 2] = [0, 1];

/// The angle each of [`PITCH_MOTORS`] is pulled to, degrees.
pub const PITCH_MOTOR_DEG: [f64; 2] = [120.0, 240.0];

/// Settling before a pitch probe is read, s: several steering time
/// constants, so the tip is at rest.
pub const PITCH_SETTLE_S: f64 = 1.6;

/// A pitch probe's read window, s: averages the tracker's noise.
pub const PITCH_WINDOW_S: f64 = 0.6;

/// A speed probe's pressure settling before it grows, s.
pub const SPEED_PRESSURE_S: f64 = 1.2;

/// A speed probe's growth, s: long enough to reach a steady speed, short
/// enough to stay inside the length range.
pub const SPEED_GROW_S: f64 = 0.7;

/// The last part of a speed probe's growth that is read, s.
pub const SPEED_WINDOW_S: f64 = 0.4;

/// Moving to a length gives up after this long, s: several times the
/// slowest move of the range.
pub const MOVE_TIMEOUT_S: f64 = 8.0;
