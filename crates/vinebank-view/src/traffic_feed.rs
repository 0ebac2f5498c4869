//! The deployment's feed: the bank's messages, the coordinator's status and
//! liveliness folded into the book (what `vinebank record` hears).

use crate::book::{EventLevel, ViewBook};
use vinebank_config::BankConfig;
use vinebank_msg::{ArmId, CoordinatorStatusReport, DecodeError, Message, status_from_json};

/// Folds traffic into a [`ViewBook`]. Passive: it never answers or publishes.
#[derive(Debug, Clone)]
pub struct TrafficFeed {
    book: ViewBook,
    messages: u64,
    malformed: u64,
    statuses: u64,
    finished: bool,
}

impl TrafficFeed {
    /// A feed for `bank`'s arms.
    #[must_use]
    pub fn new(bank: &BankConfig) -> Self {
        Self { book: ViewBook::new(bank.arms.iter().map(|a| ArmId(a.id))), messages: 0, malformed: 0, statuses: 0, finished: false }
    }

    /// The book.
    #[must_use]
    pub fn book(&self) -> &ViewBook {
        &self.book
    }

    /// The book, to draw from (drawing takes its events).
    pub fn book_mut(&mut self) -> &mut ViewBook {
        &mut self.book
    }

    /// One decoded message from the bank.
    pub fn message(&mut self, m: &Message) {
        self.messages += 1;
        match m {
            Message::ArmStatus(s) => self.book.arm_status(s),
            Message::PickReport(r) => self.book.pick_report(r),
            Message::Assignment(a) => self.book.assignment(a),
            Message::Cancel(c) => self.book.cancel(c),
            Message::Detections(d) => self.book.detections(d),
            Message::PlatformOdometry(o) => self.book.odometry(o.x_m),
            Message::EmergencyStop(e) => self.book.note(EventLevel::Warn, format!("emergency stop {} pressed: {}", e.id, e.reason)),
            // The arms check the signature; the view only says what was asked.
            Message::StopRelease(r) => {
                let lifts: Vec<String> = r.lifts.iter().map(ToString::to_string).collect();
                self.book.note(EventLevel::Info, format!("release of stop(s) {} sent by operator {:?}", lifts.join(", "), r.operator));
            }
            Message::Heartbeat(_) | Message::AppleTruth(_) | Message::PlatformCommand(_) | Message::TipSample(_) => {}
        }
    }

    /// A payload that did not decode (counted, dropped).
    pub fn malformed(&mut self) {
        self.malformed += 1;
    }

    /// The coordinator's JSON status (authoritative for its apples).
    pub fn coordinator_status(&mut self, json: &[u8]) -> Result<(), DecodeError> {
        let s: CoordinatorStatusReport = status_from_json(json).inspect_err(|_| self.malformed += 1)?;
        self.statuses += 1;
        self.finished = s.finished;
        self.book.coordinator_book(&s);
        Ok(())
    }

    /// An arm's liveliness token appeared or went.
    pub fn liveliness(&mut self, arm: ArmId, alive: bool) {
        self.book.arm_alive(arm, alive);
    }

    /// Messages folded in.
    #[must_use]
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Payloads and statuses that did not decode.
    #[must_use]
    pub fn malformed_count(&self) -> u64 {
        self.malformed
    }

    /// Coordinator statuses folded in.
    #[must_use]
    pub fn statuses(&self) -> u64 {
        self.statuses
    }

    /// Whether the last coordinator status said the harvest is over.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.finished
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::{AppleEntry, AppleId, AppleStateKind, DetectedApple, PickReport, PickResult, samples, status_to_json};

    #[test]
    fn traffic_and_the_coordinator_status_build_the_same_book() {
        let bank = BankConfig::embedded_default();
        let mut f = TrafficFeed::new(&bank);
        let seen = DetectedApple { diameter_m: 0.075, ..samples::detected(4, [0.2, 1.2, 1.4]) };
        f.message(&Message::Detections(samples::detections(0.0, 1.0, [seen])));
        f.message(&Message::Assignment(samples::assignment(1, 4, [1.2, 1.2, 1.4])));
        f.message(&Message::PickReport(PickReport { time_s: 3.0, cycle_s: 2.0, ..samples::pick_report(1, 4, PickResult::Picked) }));
        let m = f.book().apple(AppleId(4)).unwrap();
        assert_eq!((m.look, m.arm, m.diameter_m), (AppleStateKind::Picked, Some(ArmId(1)), 0.075));
        // The status knows an apple the traffic never showed (detected before we joined).
        let mut s = vinebank_coordinator::Coordinator::new(
            vinebank_coordinator::CoordinatorParams::for_bank(&bank),
            Box::new(vinebank_coordinator::GreedySoonest),
        )
        .status_report(5.0);
        s.apples.push(AppleEntry {
            apple: AppleId(9),
            state: AppleStateKind::Unreachable,
            arm: None,
            reason: Some("too far".into()),
            world_m: [3.0, 2.5, 1.0],
            diameter_m: Some(0.08),
        });
        s.replans = 3;
        s.replan_last_us = 42.0;
        f.coordinator_status(&status_to_json(&s)).unwrap();
        assert_eq!(f.book().apple(AppleId(9)).unwrap().look, AppleStateKind::Unreachable);
        assert_eq!(f.book().apple(AppleId(4)).unwrap().look, AppleStateKind::Picked, "an apple the status does not list keeps its state");
        assert_eq!(f.book_mut().take_replan_samples_us(), [42.0]);
        assert!(f.coordinator_status(b"{not json").is_err());
        assert_eq!((f.messages(), f.malformed_count(), f.statuses()), (3, 1, 1));
    }
}
