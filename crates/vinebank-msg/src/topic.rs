//! Where messages go. In process a topic is a small value; over Zenoh it is
//! a key expression `vinebank/<bank>/...` (see [`Topic::key_expr`]).

use crate::ids::ArmId;
use serde::{Deserialize, Serialize};

/// The kinds of topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TopicKind {
    /// `arm/<id>/state`
    ArmState,
    /// `arm/<id>/outcome`
    ArmOutcome,
    /// `arm/<id>/assignment` (assignments and cancellations)
    ArmAssignment,
    /// `arm/<id>/heartbeat`
    ArmHeartbeat,
    /// `coordinator/heartbeat`
    CoordinatorHeartbeat,
    /// `detections`
    Detections,
    /// `platform`
    Platform,
    /// `estop`
    Estop,
    /// `scene/apples` (ground truth for simulated drivers)
    SceneApples,
    /// `platform/command` (the coordinator's orders to the platform's drive)
    PlatformCommand,
    /// `estop/release`: releases of the emergency stop, on a key of their
    /// own so that access control can let anyone engage and only an
    /// operator release.
    EstopRelease,
    /// `arm/<id>/tip` (a tracker's tip samples for a real arm)
    ArmTip,
}

impl TopicKind {
    /// Every kind.
    pub const ALL: [Self; 12] = [
        Self::ArmState,
        Self::ArmOutcome,
        Self::ArmAssignment,
        Self::ArmHeartbeat,
        Self::CoordinatorHeartbeat,
        Self::Detections,
        Self::Platform,
        Self::Estop,
        Self::SceneApples,
        Self::PlatformCommand,
        Self::EstopRelease,
        Self::ArmTip,
    ];

    /// Whether topics of this kind belong to one arm.
    #[must_use]
    pub fn per_arm(self) -> bool {
        matches!(self, Self::ArmState | Self::ArmOutcome | Self::ArmAssignment | Self::ArmHeartbeat | Self::ArmTip)
    }
}

/// A concrete topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Topic {
    /// Kind.
    pub kind: TopicKind,
    /// The arm, for per-arm kinds.
    pub arm: Option<ArmId>,
}

impl Topic {
    /// A bank-wide topic.
    #[must_use]
    pub fn bank(kind: TopicKind) -> Self {
        Self { kind, arm: None }
    }

    /// A per-arm topic.
    #[must_use]
    pub fn arm(kind: TopicKind, arm: ArmId) -> Self {
        Self { kind, arm: Some(arm) }
    }

    /// The Zenoh key expression of this topic in a bank.
    #[must_use]
    pub fn key_expr(&self, bank: &str) -> String {
        let arm = self.arm.map_or_else(|| "*".to_owned(), |a| a.0.to_string());
        match self.kind {
            TopicKind::ArmState => format!("vinebank/{bank}/arm/{arm}/state"),
            TopicKind::ArmOutcome => format!("vinebank/{bank}/arm/{arm}/outcome"),
            TopicKind::ArmAssignment => format!("vinebank/{bank}/arm/{arm}/assignment"),
            TopicKind::ArmHeartbeat => format!("vinebank/{bank}/arm/{arm}/heartbeat"),
            TopicKind::ArmTip => format!("vinebank/{bank}/arm/{arm}/tip"),
            TopicKind::CoordinatorHeartbeat => format!("vinebank/{bank}/coordinator/heartbeat"),
            TopicKind::Detections => format!("vinebank/{bank}/detections"),
            TopicKind::Platform => format!("vinebank/{bank}/platform"),
            TopicKind::Estop => format!("vinebank/{bank}/estop"),
            TopicKind::EstopRelease => format!("vinebank/{bank}/estop/release"),
            TopicKind::SceneApples => format!("vinebank/{bank}/scene/apples"),
            TopicKind::PlatformCommand => format!("vinebank/{bank}/platform/command"),
        }
    }

    /// The topic a key expression names in a bank, if it is one of ours.
    #[must_use]
    pub fn from_key_expr(bank: &str, key: &str) -> Option<Self> {
        let rest = key.strip_prefix("vinebank/")?.strip_prefix(bank)?.strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        let kind = |k| Some(Self::bank(k));
        match parts.as_slice() {
            ["arm", id, leaf] => {
                // One spelling per arm (`1`, never `01` or `+1`): an access
                // rule written for an arm's keys cannot be dodged.
                let canonical = id.bytes().all(|b| b.is_ascii_digit()) && (id.len() == 1 || !id.starts_with('0'));
                let arm = ArmId(id.parse().ok().filter(|_| canonical)?);
                let kind = match *leaf {
                    "state" => TopicKind::ArmState,
                    "outcome" => TopicKind::ArmOutcome,
                    "assignment" => TopicKind::ArmAssignment,
                    "heartbeat" => TopicKind::ArmHeartbeat,
                    "tip" => TopicKind::ArmTip,
                    _ => return None,
                };
                Some(Self::arm(kind, arm))
            }
            ["coordinator", "heartbeat"] => kind(TopicKind::CoordinatorHeartbeat),
            ["detections"] => kind(TopicKind::Detections),
            ["platform"] => kind(TopicKind::Platform),
            ["platform", "command"] => kind(TopicKind::PlatformCommand),
            ["estop"] => kind(TopicKind::Estop),
            ["estop", "release"] => kind(TopicKind::EstopRelease),
            ["scene", "apples"] => kind(TopicKind::SceneApples),
            _ => None,
        }
    }
}

