//! The emergency-stop latch as the coordinator knows it: learnt from stop
//! messages and the arms' heartbeats (which may only engage it); until it
//! is known, no work is given out.

use super::Coordinator;
use vinebank_msg::StopLatch;

impl Coordinator {
    /// The emergency-stop latch the coordinator knows: `None` while it is
    /// still learning it from the arms' heartbeats.
    #[must_use]
    pub fn stop_latch(&self) -> Option<StopLatch> {
        self.stop_known.then(|| self.stop_heard.unwrap_or(StopLatch::NEVER))
    }

    /// Whether a stop is in force, or not known yet: no work is given out.
    pub(super) fn stop_holds(&self) -> bool {
        self.stop_latch().is_none_or(|l| l.engaged)
    }

    /// Takes a stop command heard on the stop's own keys (`relayed` false)
    /// or a latch an arm's heartbeat passes on (`relayed` true: it may only
    /// engage; `StopLatch::take_relayed`). A command refused is counted.
    pub(super) fn learn_stop(&mut self, now_s: f64, heard: StopLatch, relayed: bool) {
        let was = self.stop_holds();
        match vinebank_msg::learn_stop(self.stop_heard, heard, now_s, relayed) {
            Ok(l) => self.stop_heard = Some(l),
            Err(_) => self.stats.stop_commands_ignored += 1,
        }
        if was != self.stop_holds() {
            self.dirty = true;
        }
    }
}
