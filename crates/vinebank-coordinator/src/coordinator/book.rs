//! The apple book: each apple's state and record, how an apple moves
//! between arms and back to the waiting ones, and the book's invariants
//! (every apple in one state, never lost, never on two arms).

use super::Coordinator;
use crate::reach::Window;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::BTreeSet;
use vinebank_msg::{AppleId, AppleStateKind, ArmId, Cancel, Message};

/// Where an apple is in its life.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum AppleState {
    /// Waiting for an arm.
    Unassigned,
    /// An arm is on it.
    Assigned {
        /// The arm.
        arm: ArmId,
    },
    /// In a catcher. Final.
    Picked {
        /// The arm that picked it.
        arm: ArmId,
    },
    /// An arm tried and missed (grasp failed, dropped, not reached). Final.
    Missed {
        /// The arm.
        arm: ArmId,
        /// Why.
        reason: String,
    },
    /// Arms failed on it too often (faults, aborts). Final.
    Failed {
        /// The last reason.
        reason: String,
    },
    /// No arm can hold it anywhere on the path. Final.
    Unreachable {
        /// Why, from the nearest arm's workspace check.
        reason: String,
    },
    /// Reachable once, but every window passed before an arm was free. Final.
    Expired,
}

impl AppleState {
    /// The state's kind, as the status report and the harvest log name it.
    #[must_use]
    pub fn kind(&self) -> AppleStateKind {
        match self {
            Self::Unassigned => AppleStateKind::Unassigned,
            Self::Assigned { .. } => AppleStateKind::Assigned,
            Self::Picked { .. } => AppleStateKind::Picked,
            Self::Missed { .. } => AppleStateKind::Missed,
            Self::Failed { .. } => AppleStateKind::Failed,
            Self::Unreachable { .. } => AppleStateKind::Unreachable,
            Self::Expired => AppleStateKind::Expired,
        }
    }

    /// The arm it is assigned to, or that picked or missed it.
    #[must_use]
    pub fn arm(&self) -> Option<ArmId> {
        match self {
            Self::Assigned { arm } | Self::Picked { arm } | Self::Missed { arm, .. } => Some(*arm),
            _ => None,
        }
    }

    /// Why, for missed, failed and unreachable apples.
    #[must_use]
    pub fn reason(&self) -> Option<&str> {
        match self {
            Self::Missed { reason, .. } | Self::Failed { reason } | Self::Unreachable { reason } => Some(reason),
            _ => None,
        }
    }
}

impl AppleState {
    /// Whether the apple's story is over.
    #[must_use]
    pub fn is_final(&self) -> bool {
        self.kind().is_final()
    }
}

/// One apple in the book.
#[derive(Debug, Clone, PartialEq)]
pub struct AppleRecord {
    /// Id.
    pub id: AppleId,
    /// Row-frame position, m.
    pub world_m: Vector3<f64>,
    /// Diameter, m.
    pub diameter_m: f64,
    /// State.
    pub state: AppleState,
    /// Where along the path each arm can hold it.
    pub windows: Vec<Window>,
    /// Failed attempts so far.
    pub failures: u32,
    /// The harvest's record of it (times and attempts).
    pub history: AppleHistory,
}

impl AppleRecord {
    /// The platform x at which the last of its windows that `keep` keeps
    /// closes, m (negative infinity when none is kept): the apple's last
    /// chance on those arms.
    #[must_use]
    pub fn last_close_x_m(&self, keep: impl Fn(&Window) -> bool) -> f64 {
        self.windows.iter().filter(|w| keep(w)).map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// When things happened to an apple: what a grower's harvest log keeps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AppleHistory {
    /// When it was first detected, s (the coordinator's clock).
    pub detected_s: f64,
    /// Times an arm was given it (or was found on it).
    pub assignments: u32,
    /// When an arm was last given it, s.
    pub last_assigned_s: Option<f64>,
    /// When it reached its final state, s.
    pub finished_s: Option<f64>,
    /// The cycle of the pick that ended it, s (picked or missed).
    pub cycle_s: Option<f64>,
}

impl Coordinator {
    /// An idle slot's arm says it is on `apple`: a pick this coordinator did
    /// not start (it restarted while the arm worked). A final apple's report
    /// is simply late; an apple given to another arm is cancelled on this
    /// one; otherwise the arm keeps it.
    pub(super) fn adopt(&mut self, now_s: f64, arm: ArmId, apple: AppleId) {
        let state = self.apples.get(&apple).map(|a| a.state.clone());
        match state {
            Some(s) if s.is_final() => return,
            Some(AppleState::Assigned { arm: other }) if other != arm => {
                self.outbox.push(Message::Cancel(Cancel { arm, apple, epoch: self.params.epoch_us }));
                return;
            }
            Some(_) => {
                if let Some(rec) = self.apples.get_mut(&apple) {
                    rec.state = AppleState::Assigned { arm };
                    rec.history.assignments += 1;
                    rec.history.last_assigned_s = Some(now_s);
                }
                self.waiting.remove(apple);
            }
            None => {
                self.adopted.insert(apple, arm);
            }
        }
        if let Some(slot) = self.arms.get_mut(&arm) {
            slot.work.apple = Some(apple);
            slot.work.busy_since_s = Some(now_s);
        }
        self.stats.adopted += 1;
        self.dirty = true;
    }

