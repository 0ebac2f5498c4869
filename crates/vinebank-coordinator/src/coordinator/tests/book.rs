//! The book: states, assignment, outcomes, adoption, closing.

use super::*;

#[test]
fn queued_detections_wait_outside_the_book_and_are_never_lost_or_doubled() {
    let mut c = coordinator(&[(0, 0.0)]);
    let apples = (1..=5).map(|i| samples::detected(i, [0.0, 1.3, 1.6]));
    c.handle(0.0, &Message::Detections(samples::detections(0.0, 0.0, apples)));
    c.handle(0.0, &Message::Detections(samples::detections(0.0, 0.0, [samples::detected(3, [0.0, 1.3, 1.6])])));
    assert_eq!((c.pending_detections(), c.apples().count()), (5, 0), "queued, not in the book yet");
    assert_eq!(c.stats().duplicate_detections, 1, "a queued apple detected again is a duplicate");
    c.tick(0.01);
    assert_eq!(c.pending_detections(), 5, "a tick searches no windows");
    assert!(assignments(&mut c).is_empty());
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, f64::INFINITY)));
    assert!(!c.harvest_finished(0.02), "not finished while detections wait");
    assert_eq!(c.take_in_detections(2), 2);
    assert_eq!((c.pending_detections(), c.apples().count()), (3, 2));
    c.check_invariants().expect("invariants while half taken in");
    c.tick(0.03);
    assert_eq!(assignments(&mut c).len(), 1, "taken-in apples are planned");
    c.close(0.04);
    assert_eq!((c.pending_detections(), c.apples().count()), (0, 5), "closing takes every queued apple in");
    assert!(c.apples().all(|a| a.state.is_final()));
    c.check_invariants().expect("invariants after close");
}

#[test]
fn a_reachable_apple_goes_to_one_free_arm_and_a_pick_is_final() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let a = assignments(&mut c);
    assert_eq!(a.len(), 1);
    assert_eq!((a[0].arm, a[0].apple), (ArmId(0), AppleId(1)));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(0) });
    c.handle(1.0, &report(0, 1, PickResult::Picked));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
    c.check_invariants().unwrap();
}

#[test]
fn an_apple_out_of_every_cone_is_unreachable_with_a_reason() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 3.5, 1.5]);
    match &c.apple(AppleId(1)).unwrap().state {
        AppleState::Unreachable { reason } => assert!(reason.contains("too far"), "{reason}"),
        other => panic!("{other:?}"),
    }
    c.tick(0.01);
    assert!(assignments(&mut c).is_empty());
}

#[test]
fn two_apples_two_arms_never_one_apple_twice() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let a = assignments(&mut c);
    assert_eq!(a.len(), 1, "one apple goes to one arm: {a:?}");
    c.check_invariants().unwrap();
    detect(&mut c, 2, [0.1, 1.3, 1.75]);
    c.tick(0.02);
    let b = assignments(&mut c);
    assert_eq!(b.len(), 1);
    assert_ne!(a[0].arm, b[0].arm);
    assert_ne!(a[0].apple, b[0].apple);
    c.check_invariants().unwrap();
    // Each assignment is numbered one more than the last, within the epoch:
    // an agent takes each (epoch, seq) once.
    assert_eq!((a[0].epoch, a[0].seq, b[0].epoch, b[0].seq), (7, 1, 7, 2));
}

#[test]
fn failures_re_plan_until_the_limit_then_fail() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    assert_eq!(assignments(&mut c).len(), 1);
    c.handle(1.0, &report(0, 1, PickResult::Failed("timeout".into())));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Unassigned);
    c.tick(1.1);
    assert_eq!(assignments(&mut c).len(), 1, "re-planned");
    c.handle(2.0, &report(0, 1, PickResult::Failed("timeout".into())));
    assert!(matches!(c.apple(AppleId(1)).unwrap().state, AppleState::Failed { .. }));
}

#[test]
fn a_miss_is_final_and_the_arm_moves_on() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    detect(&mut c, 2, [0.1, 1.3, 1.75]);
    c.tick(0.01);
    let a = assignments(&mut c);
    c.handle(1.0, &report(0, a[0].apple.0, PickResult::Missed("grasp failed".into())));
    c.tick(1.1);
    let b = assignments(&mut c);
    assert_eq!(b.len(), 1);
    assert_ne!(b[0].apple, a[0].apple);
    assert!(matches!(c.apple(a[0].apple).unwrap().state, AppleState::Missed { .. }));
}

