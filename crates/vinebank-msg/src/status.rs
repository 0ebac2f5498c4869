//! Status reports answered to JSON queries (`.../arm/<id>/status`,
//! `.../coordinator/status`): for people and tools, not for the cores.
//!
//! They are plain serde types; [`crate::codec`] turns them into JSON.

use crate::agent_to_coordinator::ArmPhase;
use crate::apple_state::AppleStateKind;
use crate::ids::{AppleId, ArmId};
use crate::stop::StopLatch;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Control-loop timing of an agent: how regular its periods are.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopTiming {
    /// Control periods run.
    pub ticks: u64,
    /// Periods that started more than one period late.
    pub overruns: u64,
    /// Period jitter (|actual - nominal|), median, us.
    pub jitter_p50_us: f64,
    /// Period jitter, 99th percentile, us.
    pub jitter_p99_us: f64,
    /// Period jitter, largest, us.
    pub jitter_max_us: f64,
}

/// What an arm's agent is doing (`vinebank/<bank>/arm/<id>/status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmStatusReport {
    /// The arm.
    pub arm: ArmId,
    /// Agent time, s.
    pub time_s: f64,
    /// Pick phase (`Halted` under an emergency stop or a fault).
    pub phase: ArmPhase,
    /// Measured tip pose: length m, pitch deg, rotation deg (`null` where
    /// not known: a real arm whose board was never heard).
    #[serde(deserialize_with = "null_as_nan")]
    pub pose: [f64; 3],
    /// The set point: length m, pitch deg, rotation deg.
    #[serde(deserialize_with = "null_as_nan")]
    pub setpoint: [f64; 3],
    /// The apple being picked, if any.
    pub target_apple: Option<AppleId>,
    /// Where that apple is (row frame, m), as assigned.
    pub target_world_m: Option<[f64; 3]>,
    /// Picks completed.
    pub picks: u32,
    /// Faults and holds in force (fault, emergency stop, watchdog).
    pub faults: Vec<String>,
    /// Whether the coordinator watchdog holds the arm.
    pub watchdog_tripped: bool,
    /// How many times the watchdog has tripped since the agent started (a
    /// partition or a hung coordinator it lived through).
    #[serde(default)]
    pub watchdog_trips: u32,
    /// Since when (agent time, s) an emergency stop holds the arm: the
    /// control period in which it took effect.
    pub estop_since_s: Option<f64>,
    /// Control-loop timing.
    pub timing: LoopTiming,
    /// The emergency-stop latch the agent knows (`None`: not learnt yet, no work taken).
    #[serde(default)]
    pub stop: Option<StopLatch>,
    /// Commands its limits corrected before they reached the arm.
    #[serde(default)]
    pub limit_faults: u64,
    /// Assignments refused as nonsense (not finite, from an older coordinator).
    #[serde(default)]
    pub refused_assignments: u64,
    /// Odometry refused: not finite, dated more than 50 ms ahead of the
    /// agent's clock, or older than the one it holds.
    #[serde(default)]
    pub refused_odometry: u64,
    /// How many times this agent's process has started.
    #[serde(default)]
    pub starts: u32,
    /// Its epoch: its start, us since the Unix epoch.
    #[serde(default)]
    pub epoch_us: u64,
    /// The wire version it speaks.
    #[serde(default)]
    pub wire_version: u16,
    /// Messages that did not decode (counted and dropped).
    #[serde(default)]
    pub malformed_messages: u64,
    /// Messages heard in other wire versions, by version.
    #[serde(default)]
    pub foreign_versions: BTreeMap<u16, u64>,
    /// The agent's process id (0 in the simulation).
    #[serde(default)]
    pub pid: u32,
    /// The epoch of the newest coordinator it heard (0: none yet): older
    /// coordinators' assignments are refused.
    #[serde(default)]
    pub coordinator_epoch_us: u64,
    /// The arm's driver and its link (None: the simulated arm, or an older agent).
    #[serde(default)]
    pub driver: Option<DriverReport>,
}