    /// Takes `apple` off `arm` and back into the waiting apples.
    pub(super) fn give_back(&mut self, now_s: f64, arm: ArmId, apple: AppleId) {
        if let Some(slot) = self.arms.get_mut(&arm) {
            if slot.work.apple != Some(apple) {
                return;
            }
            slot.work.apple = None;
            slot.work.reclaim_at_s = None;
            slot.stop_busy(now_s);
        }
        self.adopted.remove(&apple);
        if let Some(rec) = self.apples.get_mut(&apple)
            && !rec.state.is_final()
        {
            rec.state = AppleState::Unassigned;
            self.waiting.insert(apple, rec.world_m.x);
        }
        self.dirty = true;
    }

    /// Expires the waiting apples whose every window closed before `x`.
    /// Only apples behind the bank's far edge can have (a window opens
    /// at most a reach ahead of the apple's abeam position), so the scan
    /// reads the index up to there.
    pub(super) fn expire(&mut self, now_s: f64, x: f64) {
        let (_, hi) = self.bank_apple_x_range_m(x);
        let gone: Vec<AppleId> =
            self.waiting.below(hi).filter(|id| self.apples.get(id).is_some_and(|a| a.windows.iter().all(|w| w.to_x_m < x))).collect();
        for id in gone {
            self.waiting.remove(id);
            if let Some(a) = self.apples.get_mut(&id) {
                a.state = AppleState::Expired;
                a.history.finished_s = Some(now_s);
            }
        }
    }

    /// Ends the run: apples still waiting become `Expired`, assigned ones are
    /// cancelled and become `Expired` too, so every apple ends final.
    pub fn close(&mut self, now_s: f64) {
        // Every detection gets a state, however late.
        self.take_in_detections(usize::MAX);
        for slot in self.arms.values_mut() {
            if let Some(apple) = slot.work.apple.take() {
                slot.stop_busy(now_s);
                self.outbox.push(Message::Cancel(Cancel { arm: slot.reach.arm, apple, epoch: self.params.epoch_us }));
            }
        }
        for a in self.apples.values_mut() {
            if !a.state.is_final() {
                a.state = AppleState::Expired;
                a.history.finished_s = Some(now_s);
            }
        }
        self.waiting.clear();
        self.adopted.clear();
    }

    /// Checks the book's invariants; `Err` names the first broken one.
    pub fn check_invariants(&self) -> Result<(), String> {
        let unassigned: BTreeSet<AppleId> = self.apples.values().filter(|a| a.state == AppleState::Unassigned).map(|a| a.id).collect();
        let waiting: BTreeSet<AppleId> = self.waiting.ids().collect();
        if unassigned != waiting || self.waiting.len() != waiting.len() {
            return Err(format!("the waiting index {waiting:?} differs from the unassigned apples {unassigned:?}"));
        }
        for id in &waiting {
            let Some(a) = self.apples.get(id) else { continue };
            if self.waiting.between(a.world_m.x, a.world_m.x).all(|w| w != *id) {
                return Err(format!("waiting apple {id} is not indexed at its x {}", a.world_m.x));
            }
        }
        if self.pending.iter().any(|p| self.apples.contains_key(&p.id)) || self.pending.len() != self.pending_ids.len() {
            return Err("a pending detection is also in the book, or the pending ids are out of step".to_owned());
        }
        for slot in self.arms.values() {
            if let Some(apple) = slot.work.apple {
                match self.apples.get(&apple).map(|a| &a.state) {
                    Some(AppleState::Assigned { arm }) if *arm == slot.reach.arm => {}
                    None if self.adopted.get(&apple) == Some(&slot.reach.arm) => {}
                    other => return Err(format!("arm {} holds apple {apple} whose state is {other:?}", slot.reach.arm)),
                }
            }
        }
        for a in self.apples.values() {
            if let AppleState::Assigned { arm } = a.state {
                let holders = self.arms.values().filter(|s| s.work.apple == Some(a.id)).count();
                if holders != 1 || self.arms.get(&arm).and_then(|s| s.work.apple) != Some(a.id) {
                    return Err(format!("apple {} assigned to arm {arm} but held by {holders} arms", a.id));
                }
            }
        }
        Ok(())
    }
}
