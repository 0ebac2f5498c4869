//! The emergency stop as the coordinator knows it: learnt from presses,
//! the operators' releases and the arms' heartbeats (which can only engage
//! it, and carry the operators' releases as signed; `vinebank_msg::stop`);
//! until it is known, no work is given out.

use super::Coordinator;
use vinebank_msg::{StopHeard, StopLatch};

impl Coordinator {
    /// The emergency-stop latch the coordinator passes on: `None` while it
    /// is still learning it from the arms' heartbeats.
    #[must_use]
    pub fn stop_latch(&self) -> Option<StopLatch> {
        self.stop_known.then(|| self.stop_heard.latch().clone())
    }

    /// Whether a stop is in force, or not known yet: no work is given out,
    /// and the platform is ordered to stay.
    pub(super) fn stop_holds(&self) -> bool {
        !self.stop_known || self.stop_heard.engaged()
    }

    /// Takes a stop command; one refused is counted (a repeat is not).
    pub(super) fn learn_stop(&mut self, heard: StopHeard<'_>) {
        let was = self.stop_holds();
        let (_, refused) = self.stop_heard.hear(heard, &self.params.operators);
        if refused.is_some_and(|w| !w.is_repeat()) {
            self.stats.stop_commands_ignored += 1;
        }
        if was != self.stop_holds() {
            self.dirty = true;
        }
    }
}
