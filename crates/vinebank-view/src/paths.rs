//! The recording's entity paths: a public interface (people query them),
//! so a change here is a breaking change. docs/reference/entity-paths.md lists them.

use vinebank_msg::ArmId;

/// The platform: its deck and masts, moved along the row by a transform.
pub const PLATFORM: &str = "platform";
/// The catching belts (thin boxes), platform frame, under the platform's
/// moving transform.
pub const CATCHER: &str = "platform/catcher";
/// Everything on the platform (the arms), under the same moving transform.
pub const BANK: &str = "bank";
/// The fruiting wall (a box) of the row, row frame.
pub const CANOPY: &str = "orchard/canopy";
/// The trunks, row frame.
pub const TRUNKS: &str = "orchard/canopy/trunks";
/// The platform's path along the row (and its stops), row frame.
pub const PATH: &str = "orchard/path";
/// Every detected apple as a point: radius, state colour, class id, label.
pub const APPLES: &str = "orchard/apples";
/// Every apple's own entity (`orchard/apple/<id>`), under its annotation context.
pub const APPLE_STORIES: &str = "orchard/apple";
/// Pick outcomes, faults and arms coming and going, as text log entries.
pub const EVENTS: &str = "events";
/// Latency of each coordinator re-plan, us.
pub const REPLAN_US: &str = "coordinator/replan_us";

/// The time line of a simulation (simulated seconds).
pub const SIM_TIME: &str = "sim_time";
/// The time line of a live deployment (wall clock).
pub const WALL_TIME: &str = "time";

/// `coordinator/apples/<state>`: how many apples are in a state.
#[must_use]
pub fn apples_in_state(state: &str) -> String {
    format!("coordinator/apples/{state}")
}

/// `orchard/apple/<id>`: one apple and its story: a point (drawn in the 3D
/// view, state colour), a text log entry per event (detection, each
/// assignment, each pick's report with its phases, the outcome) and the
/// whole story so far as a markdown text document.
#[must_use]
pub fn apple(id: vinebank_msg::AppleId) -> String {
    format!("{APPLE_STORIES}/{}", id.0)
}

/// `runs/<policy>-<seed>`: one run among several in one recording.
#[must_use]
pub fn run(policy: &str, seed: u64) -> String {
    format!("runs/{policy}-{seed}")
}

/// A run's summary (policy, seed, apples picked, apples per hour, gap to
/// bound), a markdown text document.
pub const RUN_SUMMARY: &str = "summary";

/// `bank/arm/<id>/pick_s`: one row per reported pick at the time of its
/// report, holding [`PICK_SERIES`] in order: seconds in each phase, the
/// whole cycle and its physical bound (NaN when unknown); the phases sum
/// to the cycle.
pub const PICK_S: &str = "pick_s";

/// The values of each `pick_s` row, in order: the pick phases'
/// ([`vinebank_msg::PHASE_NAMES`]), then `cycle` and `bound`.
pub const PICK_SERIES: [&str; 8] = {
    let p = vinebank_msg::PHASE_NAMES;
    [p[0], p[1], p[2], p[3], p[4], p[5], "cycle", "bound"]
};

/// `bank/arm/<id>`: one arm's subtree.
#[must_use]
pub fn arm(id: ArmId) -> String {
    format!("bank/arm/{}", id.0)
}

/// One part of an arm: `bank/arm/<id>/<part>`, for example `body`,
/// `cone`, `cone/gravity_band`, `base`, `target`, `phase`, or a series such
/// as `pitch_deg/setpoint`.
#[must_use]
pub fn arm_part(id: ArmId, part: &str) -> String {
    format!("bank/arm/{}/{part}", id.0)
}

/// The per-arm time series, as (path under the arm, what it is).
pub const ARM_SERIES: [(&str, &str); 10] = [
    ("length_m/setpoint", "length set point m"),
    ("length_m/actual", "length m"),
    ("pitch_deg/setpoint", "pitch set point deg"),
    ("pitch_deg/actual", "pitch deg"),
    ("rotation_deg/setpoint", "rotation set point deg"),
    ("rotation_deg/actual", "rotation deg"),
    ("motor_deg/m1", "motor 1 deg"),
    ("motor_deg/m2", "motor 2 deg"),
    ("motor_deg/m3", "motor 3 deg"),
    ("pressure_kpa", "pressure kPa"),
];

/// The per-arm geometry parts, as (path under the arm, archetype, what it is).
pub const ARM_PARTS: [(&str, &str, &str); 6] = [
    ("base", "Arrows3D", "the arm frame at the collar (x red, y green, z blue), static"),
    ("cone", "LineStrips3D", "the cone workspace as a wireframe, static"),
    ("cone/gravity_band", "LineStrips3D", "rotations the cables cannot hold against gravity, on the outer cap, static"),
    ("body", "LineStrips3D", "the body from collar to measured tip (sagging), and the straight collar direction"),
    ("target", "LineStrips3D", "from the tip to the assigned apple, cleared when idle"),
    ("phase", "StateChange", "the pick phase, on change"),
];

#[cfg(test)]
mod tests {
    #[test]
    fn the_pick_series_are_the_wire_phases_then_cycle_and_bound() {
        assert_eq!(super::PICK_SERIES[..6], vinebank_msg::PHASE_NAMES);
        assert_eq!(super::PICK_SERIES[6..], ["cycle", "bound"]);
    }
}
