//! Detections in: queued as they come, entered in the book with their
//! windows a bounded number at a time (the window search is the costly
//! part), or `Unreachable` with the nearest arm's reason.

use super::{AppleHistory, AppleRecord, AppleState, Coordinator};
use crate::reach::{Window, windows_for_all};
use nalgebra::Vector3;
use vinebank_msg::{AppleId, Detections};

/// A detection waiting for its windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PendingApple {
    pub(super) id: AppleId,
    world_m: Vector3<f64>,
    diameter_m: f64,
    detected_s: f64,
}

/// How much detection input the coordinator takes: each bound turns what
/// lies past it into a counted refusal that names it, so that no sender
/// (one vision credential) can make the coordinator queue without end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntakeLimits {
    /// Apples in one detections message; a larger message is refused whole.
    pub max_apples_per_message: usize,
    /// Apples waiting for their window search.
    pub max_pending: usize,
    /// Apples in the book and waiting together.
    pub max_book: usize,
}

impl Default for IntakeLimits {
    /// The bank config's defaults.
    fn default() -> Self {
        Self { max_apples_per_message: 50_000, max_pending: 100_000, max_book: 250_000 }
    }
}

impl IntakeLimits {
    /// The limits a bank's `[coordinator]` section sets.
    #[must_use]
    pub fn for_bank(bank: &vinebank_config::BankConfig) -> Self {
        let co = &bank.coordinator;
        let n = |v: u32| usize::try_from(v).unwrap_or(usize::MAX);
        Self {
            max_apples_per_message: n(co.max_apples_per_message),
            max_pending: n(co.max_pending_detections),
            max_book: n(co.max_book_apples),
        }
    }
}

/// A detection input refused at one of the [`IntakeLimits`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntakeRefusal {
    /// A detections message with more apples than the per-message limit.
    MessageTooLarge {
        /// Its apples.
        apples: usize,
        /// The limit.
        limit: usize,
    },
    /// Apples past the pending limit.
    PendingFull {
        /// The limit.
        limit: usize,
    },
    /// Apples past the book's limit.
    BookFull {
        /// The limit.
        limit: usize,
    },
}

impl IntakeRefusal {
    fn index(self) -> usize {
        match self {
            Self::MessageTooLarge { .. } => 0,
            Self::PendingFull { .. } => 1,
            Self::BookFull { .. } => 2,
        }
    }
}

impl std::fmt::Display for IntakeRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::MessageTooLarge { apples, limit } => {
                write!(f, "refused a detections message of {apples} apples: more than coordinator.max_apples_per_message = {limit}")
            }
            Self::PendingFull { limit } => {
                write!(f, "refusing detections: {limit} apples already wait for their windows (coordinator.max_pending_detections)")
            }
            Self::BookFull { limit } => {
                write!(f, "refusing detections: the book holds {limit} apples (coordinator.max_book_apples)")
            }
        }
    }
}

impl Coordinator {
    /// Queues new detections; their windows are searched by
    /// [`Coordinator::take_in_detections`], a bounded number per tick.
    /// What lies past the [`IntakeLimits`] is refused and counted.
    pub(super) fn detections(&mut self, now_s: f64, d: &Detections) {
        let limits = self.params.intake;
        if d.apples.len() > limits.max_apples_per_message {
            self.stats.detections_refused += 1;
            self.refuse(IntakeRefusal::MessageTooLarge { apples: d.apples.len(), limit: limits.max_apples_per_message });
            return;
        }
        for a in &d.apples {
            if !a.position_platform_m.iter().all(|v| v.is_finite()) || !d.platform_x_m.is_finite() || !a.diameter_m.is_finite() {
                self.stats.malformed += 1;
                continue;
            }
            if self.apples.contains_key(&a.apple) || self.pending_ids.contains(&a.apple) {
                self.stats.duplicate_detections += 1;
                continue;
            }
            if self.pending.len() >= limits.max_pending {
                self.stats.apples_refused += 1;
                self.refuse(IntakeRefusal::PendingFull { limit: limits.max_pending });
                continue;
            }
            if self.pending.len() + self.apples.len() >= limits.max_book {
                self.stats.apples_refused += 1;
                self.refuse(IntakeRefusal::BookFull { limit: limits.max_book });
                continue;
            }
            self.pending_ids.insert(a.apple);
            let p = a.position_platform_m;
            let world_m = Vector3::new(p[0] + d.platform_x_m, p[1], p[2]);
            self.seen_to_x_m = self.seen_to_x_m.max(world_m.x);
            self.pending.push_back(PendingApple { id: a.apple, world_m, diameter_m: a.diameter_m, detected_s: now_s });
        }
    }

    /// Notes a refusal for the runner's log: the first of each kind only
    /// (every one is counted in the stats).
    fn refuse(&mut self, r: IntakeRefusal) {
        let told = &mut self.intake_told[r.index()];
        if !*told {
            *told = true;
            self.intake_notices.push(r);
        }
    }

    /// The refusals to log since the last call: the first of each kind
    /// (the stats count them all).
    pub fn take_intake_notices(&mut self) -> Vec<IntakeRefusal> {
        std::mem::take(&mut self.intake_notices)
    }

    /// Detected apples whose windows are not searched yet.
    #[must_use]
    pub fn pending_detections(&self) -> usize {
        self.pending.len()
    }

    /// Searches the windows of up to `max_apples` queued detections, oldest
    /// first, and enters them in the book; returns how many. The runner
    /// decides how much per turn (`tick` never searches windows, so a burst
    /// cannot hold up a heartbeat or a plan).
    pub fn take_in_detections(&mut self, max_apples: usize) -> usize {
        let mut n = 0;
        while n < max_apples {
            let Some(p) = self.pending.pop_front() else { break };
            self.pending_ids.remove(&p.id);
            self.enter(p);
            n += 1;
        }
        if n > 0 {
            self.dirty = true;
        }
        n
    }

    /// Enters one detected apple in the book with its windows.
    pub(super) fn enter(&mut self, p: PendingApple) {
        let PendingApple { id, world_m: world, diameter_m, detected_s } = p;
        let windows: Vec<Window> = windows_for_all(&self.params.arms, &world);
        let adopted_by = self.adopted.remove(&id).filter(|arm| self.arms.get(arm).is_some_and(|s| s.work.apple == Some(id)));
        let state = if let Some(arm) = adopted_by {
            AppleState::Assigned { arm }
        } else if windows.is_empty() {
            AppleState::Unreachable { reason: self.why_unreachable(&world) }
        } else {
            self.waiting.insert(id, world.x);
            AppleState::Unassigned
        };
        let history = AppleHistory {
            detected_s,
            assignments: u32::from(matches!(state, AppleState::Assigned { .. })),
            last_assigned_s: matches!(state, AppleState::Assigned { .. }).then_some(detected_s),
            finished_s: state.is_final().then_some(detected_s),
            cycle_s: None,
        };
        self.apples.insert(id, AppleRecord { id, world_m: world, diameter_m, state, windows, failures: 0, history });
    }

    /// The nearest arm's verdict when the apple is abeam of it.
    pub(super) fn why_unreachable(&self, world: &Vector3<f64>) -> String {
        let best = self
            .params
            .arms
            .iter()
            .map(|r| {
                let x = r.abeam_x_m(world);
                (r.arm, r.to_arm(world, x).norm(), r.check(world, x))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((arm, _, Err(e))) => format!("nearest arm {arm}: {e}"),
            Some((arm, _, Ok(()))) => format!("arm {arm} holds it only between path samples"),
            None => "no arms".to_owned(),
        }
    }
}
