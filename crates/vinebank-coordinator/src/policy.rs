//! Who picks what next, and when the platform moves on.
//!
//! A policy sees one planning epoch whole: every free arm and every
//! feasible (arm, apple) pair at once, and answers with a set of pairs. The
//! coordinator keeps its invariants outside the policies: it drops a pair
//! that is not among the candidates, a second apple for one arm, a second
//! arm for one apple, and any pair the interference rule forbids.
//!
//! * [`GreedySoonest`] (`greedy`): the baseline, arm by arm, the apple about
//!   to leave that arm first; the platform moves as configured.
//! * [`OptimalAssignment`] (`hungarian`): one optimal assignment per epoch
//!   (Kuhn-Munkres, from the `pathfinding` crate) over costs that weigh how
//!   soon each apple is lost to the whole bank and how long the pick takes;
//!   the platform moves as configured.
//! * [`LookAhead`] (`lookahead`, and `best`): the same assignment, leaving
//!   the apples several arms could take to the arms with less work of their
//!   own (a stop's work ends sooner), and it
//!   drives the platform: it leaves a stop as soon as moving on loses no
//!   apple (every waiting or assigned apple stays in reach of a working arm
//!   past the next stop), and stays past the configured dwell while moving
//!   on would lose one, so the bank dwells exactly as long as it has work.

use crate::tuning::{MIN_HOP_M, URGENCY_HORIZON_S};
use pathfinding::kuhn_munkres::kuhn_munkres;
use pathfinding::matrix::Matrix;
use vinebank_msg::{AppleId, ArmId};

/// An (arm, apple) pair the arm could start on now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The arm.
    pub arm: ArmId,
    /// The apple.
    pub apple: AppleId,
    /// Platform x at which this arm's window on the apple closes, m.
    pub window_closes_x_m: f64,
    /// Platform x at which the last window of any working arm on the apple closes, m.
    pub last_window_closes_x_m: f64,
    /// Distance from the arm's collar to the apple now, m.
    pub distance_m: f64,
    /// The arm's current estimate of how long this pick takes, s.
    pub pick_estimate_s: f64,
    /// When other working arms could start on this apple here too: the
    /// work only this arm can do here, s (0 for an apple no other arm can
    /// reach now). The look-ahead policy leaves shared apples to the arms
    /// with less work of their own, so that a stop's work ends sooner.
    pub share_penalty_s: f64,
}

/// One planning epoch, as a policy sees it.
#[derive(Debug, Clone, Copy)]
pub struct PlanInput<'a> {
    /// Coordinator time, s.
    pub now_s: f64,
    /// Platform x now, m.
    pub platform_x_m: f64,
    /// The platform's cruise speed, m/s.
    pub cruise_speed_mps: f64,
    /// Arms free to start a pick, by id.
    pub free_arms: &'a [ArmId],
    /// Every feasible pair (arm free, apple waiting, in reach long enough).
    pub candidates: &'a [Candidate],
}

/// Where the platform is, for a decision to leave a stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopInput {
    /// The stop's x, m.
    pub stop_x_m: f64,
    /// The next stop's x, m.
    pub next_stop_x_m: f64,
    /// Apples, waiting or being picked, that moving to the next stop would
    /// lose: their last window on a working arm closes before it.
    pub at_risk: usize,
    /// Free working arms with nothing they could start here.
    pub arms_without_work: usize,
    /// The furthest the platform could move on from here without passing
    /// an apple by (every waiting or running pick stays inside a working
    /// arm's window), m; at most to the next stop.
    pub lossless_hop_m: f64,
}

/// A planning policy.
pub trait AssignmentPolicy {
    /// The policy's name, as `--policy` and `[coordinator] policy` spell it.
    fn name(&self) -> &'static str;

