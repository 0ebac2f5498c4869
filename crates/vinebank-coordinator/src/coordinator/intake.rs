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

impl Coordinator {
    /// Queues new detections; their windows are searched by
    /// [`Coordinator::take_in_detections`], a bounded number per tick.
    pub(super) fn detections(&mut self, now_s: f64, d: &Detections) {
        for a in &d.apples {
            if !a.position_platform_m.iter().all(|v| v.is_finite()) || !d.platform_x_m.is_finite() || !a.diameter_m.is_finite() {
                self.stats.malformed += 1;
                continue;
            }
            if self.apples.contains_key(&a.apple) || !self.pending_ids.insert(a.apple) {
                self.stats.duplicate_detections += 1;
                continue;
            }
            let p = a.position_platform_m;
            let world_m = Vector3::new(p[0] + d.platform_x_m, p[1], p[2]);
            self.seen_to_x_m = self.seen_to_x_m.max(world_m.x);
            self.pending.push_back(PendingApple { id: a.apple, world_m, diameter_m: a.diameter_m, detected_s: now_s });
        }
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
