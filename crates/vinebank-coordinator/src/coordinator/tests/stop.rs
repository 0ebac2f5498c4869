//! The emergency-stop latch: learnt, held, and no work under it.

use super::*;

#[test]
fn under_an_emergency_stop_no_work_is_given_out_and_the_harvest_is_not_finished() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &stop_message(true, -10.0));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.1);
    let out: Vec<Message> = c.drain_outbox().collect();
    assert!(!out.iter().any(|m| matches!(m, Message::Assignment(_))), "{out:?}");
    let beat = out.iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h.clone()) } else { None }).expect("a heartbeat");
    assert_eq!(beat.stop, Some(StopLatch { engaged: true, issued_s: -10.0 }), "the latch goes out with every heartbeat");
    assert_eq!((beat.epoch, beat.starts), (7, 1));
    c.handle(0.1, &Message::PlatformOdometry(samples::odometry(0.1, 0.0, f64::INFINITY)));
    assert!(!c.harvest_finished(0.2), "stopped is not finished");
    // An arm that missed the release and still reports the old stop does not re-engage it.
    c.handle(0.3, &stop_message(false, 0.3));
    c.handle(0.3, &arm_beat(0, 0.3, Some(StopLatch { engaged: true, issued_s: -10.0 })));
    c.tick(0.4);
    let a = assignments(&mut c);
    assert_eq!(a.len(), 1, "work again after the release");
    assert_eq!((a[0].epoch, a[0].stop), (7, StopLatch { engaged: false, issued_s: 0.3 }), "assignments carry epoch and latch");
}

#[test]
fn a_new_coordinator_learns_a_stop_in_force_from_the_arms_before_it_gives_out_work() {
    let params = CoordinatorParams { stop_learn_s: 1.25, ..coordinator(&[(0, 0.0), (1, 1.1)]).params.clone() };
    let mut c = Coordinator::new(params, Box::new(GreedySoonest));
    c.arm_alive(0.0, ArmId(0), true);
    c.arm_alive(0.0, ArmId(1), true);
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, 60.0)));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.0);
    assert_eq!(beats(&mut c)[0].stop, None, "it does not claim to know the latch before it heard the arms");
    assert_eq!(c.status_report(0.0).stop, None);
    // Arm 0 (started before the coordinator) knows the stop that is in force.
    c.handle(0.2, &arm_beat(0, 0.2, Some(StopLatch { engaged: true, issued_s: -5.0 })));
    c.tick(0.3);
    assert!(assignments(&mut c).is_empty(), "still learning: arm 1 not heard");
    // Arm 1 was restarted after the stop and knows nothing: the bank is still stopped.
    c.handle(0.6, &arm_beat(1, 0.6, None));
    c.tick(0.6);
    assert_eq!(c.stop_latch(), Some(StopLatch { engaged: true, issued_s: -5.0 }));
    assert!(assignments(&mut c).is_empty(), "no work under the stop it learnt");
    c.handle(0.7, &stop_message(false, 0.7));
    c.tick(0.7);
    assert_eq!(assignments(&mut c).len(), 1);
}

#[test]
fn without_the_arms_the_latch_is_taken_as_never_stopped_once_the_learning_time_passed() {
    let params = CoordinatorParams { stop_learn_s: 1.25, ..coordinator(&[(0, 0.0)]).params.clone() };
    let mut c = Coordinator::new(params, Box::new(GreedySoonest));
    c.tick(0.0);
    c.tick(1.0);
    assert_eq!(c.stop_latch(), None);
    c.tick(1.3);
    assert_eq!(c.stop_latch(), Some(StopLatch::NEVER));
}

#[test]
fn a_release_in_an_arms_heartbeat_does_not_lift_the_banks_stop() {
    // The attack: any credential that may publish an arm's heartbeat (the
    // agent, or a gateway on its behalf) puts a release in its latch; the
    // coordinator used to merge it and hand it to every arm.
    let mut c = coordinator(&[(0, 0.0), (1, 1.1)]);
    c.handle(1.0, &stop_message(true, 1.0));
    c.handle(1.1, &arm_beat(0, 1.1, Some(StopLatch { engaged: false, issued_s: 1.05 })));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(1.2);
    assert!(assignments(&mut c).is_empty(), "work under the stop");
    assert_eq!(c.stop_latch().map(|l| l.engaged), Some(true));
    assert_eq!(c.stats().stop_commands_ignored, 0, "the arm's state, not a command");
    // Nor a release dated ahead of the coordinator's clock on the release key.
    c.handle(1.3, &stop_message(false, 1.3 + 3.0e8));
    assert_eq!(c.stop_latch().map(|l| l.engaged), Some(true));
    assert_eq!(c.stats().stop_commands_ignored, 1);
    // A stop relayed by an arm still engages the bank.
    c.handle(1.4, &stop_message(false, 1.4));
    assert_eq!(c.stop_latch().map(|l| l.engaged), Some(false));
    c.handle(1.5, &arm_beat(1, 1.5, Some(StopLatch { engaged: true, issued_s: 1.45 })));
    assert_eq!(c.stop_latch().map(|l| l.engaged), Some(true));
}
