//! Messages in another wire version: not malformed, but from a process
//! built from another version of vinebank. Counted by version, and each
//! version announced once, naming both, so that an operator who mixed
//! binaries learns it from the first log line instead of a rising
//! "malformed" count.

use std::collections::BTreeMap;
use vinebank_msg::WIRE_VERSION;

/// The wire versions met, with a count each.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct ForeignVersions {
    counts: BTreeMap<u16, u64>,
    unannounced: Vec<u16>,
}

impl ForeignVersions {
    /// One message in wire version `found` (not this build's).
    pub fn note(&mut self, found: u16) {
        let n = self.counts.entry(found).or_insert(0);
        if *n == 0 {
            self.unannounced.push(found);
        }
        *n += 1;
    }

    /// Messages by wire version, so far.
    #[must_use]
    pub fn counts(&self) -> &BTreeMap<u16, u64> {
        &self.counts
    }

    /// What to say about versions met since the last call (once per version).
    pub fn take_notices(&mut self) -> Vec<String> {
        self.unannounced.drain(..).map(notice).collect()
    }
}

/// Versions a vinebank release could speak: from 1 to a few past this
/// build's. Bytes that start with any other number are garbage, not a
/// message of another release, and count as malformed.
#[must_use]
pub fn plausible(found: u16) -> bool {
    (1..=WIRE_VERSION.saturating_add(16)).contains(&found)
}

/// The one line said when a version is first met.
#[must_use]
pub fn notice(found: u16) -> String {
    format!(
        "heard messages in wire version {found}, but this build speaks wire version {WIRE_VERSION}: a process of another vinebank release is on the bank (its messages are counted and dropped; run one release everywhere)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_version_is_announced_once_naming_both_and_every_message_is_counted() {
        let mut v = ForeignVersions::default();
        v.note(WIRE_VERSION + 1);
        v.note(WIRE_VERSION + 1);
        v.note(2);
        let n = v.take_notices();
        assert_eq!(n.len(), 2, "{n:?}");
        assert!(
            n[0].contains(&format!("wire version {}", WIRE_VERSION + 1)) && n[0].contains(&format!("speaks wire version {WIRE_VERSION}"))
        );
        v.note(2);
        assert!(v.take_notices().is_empty(), "said once");
        assert_eq!(v.counts().get(&2), Some(&2));
        assert_eq!(v.counts().get(&(WIRE_VERSION + 1)), Some(&2));
    }

    #[test]
    fn only_versions_a_release_could_speak_count_as_foreign() {
        assert!(plausible(1) && plausible(WIRE_VERSION - 1) && plausible(WIRE_VERSION + 3));
        assert!(!plausible(0) && !plausible(32767), "garbage, not a release");
    }
}
