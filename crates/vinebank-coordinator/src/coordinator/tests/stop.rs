//! The emergency-stop latch: learnt, held, and no work under it.

use super::*;

#[test]
fn under_an_emergency_stop_no_work_is_given_out_and_the_harvest_is_not_finished() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &press(10));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.1);
    let out: Vec<Message> = c.drain_outbox().collect();
    assert!(!out.iter().any(|m| matches!(m, Message::Assignment(_))), "{out:?}");
    let beat = out.iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h.clone()) } else { None }).expect("a heartbeat");
    assert_eq!(beat.stop, Some(in_force(&[10])), "the latch goes out with every heartbeat");
    assert_eq!((beat.epoch, beat.starts), (7, 1));
    c.handle(0.1, &Message::PlatformOdometry(samples::odometry(0.1, 0.0, f64::INFINITY)));
    assert!(!c.harvest_finished(0.2), "stopped is not finished");
    // An arm that missed the release and still reports the old stop does not re-engage it.
    c.handle(0.3, &release(&[10], 1));
    c.handle(0.3, &arm_beat(0, 0.3, Some(in_force(&[10]))));
    c.tick(0.4);
    let a = assignments(&mut c);
    assert_eq!(a.len(), 1, "work again after the release");
    let passed_on = StopLatch { in_force: vec![], releases: vec![samples::release(&[10], 1)] };
    assert_eq!((a[0].epoch, a[0].stop.clone()), (7, passed_on), "assignments carry epoch and latch, the release as signed");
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
    c.handle(0.2, &arm_beat(0, 0.2, Some(in_force(&[5]))));
    c.tick(0.3);
    assert!(assignments(&mut c).is_empty(), "still learning: arm 1 not heard");
    // Arm 1 was restarted after the stop and knows nothing: the bank is still stopped.
    c.handle(0.6, &arm_beat(1, 0.6, None));
    c.tick(0.6);
    assert_eq!(c.stop_latch(), Some(in_force(&[5])));
    assert!(assignments(&mut c).is_empty(), "no work under the stop it learnt");
    c.handle(0.7, &release(&[5], 1));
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
fn an_arms_heartbeat_never_lifts_the_banks_stop_and_a_forged_release_in_it_is_counted() {
    // The attack: any credential that may publish an arm's heartbeat (the
    // agent, or a gateway on its behalf) says "no stop", or carries a
    // forged release; the coordinator used to merge it and hand it to every arm.
    let mut c = coordinator(&[(0, 0.0), (1, 1.1)]);
    c.handle(1.0, &press(1));
    c.handle(1.1, &arm_beat(0, 1.1, Some(StopLatch::NEVER)));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(1.2);
    assert!(assignments(&mut c).is_empty(), "work under the stop");
    assert_eq!(c.stop_latch().map(|l| l.engaged()), Some(true));
    assert_eq!(c.stats().stop_commands_ignored, 0, "the arm's state, not a command");
    let mut forged = samples::release(&[1], 2);
    forged.lifts.clear();
    c.handle(1.2, &arm_beat(0, 1.2, Some(StopLatch { in_force: vec![], releases: vec![forged.clone()] })));
    c.handle(1.3, &Message::StopRelease(forged));
    assert_eq!(c.stop_latch().map(|l| l.engaged()), Some(true));
    assert_eq!(c.stats().stop_commands_ignored, 2, "relayed and direct, each counted");
    // The operator's release lifts it; a stop relayed by an arm engages again.
    c.handle(1.4, &release(&[1], 3));
    assert_eq!(c.stop_latch().map(|l| l.engaged()), Some(false));
    c.handle(1.5, &arm_beat(1, 1.5, Some(in_force(&[1]))));
    assert_eq!(c.stop_latch().map(|l| l.engaged()), Some(false), "an arm that missed the release does not re-engage its stop");
    c.handle(1.5, &arm_beat(1, 1.5, Some(in_force(&[2]))));
    assert_eq!(c.stop_latch().map(|l| l.engaged()), Some(true), "a new press relayed by an arm engages");
}

#[test]
fn under_a_stop_the_platform_is_never_ordered_to_leave_not_even_an_order_given_before() {
    let leaves = |c: &mut Coordinator| {
        c.drain_outbox()
            .filter(|m| matches!(m, Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Leave { .. }, .. })))
            .count()
    };
    // The platform did not leave when told (a lost order): the standing
    // order is repeated, unless a stop was pressed meanwhile.
    let repeated = |stopped: bool| {
        let mut c = coordinator(&[(0, 0.0)]);
        c.policy = Box::new(crate::policy::LookAhead);
        c.tick(0.01);
        assert_eq!(leaves(&mut c), 1, "nothing to pick here: leave");
        if stopped {
            c.handle(0.05, &press(1));
        }
        let (mut t, mut n) = (0.0, 0);
        while t < 2.0 {
            t += 0.25;
            c.handle(t, &Message::PlatformOdometry(samples::odometry(t, 0.0, 50.0)));
            c.tick(t);
            n += leaves(&mut c);
        }
        n
    };
    assert!(repeated(false) > 0, "without a stop the standing order is repeated");
    assert_eq!(repeated(true), 0, "a leave order went out under the stop");
}
