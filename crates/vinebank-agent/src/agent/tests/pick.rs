//! The pick: assignments taken and refused, cancels, reports, stalls, limits.

use super::*;

#[test]
fn an_assignment_ends_in_one_report_and_state_flows_at_its_rate() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    let msgs = run_heard(&mut agent, &mut d, &mut t, 20.0);
    let r = reports(&msgs);
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(r[0].result, PickResult::Picked, "{r:?}");
    assert_eq!(r[0].apple, AppleId(7));
    assert!(r[0].grasp_at_arm_m.is_some());
    let states = msgs.iter().filter(|m| matches!(m, Message::ArmStatus(_))).count();
    assert!((990..=1010).contains(&states), "{states} states in 20 s at 50 Hz");
    assert!(msgs.iter().any(|m| matches!(m, Message::Heartbeat(h) if h.arm == Some(ARM))));
    assert_eq!(agent.picks(), 1);
    assert_eq!(agent.phase(), PickPhase::Idle);
}

#[test]
fn over_a_belt_the_pick_is_reported_where_the_fruit_is_let_go_and_the_next_is_taken_from_there() {
    let (mut agent, mut d) = setup_with_belt();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    let mut first = None;
    for _ in 0..400 {
        let r = reports(&run_heard(&mut agent, &mut d, &mut t, 0.05));
        if let Some(r) = r.into_iter().next() {
            first = Some(r);
            break;
        }
    }
    let first = first.expect("a report within 20 s");
    assert_eq!(first.result, PickResult::Picked, "{first:?}");
    let fell_from = agent.params().mount.to_platform(&d.0.fruit().expect("the fruit").position_m);
    let drop = agent.params().catch.expect("a belt").catcher.drop_at_m(&fell_from);
    assert!(drop.is_some_and(|m| m <= 0.3), "let go over the belt within 0.3 m: from {fell_from:?}");
    assert!(d.0.state().length_m > 0.45, "reported out at {:.2} m, not home", d.0.state().length_m);
    // The next assignment is taken where the arm is.
    agent.handle(t, &assignment(8));
    let refused = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert!(refused.is_empty(), "taken, not refused: {refused:?}");
    assert_eq!(agent.current_apple(), Some(AppleId(8)));
}

#[test]
fn a_second_assignment_while_busy_is_refused_at_once() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(1));
    run(&mut agent, &mut d, &mut t, 0.5);
    agent.handle(t, &assignment(2));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r.len(), 1);
    assert_eq!((r[0].apple, &r[0].result), (AppleId(2), &PickResult::Failed("arm busy".into())));
    assert_eq!(agent.current_apple(), Some(AppleId(1)));
}

#[test]
fn a_cancel_retracts_and_reports_cancelled() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(1));
    run(&mut agent, &mut d, &mut t, 1.5);
    agent.handle(t, &Message::Cancel(Cancel { arm: ARM, apple: AppleId(1), epoch: 1 }));
    let r = reports(&run(&mut agent, &mut d, &mut t, 15.0));
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].result, PickResult::Failed("cancelled".into()));
    assert_eq!(agent.phase(), PickPhase::Idle);
}

#[test]
fn an_assignment_from_an_older_coordinator_or_with_a_nonsense_apple_is_refused_and_counted() {
    let (mut agent, _) = setup();
    agent.handle(0.0, &Message::Heartbeat(heartbeat_of_epoch(0.0, 20)));
    agent.handle(0.0, &assignment_from(1, 19, StopLatch::NEVER));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("epoch 19")), "{r:?}");
    let nan = Assignment { epoch: 20, ..samples::assignment(ARM.0, 2, [f64::NAN, 1.0, 1.0]) };
    agent.handle(0.0, &Message::Assignment(nan));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("not finite")), "{r:?}");
    assert_eq!(agent.current_apple(), None);
    assert_eq!(agent.status_report(0.0, LoopTiming::default()).refused_assignments, 2);
    agent.handle(0.0, &assignment_from(3, 20, StopLatch::NEVER));
    assert_eq!(agent.current_apple(), Some(AppleId(3)), "the current coordinator's work is taken");
}

#[test]
fn a_normal_pick_needs_no_correction_from_the_limits() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
    assert_eq!(r[0].result, PickResult::Picked);
    assert_eq!(agent.limit_faults(), 0, "{:?}", agent.status_report(t, LoopTiming::default()).faults);
}

#[test]
fn messages_for_other_arms_are_ignored() {
    let (mut agent, _) = setup();
    let other = samples::assignment(9, 1, APPLE_WORLD);
    agent.handle(0.0, &Message::Assignment(other));
    assert_eq!(agent.current_apple(), None);
    assert_eq!(agent.drain_outbox().count(), 0);
}

#[test]
fn a_process_stalled_while_holding_its_fruit_finishes_the_pick_afterwards() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    while agent.phase() != PickPhase::Detach && t < 20.0 {
        run_heard(&mut agent, &mut d, &mut t, 0.01);
    }
    assert_eq!(agent.phase(), PickPhase::Detach);
    // SIGSTOP for 5 s: neither the agent nor (in the simulation) its arm ran.
    t += 5.0;
    let msgs = run(&mut agent, &mut d, &mut t, 0.01);
    assert!(agent.watchdog_tripped(), "5 s without the coordinator");
    assert!(reports(&msgs).is_empty(), "the stall is not counted against the detach phase: {:?}", reports(&msgs));
    let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(r[0].result, PickResult::Picked, "the held fruit reaches the catcher");
    assert!(r[0].cycle_s < 20.0, "the stall is not counted in the cycle: {}", r[0].cycle_s);
}