/// Key of an arm's JSON status query: `vinebank/<bank>/arm/<id>/status`.
#[must_use]
pub fn arm_status_key(bank: &str, arm: ArmId) -> String {
    format!("vinebank/{bank}/arm/{}/status", arm.0)
}

/// Key of the coordinator's JSON status query: `vinebank/<bank>/coordinator/status`.
#[must_use]
pub fn coordinator_status_key(bank: &str) -> String {
    format!("vinebank/{bank}/coordinator/status")
}

/// Liveliness token of an arm's agent: `vinebank/<bank>/alive/arm/<id>`.
#[must_use]
pub fn alive_arm_key(bank: &str, arm: ArmId) -> String {
    format!("vinebank/{bank}/alive/arm/{}", arm.0)
}

/// Liveliness token of the coordinator: `vinebank/<bank>/alive/coordinator`.
#[must_use]
pub fn alive_coordinator_key(bank: &str) -> String {
    format!("vinebank/{bank}/alive/coordinator")
}

/// What a subscriber wants: one kind, for one arm or for all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TopicFilter {
    /// Kind.
    pub kind: TopicKind,
    /// `Some(arm)` for one arm, `None` for every arm (or a bank-wide kind).
    pub arm: Option<ArmId>,
}

impl TopicFilter {
    /// Every topic of a kind.
    #[must_use]
    pub fn all(kind: TopicKind) -> Self {
        Self { kind, arm: None }
    }

    /// One arm's topic of a kind.
    #[must_use]
    pub fn arm(kind: TopicKind, arm: ArmId) -> Self {
        Self { kind, arm: Some(arm) }
    }

    /// Whether a topic matches.
    #[must_use]
    pub fn matches(&self, topic: &Topic) -> bool {
        self.kind == topic.kind && (self.arm.is_none() || self.arm == topic.arm)
    }

    /// The Zenoh key expression (with `*` for every arm).
    #[must_use]
    pub fn key_expr(&self, bank: &str) -> String {
        Topic { kind: self.kind, arm: self.arm }.key_expr(bank)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_expressions_follow_the_documented_scheme() {
        assert_eq!(Topic::arm(TopicKind::ArmState, ArmId(2)).key_expr("b4"), "vinebank/b4/arm/2/state");
        assert_eq!(TopicFilter::all(TopicKind::ArmOutcome).key_expr("b4"), "vinebank/b4/arm/*/outcome");
        assert_eq!(Topic::bank(TopicKind::Estop).key_expr("b4"), "vinebank/b4/estop");
    }

    #[test]
    fn key_expressions_parse_back_to_their_topics() {
        for kind in TopicKind::ALL {
            let t = if kind.per_arm() { Topic::arm(kind, ArmId(12)) } else { Topic::bank(kind) };
            assert_eq!(Topic::from_key_expr("b-4", &t.key_expr("b-4")), Some(t), "{kind:?}");
            assert_eq!(Topic::from_key_expr("other", &t.key_expr("b-4")), None, "another bank's key");
        }
        for bad in [
            "vinebank/b-4/arm/x/state",
            "vinebank/b-4/arm/1/nope",
            "vinebank/b-4",
            "zenoh/b-4/estop",
            "vinebank/b-4/estop/extra",
            // Other spellings of arm 1: access rules are written for `arm/1`.
            "vinebank/b-4/arm/01/state",
            "vinebank/b-4/arm/+1/state",
            "vinebank/b-4/arm//state",
        ] {
            assert_eq!(Topic::from_key_expr("b-4", bad), None, "{bad}");
        }
    }

    #[test]
    fn arm_zero_has_its_one_spelling() {
        assert_eq!(Topic::from_key_expr("b", "vinebank/b/arm/0/state"), Some(Topic::arm(TopicKind::ArmState, ArmId(0))));
        assert_eq!(Topic::from_key_expr("b", "vinebank/b/arm/00/state"), None);
    }

    #[test]
    fn filters_match_kind_and_arm() {
        let t = Topic::arm(TopicKind::ArmState, ArmId(1));
        assert!(TopicFilter::all(TopicKind::ArmState).matches(&t));
        assert!(TopicFilter::arm(TopicKind::ArmState, ArmId(1)).matches(&t));
        assert!(!TopicFilter::arm(TopicKind::ArmState, ArmId(2)).matches(&t));
        assert!(!TopicFilter::all(TopicKind::ArmOutcome).matches(&t));
    }
}
