//! The apples waiting for an arm, indexed along the row.
//!
//! A re-plan asks "which waiting apples could this arm hold with the
//! platform here?". An arm only ever reaches apples within its reach of its
//! collar along the row ([`crate::ArmReach::apple_x_range_m`]), so the
//! waiting apples are kept sorted by their row-frame x and a re-plan reads
//! only the slice near each free arm, however long the book grows.

use std::collections::{BTreeMap, BTreeSet};
use vinebank_msg::AppleId;

/// Keys are row-frame x in micrometres: exact ordering, no float keys.
type XKey = i64;

/// The largest |x| an index key holds, m (a row is never this long).
const MAX_ABS_X_M: f64 = 1.0e9;

fn key_floor(x_m: f64) -> XKey {
    (x_m.clamp(-MAX_ABS_X_M, MAX_ABS_X_M) * 1e6).floor() as XKey
}

fn key_ceil(x_m: f64) -> XKey {
    (x_m.clamp(-MAX_ABS_X_M, MAX_ABS_X_M) * 1e6).ceil() as XKey
}

/// The set of waiting apples, by id and by row-frame x.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct WaitingIndex {
    by_id: BTreeMap<AppleId, XKey>,
    by_x: BTreeSet<(XKey, AppleId)>,
}

impl WaitingIndex {
    /// Adds `apple` at row-frame x `x_m` (again: no change).
    pub(crate) fn insert(&mut self, apple: AppleId, x_m: f64) {
        let key = key_floor(x_m);
        if let Some(old) = self.by_id.insert(apple, key) {
            self.by_x.remove(&(old, apple));
        }
        self.by_x.insert((key, apple));
    }

    /// Removes `apple`; whether it was there.
    pub(crate) fn remove(&mut self, apple: AppleId) -> bool {
        match self.by_id.remove(&apple) {
            Some(key) => self.by_x.remove(&(key, apple)),
            None => false,
        }
    }

    /// How many apples wait.
    pub(crate) fn len(&self) -> usize {
        self.by_id.len()
    }

    /// Every waiting apple, by id.
    pub(crate) fn ids(&self) -> impl Iterator<Item = AppleId> + '_ {
        self.by_id.keys().copied()
    }

    /// The waiting apples with row-frame x in `[lo_m, hi_m]`, by x.
    pub(crate) fn between(&self, lo_m: f64, hi_m: f64) -> impl Iterator<Item = AppleId> + '_ {
        // An empty or NaN range reads nothing (a reversed range would panic).
        let range = (lo_m <= hi_m).then(|| self.by_x.range((key_floor(lo_m), AppleId(0))..=(key_ceil(hi_m), AppleId(u32::MAX))));
        range.into_iter().flatten().map(|&(_, id)| id)
    }

    /// The waiting apples with row-frame x below `x_m`, by x.
    pub(crate) fn below(&self, x_m: f64) -> impl Iterator<Item = AppleId> + '_ {
        self.by_x.range(..(key_ceil(x_m), AppleId(0))).map(|&(_, id)| id)
    }

    /// Empties the index.
    pub(crate) fn clear(&mut self) {
        self.by_id.clear();
        self.by_x.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_query_finds_exactly_the_apples_inside() {
        let mut w = WaitingIndex::default();
        let xs = [0.0, 0.5, 0.5, 1.0, -2.0, 3.25];
        for (i, &x) in xs.iter().enumerate() {
            w.insert(AppleId(i as u32), x);
        }
        let got: Vec<u32> = w.between(0.5, 1.0).map(|a| a.0).collect();
        assert_eq!(got, vec![1, 2, 3], "both ends are inside, ties by id");
        assert_eq!(w.between(0.51, 0.99).count(), 0);
        assert_eq!(w.below(0.5).map(|a| a.0).collect::<Vec<_>>(), vec![4, 0], "strictly below, by x");
        assert_eq!(w.between(1.0, 0.0).count(), 0, "an empty range");
        assert_eq!(w.between(f64::NAN, 1.0).count(), 0, "a NaN range");
    }

    #[test]
    fn removing_and_moving_keep_both_orders_in_step() {
        let mut w = WaitingIndex::default();
        w.insert(AppleId(7), 1.0);
        w.insert(AppleId(7), 2.0);
        assert_eq!(w.len(), 1);
        assert_eq!(w.between(0.0, 1.5).count(), 0, "moved, not duplicated");
        assert!(w.remove(AppleId(7)));
        assert!(!w.remove(AppleId(7)));
        assert_eq!((w.len(), w.between(-10.0, 10.0).count()), (0, 0));
        w.insert(AppleId(1), f64::MAX);
        assert_eq!(w.between(0.0, f64::INFINITY).count(), 1, "huge x is clamped, not wrapped");
        w.clear();
        assert_eq!(w.ids().count(), 0);
    }
}