#[test]
fn a_replayed_assignment_starts_nothing_reports_nothing_and_does_not_feed_the_watchdog() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(1));
    assert_eq!(agent.current_apple(), Some(AppleId(1)));
    run(&mut agent, &mut d, &mut t, 0.3);
    agent.drain_outbox().for_each(drop);
    // The coordinator falls silent; someone replays its assignment every 0.5 s.
    let mut msgs = Vec::new();
    for _ in 0..8 {
        agent.handle(t, &assignment(1));
        msgs.extend(run(&mut agent, &mut d, &mut t, 0.5));
    }
    assert!(agent.watchdog_tripped(), "replays kept the watchdog quiet");
    assert!(
        reports(&msgs).iter().all(|r| !matches!(&r.result, PickResult::Failed(w) if w.contains("refused") || w.contains("busy"))),
        "{:?}",
        reports(&msgs)
    );
    assert_eq!(agent.status_report(t, LoopTiming::default()).refused_assignments, 8);
    // A later assignment of the same coordinator (the next number) is taken once the arm is free.
    agent.handle(t, &coordinator_heartbeat(t));
    run(&mut agent, &mut d, &mut t, 1.0);
    agent.handle(t, &Message::Assignment(Assignment { seq: 2, ..samples::assignment(ARM.0, 5, APPLE_WORLD) }));
    assert_eq!(agent.current_apple(), Some(AppleId(5)), "{:?}", agent.phase());
}

#[test]
fn a_restarted_agent_takes_its_coordinator_s_count_as_the_floor_and_refuses_a_replay_of_earlier_work() {
    // The coordinator has sent 7 assignments in epoch 1; apple 3's (seq 4) went to this arm's predecessor, which picked it.
    let (mut agent, _) = setup();
    let t = 0.0;
    agent.handle(t, &Message::Heartbeat(Heartbeat { assignments_sent: 7, ..heartbeat_of_epoch(t, 1) }));
    agent.handle(t, &Message::Assignment(Assignment { seq: 4, ..samples::assignment(ARM.0, 3, APPLE_WORLD) }));
    assert_eq!(agent.current_apple(), None, "the replay started a pick");
    assert_eq!(agent.status_report(t, LoopTiming::default()).refused_assignments, 1);
    assert!(agent.drain_outbox().all(|m| !matches!(m, Message::PickReport(_))), "refused without a report");
    // The coordinator's next one is taken.
    agent.handle(t, &Message::Assignment(Assignment { seq: 8, ..samples::assignment(ARM.0, 5, APPLE_WORLD) }));
    assert_eq!(agent.current_apple(), Some(AppleId(5)));
    // A new coordinator (a newer epoch) sets a new floor.
    let mut fresh = setup().0;
    fresh.handle(t, &Message::Heartbeat(Heartbeat { assignments_sent: 2, ..heartbeat_of_epoch(t, 1) }));
    fresh.handle(t, &Message::Heartbeat(Heartbeat { assignments_sent: 0, ..heartbeat_of_epoch(t, 2) }));
    fresh.handle(t, &Message::Assignment(Assignment { epoch: 2, seq: 1, ..samples::assignment(ARM.0, 6, APPLE_WORLD) }));
    assert_eq!(fresh.current_apple(), Some(AppleId(6)), "the new coordinator's first assignment");
}

#[test]
fn a_coordinator_epoch_from_the_future_is_refused_and_the_real_coordinator_still_heard() {
    let (mut agent, _) = setup();
    let t = 1_000.0;
    // The attack: a heartbeat (and an assignment) of epoch u64::MAX.
    let poisoned = Heartbeat { stop: Some(StopLatch::of(StopId(6))), ..heartbeat_of_epoch(t, u64::MAX) };
    agent.handle(t, &Message::Heartbeat(poisoned));
    agent.handle(t, &Message::Assignment(Assignment { epoch: u64::MAX, ..samples::assignment(ARM.0, 9, APPLE_WORLD) }));
    assert_eq!(agent.current_apple(), None);
    assert!(agent.halted(), "the stop it carried still counts");
    agent.handle(t, &release(&[6], 1));
    // The real coordinator (its epoch: its start, a moment ago).
    let real = 999_000_000;
    agent.handle(t, &Message::Heartbeat(heartbeat_of_epoch(t, real)));
    agent.handle(t, &assignment_from(3, real, StopLatch::NEVER));
    assert_eq!(agent.current_apple(), Some(AppleId(3)), "the real coordinator's work is refused");
    assert_eq!(agent.status_report(t, LoopTiming::default()).refused_assignments, 1);
    // A cancel of an older coordinator does not stop the real one's pick.
    agent.handle(t, &Message::Cancel(Cancel { arm: ARM, apple: AppleId(3), epoch: real - 1 }));
    assert_eq!(agent.current_apple(), Some(AppleId(3)));
    agent.handle(t, &Message::Cancel(Cancel { arm: ARM, apple: AppleId(3), epoch: real }));
    let mut d = setup().1;
    let mut tt = t;
    let r = reports(&run(&mut agent, &mut d, &mut tt, 15.0));
    assert!(r.iter().any(|r| r.apple == AppleId(3) && r.result == PickResult::Failed("cancelled".into())), "{r:?}");
}