    /// The pairs to start now. Pairs that break a rule are dropped by the coordinator.
    fn plan(&mut self, input: &PlanInput<'_>) -> Vec<(ArmId, AppleId)>;

    /// Whether the platform, standing at a stop, should leave it now. `None`:
    /// this policy leaves the platform's motion as configured.
    fn leave_stop(&mut self, _stop: &StopInput) -> Option<bool> {
        None
    }

    /// Whether the platform, standing at a stop whose time is running out,
    /// should stay past it (a lease the coordinator renews while this says
    /// so and the bank makes progress). `false`: the configured dwell is the
    /// longest a stop lasts.
    fn stay_at_stop(&mut self, _stop: &StopInput) -> bool {
        false
    }

    /// Whether this policy may order the platform away from a stop at any
    /// moment: then a pick started at a stop may see the platform drive on
    /// at cruise speed for its whole duration, and the interference rule is
    /// checked along that stretch, not just to the next stop.
    fn drives_platform(&self) -> bool {
        false
    }
}

/// The baseline: arm by arm in id order, the free arm takes the candidate
/// whose window on it closes first, then the nearest, then the lowest id.
#[derive(Debug, Clone, Copy, Default)]
pub struct GreedySoonest;

impl AssignmentPolicy for GreedySoonest {
    fn name(&self) -> &'static str {
        "greedy"
    }

    fn plan(&mut self, input: &PlanInput<'_>) -> Vec<(ArmId, AppleId)> {
        let mut taken = std::collections::BTreeSet::new();
        let mut out = Vec::new();
        for &arm in input.free_arms {
            let best = input.candidates.iter().filter(|c| c.arm == arm && !taken.contains(&c.apple)).min_by(|a, b| {
                a.window_closes_x_m.total_cmp(&b.window_closes_x_m).then(a.distance_m.total_cmp(&b.distance_m)).then(a.apple.cmp(&b.apple))
            });
            if let Some(c) = best {
                taken.insert(c.apple);
                out.push((arm, c.apple));
            }
        }
        out
    }
}

/// The cost of a pair, s: how soon the bank loses the apple (slack at
/// cruise speed, capped) plus how long this arm needs for it.
/// With `balance`, plus the arm's own work when the apple is one other
/// arms could take (see [`Candidate::share_penalty_s`]).
fn pair_cost_s(c: &Candidate, input: &PlanInput<'_>, balance: bool) -> f64 {
    let slack_m = (c.last_window_closes_x_m - input.platform_x_m).max(0.0);
    let slack_s = (slack_m / input.cruise_speed_mps.max(1e-6)).min(URGENCY_HORIZON_S);
    let share_s = if balance { c.share_penalty_s.clamp(0.0, URGENCY_HORIZON_S) } else { 0.0 };
    slack_s + c.pick_estimate_s.clamp(0.0, URGENCY_HORIZON_S) + share_s
}

/// One optimal assignment per epoch: as many arms busy as possible, and
/// among those plans the one that starts the most urgent, quickest picks.
#[derive(Debug, Clone, Copy, Default)]
pub struct OptimalAssignment;

