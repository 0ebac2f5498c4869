//! Every message that crosses a process boundary in vinebank.
//!
//! One file per direction (as in dora's message crate):
//! * [`agent_to_coordinator`]: arm state, pick reports, heartbeats;
//! * [`coordinator_to_agent`]: assignments, cancellations, heartbeats, emergency stop;
//! * [`coordinator_to_platform`]: when to leave a stop or stay at it, how fast to drive;
//! * [`scene_to_coordinator`]: apple detections and platform odometry;
//! * [`scene_to_agent`]: where the apples really are (simulated drivers only);
//! * [`tracker_to_agent`]: where a real arm's tip is (motion capture);
//! * [`status`]: the JSON status reports answered to queries (an apple's
//!   state in them is an [`AppleStateKind`]);
//! * [`agent_to_local`]: the full-rate state frame for readers on the same host.
//!
//! [`codec`] is the only place a message becomes bytes or bytes a message:
//! a version field first, postcard after, and decoding rejects trailing
//! bytes, unknown versions and garbage with a typed error.
//! [`topic`] names where each message goes.

pub mod agent_to_coordinator;
pub mod agent_to_local;
pub mod apple_state;
pub mod codec;
pub mod coordinator_to_agent;
pub mod coordinator_to_platform;
pub mod ids;
pub mod samples;
pub mod scene_to_agent;
pub mod scene_to_coordinator;
pub mod status;
pub mod stop;
pub mod topic;
pub mod tracker_to_agent;

pub use agent_to_coordinator::{ArmPhase, ArmStatus, Heartbeat, PHASE_NAMES, PickReport, PickResult};
pub use agent_to_local::{STATE_FRAME_VERSION, StateFrame, fault_bits, phase_number, phase_of_number};
pub use apple_state::AppleStateKind;
pub use codec::{
    DecodeError, Schema, WIRE_VERSION, decode, decode_json_detections, decode_json_tip, encode, schema_of, status_from_json, status_to_json,
};
pub use coordinator_to_agent::{Assignment, Cancel};
pub use coordinator_to_platform::{PlatformCommand, PlatformOrder};
pub use ids::{AppleId, ArmId};
pub use scene_to_agent::{AppleTruth, TrueApple};
pub use scene_to_coordinator::{DetectedApple, Detections, PlatformOdometry};
pub use status::{AppleEntry, ArmEvent, ArmQueue, ArmStatusReport, CoordinatorStatusReport, DriverReport, LoopTiming};
pub use stop::{
    EmergencyStop, KeyError, MAX_STOPS_IN_FORCE, OperatorKeys, OperatorSecret, StopBook, StopChange, StopHeard, StopId, StopIgnored,
    StopLatch, StopRelease, learn_stop,
};
pub use topic::{Topic, TopicFilter, TopicKind};
pub use tracker_to_agent::TipSample;

use serde::{Deserialize, Serialize};

/// Any vinebank message. The codec encodes exactly this type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Agent -> coordinator: one arm's state.
    ArmStatus(ArmStatus),
    /// Agent -> coordinator: how a pick ended.
    PickReport(PickReport),
    /// Either way: I am alive.
    Heartbeat(Heartbeat),
    /// Coordinator -> agent: pick this apple.
    Assignment(Assignment),
    /// Coordinator -> agent: stop working on this apple.
    Cancel(Cancel),
    /// Anyone -> everyone: stop (one press).
    EmergencyStop(EmergencyStop),
    /// Scene -> coordinator: apples seen.
    Detections(Detections),
    /// Scene -> everyone: where the platform is.
    PlatformOdometry(PlatformOdometry),
    /// Scene -> simulated arm drivers: where the apples really are.
    AppleTruth(AppleTruth),
    /// Coordinator -> platform: leave the stop now.
    PlatformCommand(PlatformCommand),
    /// Tracker -> agent: where a real arm's tip is.
    TipSample(TipSample),
    /// Operator -> everyone: release the stops named (signed).
    StopRelease(StopRelease),
}

impl Message {
    /// The kind of topic this message is published on.
    #[must_use]
    pub fn topic_kind(&self) -> TopicKind {
        match self {
            Self::ArmStatus(_) => TopicKind::ArmState,
            Self::PickReport(_) => TopicKind::ArmOutcome,
            Self::Heartbeat(h) if h.arm.is_some() => TopicKind::ArmHeartbeat,
            Self::Heartbeat(_) => TopicKind::CoordinatorHeartbeat,
            Self::Assignment(_) | Self::Cancel(_) => TopicKind::ArmAssignment,
            Self::EmergencyStop(_) => TopicKind::Estop,
            Self::StopRelease(_) => TopicKind::EstopRelease,
            Self::Detections(_) => TopicKind::Detections,
            Self::PlatformOdometry(_) => TopicKind::Platform,
            Self::AppleTruth(_) => TopicKind::SceneApples,
            Self::PlatformCommand(_) => TopicKind::PlatformCommand,
            Self::TipSample(_) => TopicKind::ArmTip,
        }
    }

    /// The message's type name, as tagged on the wire (`ArmStatus`, ...).
    #[must_use]
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::ArmStatus(_) => "ArmStatus",
            Self::PickReport(_) => "PickReport",
            Self::Heartbeat(_) => "Heartbeat",
            Self::Assignment(_) => "Assignment",
            Self::Cancel(_) => "Cancel",
            Self::EmergencyStop(_) => "EmergencyStop",
            Self::Detections(_) => "Detections",
            Self::PlatformOdometry(_) => "PlatformOdometry",
            Self::AppleTruth(_) => "AppleTruth",
            Self::PlatformCommand(_) => "PlatformCommand",
            Self::TipSample(_) => "TipSample",
            Self::StopRelease(_) => "StopRelease",
        }
    }

    /// The topic this message is published on.
    #[must_use]
    pub fn topic(&self) -> Topic {
        let arm = match self {
            Self::ArmStatus(s) => Some(s.arm),
            Self::PickReport(r) => Some(r.arm),
            Self::Heartbeat(h) => h.arm,
            Self::Assignment(a) => Some(a.arm),
            Self::Cancel(c) => Some(c.arm),
            Self::TipSample(t) => Some(t.arm),
            _ => None,
        };
        Topic { kind: self.topic_kind(), arm }
    }
}
