//! The intake's bounds: what lies past them is refused, counted and told
//! once, and what came before them is kept.

use super::*;

fn many(first: u32, n: u32) -> Message {
    Message::Detections(samples::detections(0.0, 0.0, (first..first + n).map(|i| samples::detected(i, [0.2, 1.2, 0.5]))))
}

fn with_limits(limits: IntakeLimits) -> Coordinator {
    let mut c = coordinator(&[(0, 0.0)]);
    c.params.intake = limits;
    c
}

#[test]
fn a_detections_message_over_the_per_message_limit_is_refused_whole_and_told_once() {
    let mut c = with_limits(IntakeLimits { max_apples_per_message: 10, max_pending: 100, max_book: 100 });
    c.handle(0.0, &many(0, 10));
    assert_eq!(c.pending_detections(), 10, "a message at the limit is taken");
    c.handle(0.0, &many(100, 11));
    c.handle(0.0, &many(200, 12));
    assert_eq!(c.pending_detections(), 10, "nothing of a larger one");
    assert_eq!(c.stats().detections_refused, 2);
    assert_eq!(c.stats().apples_refused, 0);
    let told = c.take_intake_notices();
    assert_eq!(told, vec![IntakeRefusal::MessageTooLarge { apples: 11, limit: 10 }], "the first refusal is told, the second only counted");
    assert!(told[0].to_string().contains("coordinator.max_apples_per_message = 10"), "{}", told[0]);
    assert!(c.take_intake_notices().is_empty());
}

#[test]
fn apples_past_the_pending_limit_are_refused_one_by_one_and_the_first_ones_kept() {
    let mut c = with_limits(IntakeLimits { max_apples_per_message: 50, max_pending: 30, max_book: 1000 });
    c.handle(0.0, &many(0, 20));
    c.handle(0.0, &many(20, 20));
    assert_eq!(c.pending_detections(), 30);
    assert_eq!(c.stats().apples_refused, 10);
    // A refused apple is not remembered as seen: once there is room, it is taken.
    c.take_in_detections(30);
    c.handle(0.0, &many(30, 10));
    assert_eq!(c.pending_detections(), 10, "the refused apples come in when sent again");
    assert_eq!(c.stats().duplicate_detections, 0);
    let told = c.take_intake_notices();
    assert_eq!(told, vec![IntakeRefusal::PendingFull { limit: 30 }]);
    assert!(told[0].to_string().contains("coordinator.max_pending_detections"), "{}", told[0]);
}

#[test]
fn apples_past_the_book_limit_are_refused_whatever_their_state() {
    let mut c = with_limits(IntakeLimits { max_apples_per_message: 50, max_pending: 50, max_book: 25 });
    c.handle(0.0, &many(0, 20));
    c.take_in_detections(20);
    c.handle(0.0, &many(20, 10));
    assert_eq!(c.apples().count() + c.pending_detections(), 25);
    assert_eq!(c.stats().apples_refused, 5);
    assert_eq!(c.take_intake_notices(), vec![IntakeRefusal::BookFull { limit: 25 }]);
}

#[test]
fn the_default_limits_hold_the_largest_legitimate_burst_five_times() {
    let limits = IntakeLimits::default();
    // The 10,000-apple burst test and `bench replan` at 10,000 apples.
    assert!(limits.max_apples_per_message >= 5 * 10_000);
    assert!(limits.max_pending >= limits.max_apples_per_message);
    assert!(limits.max_book >= limits.max_pending);
    let bank = vinebank_config::BankConfig::embedded_default();
    assert_eq!(IntakeLimits::for_bank(&bank), limits, "the config's defaults and the library's agree");
}

#[test]
fn a_status_report_lists_a_bounded_number_of_apples_and_counts_every_one() {
    let extra = 5;
    let n = u32::try_from(crate::tuning::STATUS_APPLES_LISTED + extra).expect("small");
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &many(0, n));
    c.take_in_detections(usize::MAX);
    let s = c.status_report(0.0);
    assert_eq!(s.apples.len(), crate::tuning::STATUS_APPLES_LISTED);
    assert_eq!(s.apples_unlisted, extra);
    assert_eq!(s.apples_by_state.values().sum::<usize>(), n as usize, "the counts cover the unlisted too");
    assert!(s.apples.windows(2).all(|w| w[0].apple < w[1].apple), "the first by id");
}