/// Solves one epoch's assignment (shared by the optimal and look-ahead policies).
///
/// Only each arm's `n` cheapest candidates enter the matrix, `n` the number
/// of arms with any: an optimal assignment never needs another (if an arm
/// took an apple outside its `n` cheapest, one of those is left free by the
/// other `n - 1` arms and is at least as good), so the matrix stays
/// arms x a few arms however many apples are in view.
fn assign_optimally(input: &PlanInput<'_>, balance: bool) -> Vec<(ArmId, AppleId)> {
    let mut arms: Vec<ArmId> = input.free_arms.iter().copied().filter(|a| input.candidates.iter().any(|c| c.arm == *a)).collect();
    arms.sort_unstable();
    arms.dedup();
    if arms.is_empty() {
        return Vec::new();
    }
    // Weights to maximise: a feasible pair is worth far more than any cost
    // difference (so the most arms get work), infeasible pairs are never taken.
    const SCALE: f64 = 1_000.0;
    const FEASIBLE: i64 = 10_000_000_000;
    const INFEASIBLE: i64 = -1_000_000_000_000;
    let weight = |c: &Candidate| FEASIBLE - (pair_cost_s(c, input, balance) * SCALE).round() as i64;
    let mut kept: Vec<(ArmId, AppleId, i64)> = Vec::new();
    for &arm in &arms {
        let mut mine: Vec<(ArmId, AppleId, i64)> =
            input.candidates.iter().filter(|c| c.arm == arm).map(|c| (arm, c.apple, weight(c))).collect();
        mine.sort_unstable_by(|a, b| b.2.cmp(&a.2).then(a.1.cmp(&b.1)));
        mine.dedup_by_key(|p| p.1);
        mine.truncate(arms.len());
        kept.extend(mine);
    }
    let mut apples: Vec<AppleId> = kept.iter().map(|p| p.1).collect();
    apples.sort_unstable();
    apples.dedup();
    // Kuhn-Munkres wants no more rows than columns: rows are the smaller side.
    let arms_are_rows = arms.len() <= apples.len();
    let (rows, cols) = if arms_are_rows { (arms.len(), apples.len()) } else { (apples.len(), arms.len()) };
    let mut data = vec![INFEASIBLE; rows * cols];
    for &(arm, apple, w) in &kept {
        let (Ok(i), Ok(j)) = (arms.binary_search(&arm), apples.binary_search(&apple)) else { continue };
        let (r, c) = if arms_are_rows { (i, j) } else { (j, i) };
        data[r * cols + c] = data[r * cols + c].max(w);
    }
    let Ok(matrix) = Matrix::from_vec(rows, cols, data) else { return Vec::new() };
    let (_, by_row) = kuhn_munkres(&matrix);
    let mut out: Vec<(ArmId, AppleId)> = by_row
        .iter()
        .enumerate()
        .filter(|&(r, &c)| matrix[(r, c)] > 0)
        .map(|(r, &c)| if arms_are_rows { (arms[r], apples[c]) } else { (arms[c], apples[r]) })
        .collect();
    out.sort_unstable();
    out
}

impl AssignmentPolicy for OptimalAssignment {
    fn name(&self) -> &'static str {
        "hungarian"
    }

    fn plan(&mut self, input: &PlanInput<'_>) -> Vec<(ArmId, AppleId)> {
        assign_optimally(input, false)
    }
}

/// The optimal assignment, and a platform that leaves each stop as soon as
/// moving on loses no apple.
#[derive(Debug, Clone, Copy, Default)]
pub struct LookAhead;

impl AssignmentPolicy for LookAhead {
    fn name(&self) -> &'static str {
        "lookahead"
    }

    fn plan(&mut self, input: &PlanInput<'_>) -> Vec<(ArmId, AppleId)> {
        assign_optimally(input, true)
    }

    fn leave_stop(&mut self, stop: &StopInput) -> Option<bool> {
        // Nothing is lost by moving on; or arms stand without work while a
        // shorter move would lose nothing and bring them fruit (the rest
        // keep their apples in reach at the nearer stop).
        Some(stop.at_risk == 0 || (stop.arms_without_work > 0 && stop.lossless_hop_m >= MIN_HOP_M))
    }

    fn stay_at_stop(&mut self, stop: &StopInput) -> bool {
        stop.at_risk > 0
    }

    fn drives_platform(&self) -> bool {
        true
    }
}

pub use vinebank_config::POLICY_NAMES;

/// The policy called `name` (`greedy`, `hungarian`, `lookahead`, or `best`,
/// which is `lookahead`).
pub fn policy_by_name(name: &str) -> Result<Box<dyn AssignmentPolicy + Send>, UnknownPolicy> {
    match name {
        "greedy" => Ok(Box::new(GreedySoonest)),
        "hungarian" => Ok(Box::new(OptimalAssignment)),
        "lookahead" | "best" => Ok(Box::new(LookAhead)),
        other => Err(UnknownPolicy(other.to_owned())),
    }
}

