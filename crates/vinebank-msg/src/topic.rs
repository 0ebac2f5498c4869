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
}

impl TopicKind {
    /// Whether topics of this kind belong to one arm.
    #[must_use]
    pub fn per_arm(self) -> bool {
        matches!(self, Self::ArmState | Self::ArmOutcome | Self::ArmAssignment | Self::ArmHeartbeat)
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
            TopicKind::CoordinatorHeartbeat => format!("vinebank/{bank}/coordinator/heartbeat"),
            TopicKind::Detections => format!("vinebank/{bank}/detections"),
            TopicKind::Platform => format!("vinebank/{bank}/platform"),
            TopicKind::Estop => format!("vinebank/{bank}/estop"),
        }
    }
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
    fn filters_match_kind_and_arm() {
        let t = Topic::arm(TopicKind::ArmState, ArmId(1));
        assert!(TopicFilter::all(TopicKind::ArmState).matches(&t));
        assert!(TopicFilter::arm(TopicKind::ArmState, ArmId(1)).matches(&t));
        assert!(!TopicFilter::arm(TopicKind::ArmState, ArmId(2)).matches(&t));
        assert!(!TopicFilter::all(TopicKind::ArmOutcome).matches(&t));
    }
}