/// A real arm's driver at a glance: its serial link and its tip source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct DriverReport {
    /// Which driver (`serial:/dev/ttyACM0`, ...).
    pub driver: String,
    /// The link's state: `opening`, `open`, or `refused: <why>`.
    pub link: String,
    /// The board's firmware build, once open.
    pub firmware: Option<u16>,
    /// Valid frames from the board.
    pub frames_in: u64,
    /// Frames sent to the board.
    pub frames_out: u64,
    /// Board frames dropped as corrupt (never acted on).
    pub corrupt_frames: u64,
    /// Board frames missed (gaps in their sequence numbers).
    pub missed_frames: u64,
    /// Times the board restarted.
    pub board_resets: u64,
    /// Times the board went silent past the host's watchdog.
    pub silences: u64,
    /// The board's fault flags now, by name.
    pub board_faults: Vec<String>,
    /// Command-to-measurement round trip, median of the recent ones, ms.
    pub round_trip_p50_ms: Option<f64>,
    /// The same, the largest recent one, ms.
    pub round_trip_max_ms: Option<f64>,
    /// Where the tip comes from: `tracker` (fresh samples), `encoders` (the
    /// arm's model, no fresh sample), or `none` (the board not heard yet).
    pub tip_source: String,
    /// Tracker samples taken.
    pub tip_samples: u64,
    /// Tracker samples refused: not finite, dated ahead of the agent's
    /// clock by more than 50 ms, or not newer than the last taken.
    #[serde(default)]
    pub tip_refused: u64,
    /// Age of the newest tracker sample at its arrival's last use, s.
    pub tip_age_s: Option<f64>,
    /// Read or write errors on the port.
    pub io_errors: u64,
}

/// One apple in the coordinator's book.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AppleEntry {
    /// The apple.
    pub apple: AppleId,
    /// Its state: `unassigned`, `assigned`, `picked`, `missed`, `failed`, `unreachable`, `expired`.
    pub state: AppleStateKind,
    /// The arm it is assigned to or was picked (or missed) by.
    pub arm: Option<ArmId>,
    /// Why, for missed, failed and unreachable apples.
    pub reason: Option<String>,
    /// Row-frame position, m.
    pub world_m: [f64; 3],
    /// Diameter as vision measured it, m (absent from older coordinators).
    #[serde(default)]
    pub diameter_m: Option<f64>,
}

/// One arm as the coordinator sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmQueue {
    /// The arm.
    pub arm: ArmId,
    /// Whether its liveliness token is there.
    pub alive: bool,
    /// Its last reported phase.
    pub phase: ArmPhase,
    /// Its queue: the apple it is on (the baseline planner assigns one at a time).
    pub queue: Vec<AppleId>,
    /// Picks it reported.
    pub picks: u32,
    /// How many times its agent's process has started, as its heartbeats say (0: none heard).
    #[serde(default)]
    pub starts: u32,
    /// Its clock's offset from the coordinator's, estimated from its
    /// heartbeats (their stamp against their arrival: the offset plus the
    /// smallest delay seen), ms; `None` before the first heartbeat.
    #[serde(default)]
    pub clock_offset_ms: Option<f64>,
    /// Why the planner leaves it out, if it does (clock skew, ...).
    #[serde(default)]
    pub excluded: Option<String>,
}

/// An arm appearing or going away, as the coordinator saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmEvent {
    /// The arm.
    pub arm: ArmId,
    /// Alive (true) or gone (false).
    pub alive: bool,
    /// Coordinator time, s.
    pub time_s: f64,
}

