//! Each arm as the coordinator hears it: its state, liveliness and
//! heartbeats (epoch, start count, clock offset), silence, and what becomes
//! of its apple when it goes away or restarts.

use super::{AppleState, Coordinator};
use crate::tuning::{LOST_ASSIGNMENT_S, MAX_ARM_EVENTS, OFFSET_SAMPLES};
use vinebank_msg::{ArmEvent, ArmId, ArmPhase, Cancel, Message};

impl Coordinator {
    /// An arm's state: the phase it is in, the apple it is on or holds.
    pub(super) fn arm_state(&mut self, now_s: f64, status: &vinebank_msg::ArmStatus) {
        self.heard(now_s, status.arm);
        self.check_assignment_held(now_s, status);
        if let Some(slot) = self.arms.get_mut(&status.arm) {
            // A pick that now holds its fruit no longer keeps the
            // platform at its stop: decide again.
            // (The apple is matched: a status from the arm's last
            // pick must not release the platform from its next.)
            let holding = status.apple.filter(|_| matches!(status.phase, ArmPhase::Detach | ArmPhase::Release));
            if holding.is_some() && holding != slot.work.holding && holding == slot.work.apple {
                self.dirty = true;
            }
            slot.work.holding = holding;
            slot.work.phase = status.phase;
            let tip = slot.reach.mount.to_platform(&nalgebra::Vector3::from(status.tip_arm_m));
            if tip.iter().all(|v| v.is_finite()) {
                slot.work.last_tip_m = Some(tip);
            }
            if slot.work.reported_apple.is_some() && status.apple.is_none() {
                self.dirty = true; // done with a pick the book did not give it: free again
            }
            slot.work.reported_apple = status.apple;
            // A dead arm's late state must not take an apple back.
            if let Some(apple) = status.apple
                && slot.work.apple.is_none()
                && slot.link.alive
            {
                self.adopt(now_s, status.arm, apple);
            }
        }
    }

    /// An arm was heard: it is not silent, and a reclaim pending because it
    /// went silent or gone is called off (it still has its pick).
    pub(super) fn heard(&mut self, now_s: f64, arm: ArmId) {
        if let Some(slot) = self.arms.get_mut(&arm) {
            slot.link.last_heard_s = Some(now_s);
            if slot.link.silent_since_s.take().is_some() {
                self.dirty = true;
            }
            if slot.link.alive {
                slot.work.reclaim_at_s = None;
            }
        }
    }

    /// An arm whose state says idle with no apple, for [`LOST_ASSIGNMENT_S`](crate::tuning::LOST_ASSIGNMENT_S),
    /// while the book has one assigned to it never got that assignment (or
    /// restarted): the apple goes back to the others.
    pub(super) fn check_assignment_held(&mut self, now_s: f64, status: &vinebank_msg::ArmStatus) {
        let Some(slot) = self.arms.get_mut(&status.arm) else { return };
        let Some(apple) = slot.work.apple.filter(|_| status.apple.is_none() && status.phase == ArmPhase::Idle) else {
            slot.work.idle_without_apple_since_s = None;
            return;
        };
        let since = *slot.work.idle_without_apple_since_s.get_or_insert(now_s);
        if now_s - since >= LOST_ASSIGNMENT_S {
            slot.work.idle_without_apple_since_s = None;
            self.stats.lost_assignments += 1;
            self.give_back(now_s, status.arm, apple);
        }
    }

