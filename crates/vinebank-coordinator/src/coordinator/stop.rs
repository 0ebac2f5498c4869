//! The emergency-stop latch as the coordinator knows it: learnt from stop
//! messages and the arms' heartbeats; until it is known, no work is given out.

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

    pub(super) fn learn_stop(&mut self, heard: StopLatch) {
        let was = self.stop_holds();
        self.stop_heard = Some(self.stop_heard.map_or(heard, |l| l.merge(heard)));
        if was != self.stop_holds() {
            self.dirty = true;
        }
    }
}