/// A policy name nobody knows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown policy {0:?} (known: greedy, hungarian, lookahead, best)")]
pub struct UnknownPolicy(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    fn c(arm: u16, id: u32, closes: f64, last: f64, d: f64) -> Candidate {
        Candidate {
            arm: ArmId(arm),
            apple: AppleId(id),
            window_closes_x_m: closes,
            last_window_closes_x_m: last,
            distance_m: d,
            pick_estimate_s: 6.0,
            share_penalty_s: 0.0,
        }
    }

    fn input<'a>(arms: &'a [ArmId], cands: &'a [Candidate]) -> PlanInput<'a> {
        PlanInput { now_s: 0.0, platform_x_m: 0.0, cruise_speed_mps: 0.25, free_arms: arms, candidates: cands }
    }

    #[test]
    fn greedy_takes_the_apple_about_to_leave_first() {
        let cands = [c(0, 1, 5.0, 5.0, 0.5), c(0, 2, 3.0, 3.0, 0.9), c(0, 3, 3.0, 3.0, 0.7)];
        assert_eq!(GreedySoonest.plan(&input(&[ArmId(0)], &cands)), vec![(ArmId(0), AppleId(3))]);
        assert!(GreedySoonest.plan(&input(&[ArmId(0)], &[])).is_empty());
    }

    #[test]
    fn the_optimal_assignment_keeps_more_arms_busy_than_greedy() {
        // Arm 0 can take apples 1 and 2, arm 1 only apple 1. Greedy gives
        // arm 0 apple 1 (it closes first) and leaves arm 1 idle.
        let arms = [ArmId(0), ArmId(1)];
        let cands = [c(0, 1, 1.0, 2.0, 0.5), c(0, 2, 3.0, 3.0, 0.5), c(1, 1, 2.0, 2.0, 0.5)];
        let greedy = GreedySoonest.plan(&input(&arms, &cands));
        assert_eq!(greedy, vec![(ArmId(0), AppleId(1))]);
        let optimal = OptimalAssignment.plan(&input(&arms, &cands));
        assert_eq!(optimal, vec![(ArmId(0), AppleId(2)), (ArmId(1), AppleId(1))]);
    }

    #[test]
    fn the_optimal_assignment_prefers_the_apple_the_bank_loses_first() {
        // One arm, two apples: apple 2 leaves the whole bank sooner.
        let cands = [c(0, 1, 1.0, 4.0, 0.5), c(0, 2, 2.0, 2.0, 0.5)];
        assert_eq!(OptimalAssignment.plan(&input(&[ArmId(0)], &cands)), vec![(ArmId(0), AppleId(2))]);
        // More arms than apples works too.
        let arms = [ArmId(0), ArmId(1), ArmId(2)];
        let cands = [c(2, 7, 1.0, 1.0, 0.5)];
        assert_eq!(OptimalAssignment.plan(&input(&arms, &cands)), vec![(ArmId(2), AppleId(7))]);
    }

    /// The full matrix, every candidate in it: the reference the pruned solve must match.
    fn full_assignment_cost(input: &PlanInput<'_>) -> (usize, f64) {
        // Exhaustive over arms (at most 4 here): the most pairs, then the least cost.
        fn go(arms: &[ArmId], used: &mut Vec<AppleId>, cands: &[Candidate], input: &PlanInput<'_>) -> (usize, f64) {
            let Some((&arm, rest)) = arms.split_first() else { return (0, 0.0) };
            let mut best = go(rest, used, cands, input);
            for c in cands.iter().filter(|c| c.arm == arm) {
                if used.contains(&c.apple) {
                    continue;
                }
                used.push(c.apple);
                let (n, cost) = go(rest, used, cands, input);
                used.pop();
                let cand = (n + 1, cost + pair_cost_s(c, input, false));
                if cand.0 > best.0 || (cand.0 == best.0 && cand.1 < best.1 - 1e-9) {
                    best = cand;
                }
            }
            best
        }
        go(input.free_arms, &mut Vec::new(), input.candidates, input)
    }

    #[test]
    fn keeping_each_arms_cheapest_candidates_loses_no_optimal_plan() {
        // Random epochs: many apples, few arms, overlapping reach.
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % 10_000) as f64 / 10_000.0
        };
        for _ in 0..200 {
            let arms: Vec<ArmId> = (0..4).map(ArmId).collect();
            let mut cands = Vec::new();
            for apple in 0..12 {
                for &arm in &arms {
                    if next() < 0.5 {
                        let closes = 1.0 + 5.0 * next();
                        cands.push(c(arm.0, apple, closes, closes + 2.0 * next(), 0.5));
                    }
                }
            }
            let inp = input(&arms, &cands);
            let plan = OptimalAssignment.plan(&inp);
            let cost: f64 = plan
                .iter()
                .map(|(a, p)| pair_cost_s(cands.iter().find(|c| c.arm == *a && c.apple == *p).expect("a candidate"), &inp, false))
                .sum();
            let (n, best) = full_assignment_cost(&inp);
            assert_eq!(plan.len(), n, "as many arms busy as the full solve");
            assert!((cost - best).abs() < 1e-2, "cost {cost} vs optimal {best}");
        }
    }

    #[test]
    fn the_look_ahead_policy_leaves_shared_apples_to_arms_with_less_work_of_their_own() {
        // Arm 0 is free; apple 1 another arm could take too, apple 2 only
        // arm 0 can, and arm 0 has 30 s of such work here.
        let shared = Candidate { share_penalty_s: 30.0, ..c(0, 1, 1.0, 1.0, 0.5) };
        let own = c(0, 2, 1.5, 1.5, 0.5);
        let cands = [shared, own];
        let arms = [ArmId(0)];
        assert_eq!(LookAhead.plan(&input(&arms, &cands)), vec![(ArmId(0), AppleId(2))], "its own apple first");
        assert_eq!(OptimalAssignment.plan(&input(&arms, &cands)), vec![(ArmId(0), AppleId(1))], "hungarian: the most urgent");
    }

    #[test]
    fn the_look_ahead_policy_leaves_a_stop_only_when_nothing_is_lost() {
        let at = |n| StopInput { stop_x_m: 1.0, next_stop_x_m: 1.45, at_risk: n, arms_without_work: 0, lossless_hop_m: 0.0 };
        assert_eq!(LookAhead.leave_stop(&at(0)), Some(true));
        assert_eq!(LookAhead.leave_stop(&at(2)), Some(false));
        // Arms without work, and a shorter move that loses nothing: go on to it.
        let idle = |hop_m| StopInput { arms_without_work: 1, lossless_hop_m: hop_m, ..at(2) };
        assert_eq!(LookAhead.leave_stop(&idle(MIN_HOP_M)), Some(true));
        assert_eq!(LookAhead.leave_stop(&idle(0.5 * MIN_HOP_M)), Some(false), "too short a move to bring fruit");
        assert_eq!(LookAhead.leave_stop(&StopInput { arms_without_work: 0, ..idle(0.3) }), Some(false), "every arm busy: stay");
        assert_eq!(GreedySoonest.leave_stop(&at(0)), None, "greedy keeps the configured motion");
    }

    #[test]
    fn policies_by_name() {
        for n in POLICY_NAMES {
            assert!(policy_by_name(n).is_ok(), "{n}");
        }
        assert_eq!(policy_by_name("best").unwrap().name(), "lookahead");
        assert!(policy_by_name("random").err().is_some_and(|e| e.to_string().contains("greedy")));
    }
}