    /// Silent arms get no work; a gone or silent arm's apple goes to the
    /// others once its watchdog time since it was last heard has passed, or
    /// fails if its gripper held it off the tree (no other arm can pick it).
    pub(super) fn watch_arms(&mut self, now_s: f64) {
        let (silence_s, watchdog_s) = (self.params.arm_silence_s, self.params.arm_watchdog_s);
        let mut due = Vec::new();
        for slot in self.arms.values_mut() {
            let quiet = slot.link.last_heard_s.is_some_and(|t| now_s - t > silence_s);
            if quiet && slot.link.alive && slot.link.silent_since_s.is_none() {
                slot.link.silent_since_s = Some(now_s);
                self.dirty = true;
            }
            if (quiet || !slot.link.alive) && slot.work.apple.is_some() && slot.work.reclaim_at_s.is_none() {
                slot.work.reclaim_at_s = Some(slot.link.last_heard_s.unwrap_or(now_s) + watchdog_s);
            }
            if let (Some(at), Some(apple)) = (slot.work.reclaim_at_s, slot.work.apple)
                && now_s >= at
            {
                due.push((slot.reach.arm, apple, slot.work.holding == Some(apple)));
            }
        }
        for (arm, apple, held) in due {
            self.stats.reclaimed += 1;
            if held {
                if let Some(slot) = self.arms.get_mut(&arm) {
                    slot.work.apple = None;
                    slot.work.reclaim_at_s = None;
                    slot.work.lost_holding = Some(apple);
                    slot.stop_busy(now_s);
                }
                if let Some(rec) = self.apples.get_mut(&apple) {
                    rec.state = AppleState::Failed { reason: format!("arm {arm} was lost holding it off the tree") };
                    rec.history.finished_s = Some(now_s);
                }
                self.adopted.remove(&apple);
                self.dirty = true;
            } else {
                // An arm that still hears the coordinator but is not heard
                // (a one-way loss) has no watchdog reason to stop: tell it.
                // One that hears nothing has tripped its watchdog by now.
                self.outbox.push(Message::Cancel(Cancel { arm, apple, epoch: self.params.epoch_us }));
                self.give_back(now_s, arm, apple);
            }
        }
    }

    /// An arm's heartbeat: its start count, its clock offset, the stop latch it knows.
    pub(super) fn arm_heartbeat(&mut self, now_s: f64, arm: ArmId, h: &vinebank_msg::Heartbeat) {
        let limit_s = self.params.max_clock_offset_s;
        let restarted = self.arms.get(&arm).and_then(|s| s.link.epoch).is_some_and(|e| e != h.epoch);
        if restarted && let Some(apple) = self.arms.get(&arm).and_then(|s| s.work.apple) {
            // A new process of that arm: whatever the old one was doing is gone.
            self.give_back(now_s, arm, apple);
        }
        let Some(slot) = self.arms.get_mut(&arm) else {
            self.stats.malformed += 1;
            return;
        };
        slot.link.epoch = Some(h.epoch);
        slot.link.starts = h.starts;
        if h.time_s.is_finite() {
            if slot.link.offset_samples_s.len() >= OFFSET_SAMPLES {
                slot.link.offset_samples_s.pop_front();
            }
            slot.link.offset_samples_s.push_back(now_s - h.time_s);
        }
        let excluded = match slot.clock_offset_s() {
            Some(off) if off.abs() > limit_s => Some(format!(
                "clock offset {:+.0} ms from the coordinator's exceeds the {:.0} ms limit (reach windows depend on shared time): fix the host's clock sync",
                off * 1e3,
                limit_s * 1e3
            )),
            _ => None,
        };
        if excluded != slot.link.excluded {
            slot.link.excluded = excluded;
            self.dirty = true;
        }
        if let Some(l) = &h.stop {
            self.learn_stop(vinebank_msg::StopHeard::Relayed(l));
        }
        // Known once every arm was heard: each told the latch it knows, or
        // that it knows none (restarted, it holds; waiting longer for it
        // would teach nothing more).
        if !self.stop_known && self.arms.values().all(|s| s.link.starts > 0) {
            self.stop_known = true;
            self.dirty = true;
        }
    }

    /// An arm's liveliness changed.
    pub fn arm_alive(&mut self, now_s: f64, arm: ArmId, alive: bool) {
        let Some(slot) = self.arms.get_mut(&arm) else { return };
        if slot.link.alive != alive {
            if self.arm_events.len() >= MAX_ARM_EVENTS {
                self.arm_events.remove(0);
            }
            self.arm_events.push(ArmEvent { arm, alive, time_s: now_s });
        }
        slot.link.alive = alive;
        // A gone arm keeps its apple until its watchdog time since it was
        // last heard (`watch_arms`): a cut link looks the same as a dead
        // process, and a cut-off agent goes on with its pick until its
        // watchdog aborts it.
        if !alive && slot.work.apple.is_some() && slot.work.reclaim_at_s.is_none() {
            slot.work.reclaim_at_s = Some(slot.link.last_heard_s.unwrap_or(now_s) + self.params.arm_watchdog_s);
        }
        self.dirty = true;
    }
}
