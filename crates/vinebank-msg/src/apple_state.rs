//! The states an apple goes through in the coordinator's book, by name.
//!
//! The coordinator's own state carries more (the arm, the reason); this is
//! the kind alone: what the status JSON, the harvest log and the view call it.

use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::fmt;

/// The kind of an apple's state. Its serde name (`unassigned`, ...) is
/// [`AppleStateKind::name`]; it orders by that name, so a map keyed by it
/// lists its keys alphabetically, as the status JSON always has.
///
/// The declaration order is the view's (its Rerun class ids 0..6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AppleStateKind {
    /// Waiting for an arm.
    Unassigned,
    /// An arm is on it.
    Assigned,
    /// In a catcher.
    Picked,
    /// Tried and missed.
    Missed,
    /// Given up after arm failures.
    Failed,
    /// No arm can hold it anywhere on the path.
    Unreachable,
    /// Its reach windows passed with no arm free.
    Expired,
}

impl AppleStateKind {
    /// Every kind, in declaration order.
    pub const ALL: [Self; 7] =
        [Self::Unassigned, Self::Assigned, Self::Picked, Self::Missed, Self::Failed, Self::Unreachable, Self::Expired];

    /// The final kinds: an apple in one of them stays there.
    pub const FINAL: [Self; 5] = [Self::Picked, Self::Missed, Self::Failed, Self::Unreachable, Self::Expired];

    /// The names of [`AppleStateKind::ALL`], in its order.
    pub const NAMES: [&str; 7] = {
        let mut names = [""; 7];
        let mut i = 0;
        while i < names.len() {
            names[i] = Self::ALL[i].name();
            i += 1;
        }
        names
    };

    /// The kind's name, as in the status JSON and the harvest log.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Unassigned => "unassigned",
            Self::Assigned => "assigned",
            Self::Picked => "picked",
            Self::Missed => "missed",
            Self::Failed => "failed",
            Self::Unreachable => "unreachable",
            Self::Expired => "expired",
        }
    }

    /// The kind a name names (the inverse of [`AppleStateKind::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether an apple in this state stays in it (picked, missed, failed, unreachable, expired).
    #[must_use]
    pub const fn is_final(self) -> bool {
        !matches!(self, Self::Unassigned | Self::Assigned)
    }
}

impl fmt::Display for AppleStateKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Ord for AppleStateKind {
    fn cmp(&self, other: &Self) -> Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for AppleStateKind {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn a_map_by_kind_lists_its_keys_alphabetically_as_the_status_always_has() {
        let by_kind: BTreeMap<AppleStateKind, usize> = AppleStateKind::ALL.into_iter().map(|k| (k, 0)).collect();
        assert_eq!(
            serde_json::to_string(&by_kind).unwrap(),
            r#"{"assigned":0,"expired":0,"failed":0,"missed":0,"picked":0,"unassigned":0,"unreachable":0}"#
        );
        let back: BTreeMap<AppleStateKind, usize> = serde_json::from_str(&serde_json::to_string(&by_kind).unwrap()).unwrap();
        assert_eq!(back, by_kind);
    }

    #[test]
    fn names_round_trip_and_are_the_serde_names() {
        for (k, name) in AppleStateKind::ALL.into_iter().zip(AppleStateKind::NAMES) {
            assert_eq!(k.name(), name);
            assert_eq!(AppleStateKind::from_name(name), Some(k));
            assert_eq!(k.to_string(), name);
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<AppleStateKind>(&format!("\"{name}\"")).unwrap(), k);
        }
        assert_eq!(AppleStateKind::from_name("ripe"), None);
        assert!(serde_json::from_str::<AppleStateKind>("\"ripe\"").is_err());
    }

    #[test]
    fn the_final_kinds_are_the_ones_after_assigned() {
        assert_eq!(AppleStateKind::FINAL, AppleStateKind::ALL[2..]);
        for k in AppleStateKind::ALL {
            assert_eq!(k.is_final(), AppleStateKind::FINAL.contains(&k), "{k}");
        }
    }
}