/// The coordinator's book (`vinebank/<bank>/coordinator/status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoordinatorStatusReport {
    /// Coordinator time, s.
    pub time_s: f64,
    /// Apple counts by state (every state listed, zeros included).
    pub apples_by_state: BTreeMap<AppleStateKind, usize>,
    /// The arms.
    pub arms: Vec<ArmQueue>,
    /// Arms appearing and going away, oldest first.
    pub arm_events: Vec<ArmEvent>,
    /// Every apple.
    pub apples: Vec<AppleEntry>,
    /// The platform will not move again and no apple is in work: the harvest is over.
    pub finished: bool,
    /// Platform position believed now, m.
    pub platform_x_m: f64,
    /// Messages that did not decode or made no sense.
    pub malformed_messages: u64,
    /// Re-plans run.
    pub replans: u64,
    /// Picks in flight taken over from arms (after a coordinator restart).
    pub adopted: u64,
    /// Re-plan latency (one planning call), median, us.
    pub replan_p50_us: f64,
    /// Re-plan latency, largest, us.
    pub replan_max_us: f64,
    /// Latency of the latest re-plan, us (0 before the first).
    #[serde(default)]
    pub replan_last_us: f64,
    /// The planning policy.
    #[serde(default)]
    pub policy: String,
    /// Mean time per phase over the picks so far, s (`aim` .. `retract`).
    #[serde(default)]
    pub phase_means_s: BTreeMap<String, f64>,
    /// Mean `cycle / bound` over the picks so far (0 before the first).
    #[serde(default)]
    pub mean_cycle_bound_ratio: f64,
    /// Detected apples not in `apples` yet: their reach windows are still
    /// being searched (a burst of detections enters the book over a while).
    #[serde(default)]
    pub apples_pending: usize,
    /// The emergency-stop latch the coordinator knows (`None` while it
    /// is still learning it from the arms).
    #[serde(default)]
    pub stop: Option<StopLatch>,
    /// Its epoch: its start, us since the Unix epoch (assignments carry it).
    #[serde(default)]
    pub epoch_us: u64,
    /// How many times the coordinator's process has started.
    #[serde(default)]
    pub starts: u32,
    /// The wire version it speaks.
    #[serde(default)]
    pub wire_version: u16,
    /// Messages heard in other wire versions, by version.
    #[serde(default)]
    pub foreign_versions: BTreeMap<u16, u64>,
    /// Apples taken back from gone or silent arms once their watchdog
    /// time had passed.
    #[serde(default)]
    pub reclaimed: u64,
    /// Assignments given back because the arm reported it was idle, or
    /// had restarted, without the apple.
    #[serde(default)]
    pub lost_assignments: u64,
    /// Why the coordinator does not plan the platform's motion now (lost
    /// odometry, a drive that did not follow its orders); `None` while it
    /// does, or when its policy leaves the platform to its configured motion.
    #[serde(default)]
    pub motion: Option<String>,
    /// Detections messages refused whole (more apples than
    /// `coordinator.max_apples_per_message`).
    #[serde(default)]
    pub detections_refused: u64,
    /// Apples refused because the pending queue or the book was full.
    #[serde(default)]
    pub apples_refused: u64,
    /// Apples of the book not in `apples` (a report lists the first
    /// 20,000 by id; `apples_by_state` counts them all).
    #[serde(default)]
    pub apples_unlisted: usize,
}

impl CoordinatorStatusReport {
    /// How many apples are in state `kind` (0 when the report does not list it).
    #[must_use]
    pub fn count(&self, kind: AppleStateKind) -> usize {
        self.apples_by_state.get(&kind).copied().unwrap_or(0)
    }
}

/// JSON has no NaN: serde_json writes it as `null`; this reads it back.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v: [Option<f64>; 3] = Deserialize::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::NAN)))
}

#[cfg(test)]
mod null_tests {
    use super::*;

    #[test]
    fn an_unknown_pose_survives_json() {
        let mut r: ArmStatusReport = serde_json::from_slice(&crate::status_to_json(&sample())).unwrap();
        r.pose = [f64::NAN, 1.0, 2.0];
        let back: ArmStatusReport = serde_json::from_slice(&crate::status_to_json(&r)).expect("null reads back");
        assert!(back.pose[0].is_nan() && back.pose[1] == 1.0);
    }

    /// A status names the stops it holds by their ids, and readers compare
    /// them with the stop they sent: every id (a random u64, most above
    /// 2^53) and the stop's start time must read back to the same bits
    /// (serde_json's default float parser may be one unit in the last place
    /// off; the workspace turns on `float_roundtrip`).
    #[test]
    fn a_stop_id_and_time_read_back_exactly() {
        let mut r = sample();
        let mut off = 0;
        for i in 0..20_000u32 {
            let since_s = 1_797_639_582.0 + f64::from(i) * 0.000_123_457;
            let id = crate::StopId(u64::MAX - u64::from(i).wrapping_mul(0x9e37_79b9_7f4a_7c15) % (u64::MAX / 3));
            r.stop = Some(crate::StopLatch::of(id));
            r.estop_since_s = Some(since_s);
            let back: ArmStatusReport = serde_json::from_slice(&crate::status_to_json(&r)).expect("reads back");
            if back.stop != r.stop || back.estop_since_s != r.estop_since_s {
                off += 1;
            }
        }
        assert_eq!(off, 0, "{off} of 20000 stops read back changed");
    }

    fn sample() -> ArmStatusReport {
        serde_json::from_value(serde_json::json!({
            "arm": 1, "time_s": 0.0, "phase": "Idle", "pose": [0.3, 0.0, 0.0], "setpoint": [0.3, 0.0, 0.0],
            "target_apple": null, "target_world_m": null, "picks": 0, "faults": [], "watchdog_tripped": false,
            "estop_since_s": null, "timing": {"jitter_p50_us": 0.0, "jitter_p99_us": 0.0, "jitter_max_us": 0.0, "overruns": 0, "ticks": 0}
        }))
        .unwrap()
    }
}