#[test]
fn closing_leaves_every_apple_final() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    detect(&mut c, 2, [0.1, 1.3, 1.75]);
    c.tick(0.01);
    c.close(5.0);
    assert!(c.apples().all(|a| a.state.is_final()));
    c.check_invariants().unwrap();
}

#[test]
fn nonsense_odometry_and_duplicate_detections_are_counted() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, f64::NAN, 0.0)));
    assert_eq!(c.stats().malformed, 1);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    assert_eq!(c.stats().duplicate_detections, 1);
    assert_eq!(c.apples().count(), 1);
}

#[test]
fn a_restarted_coordinator_adopts_picks_in_flight_and_never_doubles_them() {
    let mut c = coordinator(&[(0, 0.0), (1, 0.1)]);
    // Arm 0 is on apple 5 (given by the coordinator before the restart).
    c.handle(0.1, &working_on(0, Some(5)));
    // Then vision sees apple 5 (and 6) again.
    detect(&mut c, 5, [0.0, 1.3, 1.6]);
    detect(&mut c, 6, [0.05, 1.3, 1.7]);
    c.tick(0.2);
    let a = assignments(&mut c);
    assert!(a.iter().all(|a| a.apple != AppleId(5)), "apple 5 must not go to a second arm: {a:?}");
    assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Assigned { arm: ArmId(0) });
    c.check_invariants().unwrap();
    c.handle(5.0, &report(0, 5, PickResult::Picked));
    assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
    assert_eq!(c.stats().adopted, 1);
    // A late status naming a final apple changes nothing.
    c.handle(5.1, &working_on(0, Some(5)));
    assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Picked { arm: ArmId(0) });
    c.check_invariants().unwrap();
}

#[test]
fn an_arm_working_on_an_apple_given_to_another_is_cancelled() {
    let mut c2 = coordinator(&[(0, 0.0), (1, 0.1)]);
    detect(&mut c2, 1, [0.0, 1.3, 1.6]);
    c2.tick(0.01);
    let given = assignments(&mut c2);
    let holder = given[0].arm;
    let other = if holder == ArmId(0) { 1 } else { 0 };
    c2.handle(0.5, &working_on(other, Some(1)));
    let cancels: Vec<Message> = c2.drain_outbox().filter(|m| matches!(m, Message::Cancel(_))).collect();
    assert_eq!(cancels, vec![Message::Cancel(Cancel { arm: ArmId(other), apple: AppleId(1), epoch: 7 })]);
    c2.check_invariants().unwrap();
}

#[test]
fn the_harvest_is_finished_only_when_parked_and_idle() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    assert!(!c.harvest_finished(0.0), "the platform still has a stop to finish");
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, f64::INFINITY)));
    assert!(!c.harvest_finished(0.0), "an apple in reach of a free arm waits");
    c.tick(0.01);
    let a = assignments(&mut c);
    assert!(!c.harvest_finished(0.02), "an arm is on an apple");
    c.handle(5.0, &report(0, a[0].apple.0, PickResult::Picked));
    assert!(c.harvest_finished(5.0));
    let r = c.status_report(5.0);
    assert!(r.finished);
    assert_eq!(r.count(AppleStateKind::Picked), 1);
    assert_eq!(r.apples_by_state[&AppleStateKind::Unassigned], 0, "every state listed");
    assert_eq!(r.apples.len(), 1);
}

#[test]
fn a_parked_harvest_does_not_wait_for_an_apple_whose_only_pair_the_workspace_test_refused_there() {
    // (Seen in the grid: a 16-arm bank parked at the row's end with 27
    // apples in windows, every pair refused by the exact workspace test,
    // waited for them for ever.)
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, f64::INFINITY)));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    assert!(!c.harvest_finished(0.0), "an apple in reach of a free arm waits");
    // Refused here, and the platform will not move again.
    c.not_holdable.insert((ArmId(0), AppleId(1)));
    c.not_holdable_at_x_m = 0.0;
    c.tick(0.01);
    assert!(assignments(&mut c).is_empty(), "the tick does not start it");
    assert!(c.harvest_finished(0.02));
}
