//! Who picks what next. Planning quality is a later issue; this is the trait
//! and a sound baseline.

use vinebank_msg::{AppleId, ArmId};

/// An apple an arm could start on now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The apple.
    pub apple: AppleId,
    /// Platform x at which the arm's window closes, m.
    pub window_closes_x_m: f64,
    /// Seconds until the window closes at the current speed (infinite when stopped).
    pub time_left_s: f64,
    /// Distance from the arm's collar to the apple now, m.
    pub distance_m: f64,
}

/// Chooses the next apple for a free arm from the feasible candidates
/// (unassigned, inside the arm's reach now, for long enough to pick).
pub trait AssignmentPolicy {
    /// Which candidate `arm` should take, if any.
    fn choose(&mut self, arm: ArmId, candidates: &[Candidate]) -> Option<AppleId>;
}

/// The baseline: every feasible apple can be reached at once, so "soonest"
/// is decided by the apple that is about to be lost: the free arm takes the
/// candidate whose window closes first, then the nearest, then the lowest id.
#[derive(Debug, Clone, Copy, Default)]
pub struct GreedySoonest;

impl AssignmentPolicy for GreedySoonest {
    fn choose(&mut self, _arm: ArmId, candidates: &[Candidate]) -> Option<AppleId> {
        candidates
            .iter()
            .min_by(|a, b| {
                a.window_closes_x_m.total_cmp(&b.window_closes_x_m).then(a.distance_m.total_cmp(&b.distance_m)).then(a.apple.cmp(&b.apple))
            })
            .map(|c| c.apple)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn takes_the_apple_about_to_leave_first() {
        let c = |id, closes, d| Candidate { apple: AppleId(id), window_closes_x_m: closes, time_left_s: 10.0, distance_m: d };
        let mut p = GreedySoonest;
        assert_eq!(p.choose(ArmId(0), &[c(1, 5.0, 0.5), c(2, 3.0, 0.9), c(3, 3.0, 0.7)]), Some(AppleId(3)));
        assert_eq!(p.choose(ArmId(0), &[]), None);
    }
}
