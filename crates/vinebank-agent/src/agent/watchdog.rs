//! The coordinator watchdog: the coordinator's word (its heartbeats and
//! assignments) keeps it quiet; without it for `coordinator_watchdog_s` the
//! agent aborts a pick that holds no fruit, lets one that holds its fruit
//! finish, and takes no new work until the coordinator is heard again.

use super::Agent;
use vinebank_control::PickPhase;
use vinebank_msg::Heartbeat;

/// What the agent knows of its coordinator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct CoordinatorWatch {
    /// The newest coordinator epoch heard: older assignments are refused.
    pub(super) coordinator_epoch: u64,
    /// The last assignment taken, (epoch, seq): one not after it is a
    /// replay or a late copy, and starts nothing.
    pub(super) last_assignment: Option<(u64, u64)>,
    /// When the coordinator was last heard (heartbeat or assignment), s.
    pub(super) last_heard_s: Option<f64>,
    /// Whether the watchdog holds the arm.
    pub(super) tripped: bool,
    /// How many times the watchdog has tripped since the start.
    pub(super) trips: u32,
}

impl Agent {
    /// Whether the coordinator watchdog holds the arm.
    #[must_use]
    pub fn watchdog_tripped(&self) -> bool {
        self.watch.tripped
    }

    /// The watchdog: trips once the coordinator's heartbeats stop.
    pub(super) fn watch_coordinator(&mut self, now_s: f64) {
        let Some(last) = self.watch.last_heard_s else { return };
        if self.watch.tripped || now_s - last <= self.params.coordinator_watchdog_s {
            return;
        }
        self.watch.tripped = true;
        self.watch.trips += 1;
        // Holding an apple (detach, release): finish into the catcher. Before
        // that: abort, which retracts.
        if matches!(self.sequencer.phase(), PickPhase::Aim | PickPhase::Extend | PickPhase::Grasp) {
            self.sequencer.abort(now_s);
        }
    }

    /// The coordinator's heartbeat: a newer or the same epoch is the
    /// coordinator heard (and the stop latch it knows); an older one is a
    /// late heartbeat of a dead process.
    pub(super) fn coordinator_heartbeat(&mut self, now_s: f64, h: &Heartbeat) {
        if epoch_from_the_future(h.epoch, now_s) {
            // Refused (it would make the real coordinator look old); a stop
            // it carries still counts (a latch passed on can only engage).
            self.counts.refused_heartbeats += 1;
            if let Some(l) = &h.stop {
                self.learn_stop(now_s, vinebank_msg::StopHeard::Relayed(l));
            }
            return;
        }
        if h.epoch < self.watch.coordinator_epoch {
            return;
        }
        self.watch.coordinator_epoch = h.epoch;
        // Knowing no assignment number of this epoch (a restarted agent, or
        // a new coordinator), the heartbeat's count is the floor: an
        // assignment sent before it, replayed, starts nothing. (One in
        // flight that arrives after the heartbeat is refused too, silently:
        // the coordinator sees the arm idle without it and sends it again.)
        if self.watch.last_assignment.is_none_or(|(epoch, _)| epoch < h.epoch) {
            self.watch.last_assignment = Some((h.epoch, h.assignments_sent));
        }
        self.heard_coordinator(now_s);
        if let Some(l) = &h.stop {
            self.learn_stop(now_s, vinebank_msg::StopHeard::Relayed(l));
        }
    }

    /// The coordinator was heard at `now_s`: the watchdog is quiet again.
    pub(super) fn heard_coordinator(&mut self, now_s: f64) {
        self.watch.last_heard_s = Some(now_s);
        self.watch.tripped = false;
    }
}

/// Whether a coordinator epoch (its start, us since the Unix epoch) lies
/// further ahead of `now_s` (the agent's clock, s since the Unix epoch)
/// than [`EPOCH_AHEAD_TOLERANCE_S`](crate::tuning::EPOCH_AHEAD_TOLERANCE_S).
pub(super) fn epoch_from_the_future(epoch_us: u64, now_s: f64) -> bool {
    epoch_us as f64 * 1e-6 > now_s + crate::tuning::EPOCH_AHEAD_TOLERANCE_S
}
