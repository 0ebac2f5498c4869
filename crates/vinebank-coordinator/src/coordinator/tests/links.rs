//! Arms heard and lost: liveliness, silence, clocks, restarts, reclaims.

use super::*;

#[test]
fn an_arm_never_heard_is_named_so_in_the_status_until_it_joins() {
    let mut c = coordinator(&[(0, 0.0)]);
    let mut params = c.params.clone();
    params.arms.push(reach(1, 0.5));
    c = Coordinator::new(params, Box::new(GreedySoonest));
    c.arm_alive(0.0, ArmId(0), true);
    let excluded =
        |c: &Coordinator, arm: u16| c.status_report(1.0).arms.iter().find(|a| a.arm == ArmId(arm)).and_then(|a| a.excluded.clone());
    assert_eq!(excluded(&c, 1).as_deref(), Some(NEVER_HEARD));
    assert_eq!(excluded(&c, 0), None, "an arm whose token is there is heard");
    c.arm_alive(2.0, ArmId(1), true);
    c.arm_alive(3.0, ArmId(1), false);
    assert_ne!(excluded(&c, 1).as_deref(), Some(NEVER_HEARD), "an arm that went away was heard once");
}

#[test]
fn an_arm_that_goes_away_gives_its_apple_to_another() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    c.arm_alive(0.5, first, false);
    c.tick(0.6);
    assert!(assignments(&mut c).is_empty(), "not before its watchdog time: a cut-off arm may still be picking");
    c.tick(3.01);
    let again = assignments(&mut c);
    assert_eq!(again.len(), 1);
    assert_ne!(again[0].arm, first);
    // A late report from the dead arm is stale and changes nothing.
    c.handle(3.1, &report(first.0, 1, PickResult::Picked));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: again[0].arm });
    assert_eq!(c.stats().stale_reports, 1);
    c.check_invariants().unwrap();
    // The arm comes back and gets work again.
    c.arm_alive(3.5, first, true);
    detect(&mut c, 2, [0.05, 1.3, 1.4]);
    c.tick(3.6);
    let back = assignments(&mut c);
    assert_eq!(back.len(), 1);
    assert_eq!(back[0].arm, first);
}

#[test]
fn a_gone_arm_adopts_nothing() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.arm_alive(1.0, ArmId(0), false);
    c.handle(1.01, &working_on(0, Some(5)));
    detect(&mut c, 5, [0.0, 1.3, 1.6]);
    assert_eq!(c.apple(AppleId(5)).unwrap().state, AppleState::Unassigned, "a late state of a dead arm");
    assert_eq!(c.stats().adopted, 0);
    c.check_invariants().unwrap();
}

#[test]
fn liveliness_changes_are_kept_as_arm_events() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.arm_alive(3.0, ArmId(0), false);
    c.arm_alive(3.5, ArmId(0), false);
    c.arm_alive(4.0, ArmId(0), true);
    let ev: Vec<(bool, f64)> = c.arm_events().iter().map(|e| (e.alive, e.time_s)).collect();
    assert_eq!(ev, vec![(true, 0.0), (false, 3.0), (true, 4.0)], "one event per change");
}

#[test]
fn an_arm_whose_clock_is_off_gets_no_work_and_the_status_says_why() {
    let mut c = coordinator(&[(0, 0.0), (1, 0.3)]);
    // Arm 0's clock runs 200 ms ahead; arm 1's 3 ms (its heartbeats 1-4 ms late).
    for (k, delay) in [0.004, 0.001, 0.003].iter().enumerate() {
        let sent = 0.5 * k as f64;
        c.handle(sent + delay, &arm_beat(0, sent + 0.2, Some(StopLatch::NEVER)));
        c.handle(sent + delay, &arm_beat(1, sent + 0.003, Some(StopLatch::NEVER)));
    }
    let r = c.status_report(1.1);
    let arm = |id: u16| r.arms.iter().find(|a| a.arm == ArmId(id)).cloned().expect("arm");
    let off0 = arm(0).clock_offset_ms.expect("estimated");
    assert!((off0 - 199.0).abs() < 0.5, "offset less the smallest delay: {off0}");
    assert!(arm(0).excluded.as_deref().is_some_and(|w| w.contains("clock offset") && w.contains("50 ms")), "{:?}", arm(0));
    assert!(arm(1).excluded.is_none() && arm(1).clock_offset_ms.is_some_and(|o| o.abs() < 5.0), "{:?}", arm(1));
    assert_eq!(arm(0).starts, 2, "the start count its heartbeats carry");
    detect(&mut c, 1, [0.15, 1.3, 1.6]);
    c.tick(1.2);
    let a = assignments(&mut c);
    assert_eq!(a.iter().map(|a| a.arm).collect::<Vec<_>>(), vec![ArmId(1)], "only the arm with a good clock: {a:?}");
    // Its clock is fixed: the next heartbeats bring it back (the window forgets the old stamps).
    for k in 0..OFFSET_SAMPLES {
        let t = 2.0 + 0.5 * k as f64;
        c.handle(t + 0.001, &arm_beat(0, t, Some(StopLatch::NEVER)));
    }
    assert!(c.arms().find(|s| s.reach.arm == ArmId(0)).is_some_and(|s| s.link.excluded.is_none()));
}

#[test]
fn a_silent_arm_gets_no_work_and_its_apple_goes_to_another_only_after_its_watchdog_time() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    c.handle(0.0, &beat_of(0, 0.0, 3));
    c.handle(0.0, &beat_of(1, 0.0, 3));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    let other = if first == ArmId(0) { 1 } else { 0 };
    // `first` falls silent (a hung process, a cut link: its token may stay); the other goes on.
    for t in [0.5, 1.0, 1.6, 2.0, 2.4] {
        c.handle(t, &beat_of(other, t, 3));
        c.tick(t);
    }
    assert!(assignments(&mut c).is_empty(), "within its watchdog time the silent arm may still be picking");
    let r = c.status_report(2.4);
    let silent = r.arms.iter().find(|a| a.arm == first).expect("arm");
    assert!(silent.excluded.as_deref().is_some_and(|w| w.contains("silent")), "{silent:?}");
    c.handle(2.6, &beat_of(other, 2.6, 3));
    c.tick(2.6);
    let out: Vec<Message> = c.drain_outbox().collect();
    let again: Vec<_> = out.iter().filter_map(|m| if let Message::Assignment(a) = m { Some((a.arm, a.apple)) } else { None }).collect();
    assert_eq!(again, vec![(ArmId(other), AppleId(1))]);
    // The silent arm is told too, in case it hears what it cannot answer (a one-way loss).
    assert!(out.contains(&Message::Cancel(Cancel { arm: first, apple: AppleId(1), epoch: 7 })), "{out:?}");
    let cancel_at = out.iter().position(|m| matches!(m, Message::Cancel(_)));
    let assign_at = out.iter().position(|m| matches!(m, Message::Assignment(_)));
    assert!(cancel_at < assign_at, "the cancel goes out before the apple's new assignment: {out:?}");
    assert_eq!(c.stats().reclaimed, 1);
    // Heard again: it works again (its late abort report is stale).
    c.handle(3.0, &beat_of(first.0, 3.0, 3));
    c.handle(3.0, &report(first.0, 1, PickResult::Failed("aborted".into())));
    assert!(c.arms().find(|s| s.reach.arm == first).is_some_and(ArmSlot::workable));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(other) });
    c.check_invariants().unwrap();
}

#[test]
fn an_arm_back_with_a_pick_the_book_gave_away_gets_no_work_until_that_pick_is_over() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    c.handle(0.0, &beat_of(0, 0.0, 3));
    c.handle(0.0, &beat_of(1, 0.0, 3));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    let other = if first == ArmId(0) { 1 } else { 0 };
    c.handle(0.02, &state_of(first.0, ArmPhase::Extend, Some(1)));
    for t in [0.5, 1.0, 1.6, 2.0, 2.6] {
        c.handle(t, &beat_of(other, t, 3));
        c.tick(t);
    }
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(other) }, "reclaimed and given away");
    let _ = c.drain_outbox();
    // `first` wakes up still on apple 1 (a hung process resumed): it is
    // told to cancel, and a new apple it could reach is not given to it.
    c.handle(3.0, &beat_of(first.0, 3.0, 3));
    c.handle(3.0, &state_of(first.0, ArmPhase::Extend, Some(1)));
    detect(&mut c, 2, [0.0, 1.3, 1.6]);
    c.tick(3.01);
    let out: Vec<Message> = c.drain_outbox().collect();
    assert!(out.contains(&Message::Cancel(Cancel { arm: first, apple: AppleId(1), epoch: 7 })), "{out:?}");
    assert!(
        !out.iter().any(|m| matches!(m, Message::Assignment(a) if a.arm == first)),
        "an arm still on a pick got new work (it would refuse it: \"arm busy\", a failure against the apple): {out:?}"
    );
    // Its pick over (its state says so), it works again.
    c.handle(3.5, &state_of(first.0, ArmPhase::Idle, None));
    c.tick(3.51);
    let again = assignments(&mut c);
    assert_eq!(again.iter().map(|a| (a.arm, a.apple)).collect::<Vec<_>>(), vec![(first, AppleId(2))]);
    c.check_invariants().unwrap();
}

#[test]
fn an_arm_heard_again_before_its_watchdog_time_keeps_its_apple() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    c.handle(0.0, &beat_of(0, 0.0, 3));
    c.handle(0.0, &beat_of(1, 0.0, 3));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    c.arm_alive(1.0, first, false);
    c.tick(1.5);
    c.arm_alive(2.0, first, true);
    c.handle(2.0, &beat_of(first.0, 2.0, 3));
    c.tick(3.0);
    assert!(assignments(&mut c).is_empty());
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: first }, "a healed link: the arm goes on");
}

#[test]
fn a_fruit_a_lost_arm_held_is_never_given_to_another_and_its_late_pick_counts() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    c.handle(0.5, &state_of(first.0, ArmPhase::Detach, Some(1)));
    c.arm_alive(1.0, first, false);
    c.tick(4.0);
    assert!(assignments(&mut c).is_empty(), "off the tree: no other arm can pick it");
    let st = c.apple(AppleId(1)).unwrap().state.clone();
    assert!(matches!(&st, AppleState::Failed { reason } if reason.contains("lost holding")), "{st:?}");
    c.check_invariants().unwrap();
    c.handle(6.0, &report(first.0, 1, PickResult::Picked));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Picked { arm: first }, "it reached the catcher after all");
}

#[test]
fn an_assignment_the_arm_never_got_goes_back_after_a_second_of_idle_state() {
    let mut c = coordinator(&[(0, 0.0)]);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    assert_eq!(assignments(&mut c).len(), 1);
    for t in [0.1, 0.5, 0.9] {
        c.handle(t, &state_of(0, ArmPhase::Idle, None));
    }
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Assigned { arm: ArmId(0) }, "a state may predate the assignment");
    c.handle(1.15, &state_of(0, ArmPhase::Idle, None));
    assert_eq!(c.stats().lost_assignments, 1);
    c.tick(1.2);
    assert_eq!(assignments(&mut c).len(), 1, "sent again");
    c.check_invariants().unwrap();
}

#[test]
fn a_restarted_agent_gives_back_what_its_old_process_was_on() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.handle(0.0, &beat_of(0, 0.0, 3));
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    assert_eq!(assignments(&mut c).len(), 1);
    c.handle(0.5, &beat_of(0, 0.5, 4));
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Unassigned, "a new process knows nothing of the old one's pick");
    c.tick(0.6);
    assert_eq!(assignments(&mut c).len(), 1);
}

#[test]
fn an_arm_that_dies_out_of_home_keeps_every_pick_clear_of_its_body_until_it_is_heard_idle() {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    c.params.interference_gap_m = Some(0.3);
    // (Stops close together: the rule is checked along the way to the next.)
    c.params.stop_spacing_m = Some(0.1);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    c.tick(0.01);
    let first = assignments(&mut c)[0].arm;
    // Out on the pick, its tip near the apple.
    let mount = c.arms().find(|s| s.reach.arm == first).unwrap().reach.mount;
    let tip = mount.to_arm(&Vector3::new(0.0, 1.2, 1.6));
    let out = ArmStatus { tip_arm_m: tip.into(), ..ArmStatus::synthetic(first, 0.3, ArmPhase::Extend, Some(AppleId(1))) };
    c.handle(0.3, &Message::ArmStatus(out));
    c.arm_alive(0.5, first, false);
    c.tick(3.01);
    assert_eq!(c.apple(AppleId(1)).unwrap().state, AppleState::Unassigned, "handed back after its watchdog time");
    // (Without a state out of home it would go to the other arm at once:
    // `an_arm_that_goes_away_gives_its_apple_to_another`.)
    assert!(assignments(&mut c).is_empty(), "the other arm would reach into the dead arm's body");
    // An apple well clear of the body, beyond the other arm, is fine.
    let beyond_m = if first == ArmId(0) { 0.5 } else { -0.5 };
    detect(&mut c, 2, [beyond_m, 1.3, 1.5]);
    c.tick(3.02);
    let clear = assignments(&mut c);
    assert_eq!(clear.iter().map(|a| a.apple).collect::<Vec<_>>(), vec![AppleId(2)]);
    // A restarted agent says it is home: its body no longer stands in the way.
    c.handle(3.5, &report(clear[0].arm.0, 2, PickResult::Picked));
    c.arm_alive(3.5, first, true);
    c.handle(3.5, &state_of(first.0, ArmPhase::Idle, None));
    c.tick(3.6);
    assert_eq!(assignments(&mut c).iter().map(|a| a.apple).collect::<Vec<_>>(), vec![AppleId(1)]);
    c.check_invariants().unwrap();
}

/// Arm 0 out on an apple in `phase`, its tip at the fruit; arm 1 (0.6 m
/// on) free, an apple 0.6 m ahead of that fruit detected: what the
/// coordinator starts.
fn a_pick_beside(phase: ArmPhase) -> (Coordinator, Vec<Assignment>) {
    let mut c = coordinator(&[(0, -0.3), (1, 0.3)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.interference_gap_m = Some(0.2);
    c.arm_alive(0.0, ArmId(1), false);
    // (Its window closes short of the next stop: the platform stays for it.)
    detect(&mut c, 1, [-0.7, 1.3, 1.6]);
    c.tick(0.01);
    assert_eq!(assignments(&mut c).iter().map(|a| a.arm).collect::<Vec<_>>(), vec![ArmId(0)]);
    assert_eq!(c.stats().stops_left_early, 0);
    let mount = c.arms().find(|s| s.reach.arm == ArmId(0)).unwrap().reach.mount;
    let tip = mount.to_arm(&Vector3::new(-0.7, 1.25, 1.6));
    let out = ArmStatus { tip_arm_m: tip.into(), ..ArmStatus::synthetic(ArmId(0), 0.2, phase, Some(AppleId(1))) };
    c.handle(0.2, &Message::ArmStatus(out));
    c.arm_alive(0.3, ArmId(1), true);
    detect(&mut c, 2, [-0.1, 1.3, 1.6]);
    c.tick(0.31);
    let started = assignments(&mut c);
    (c, started)
}

#[test]
fn an_arm_holding_its_fruit_off_the_tree_keeps_its_body_where_it_is_while_the_platform_may_drive_on() {
    // The look-ahead policy may order the platform on during arm 1's pick:
    // 0.6 m on, arm 1's apple is where arm 0's body is if arm 0 holds its
    // fruit off the tree (the fruit goes with the arm, not with the row).
    let (c, started) = a_pick_beside(ArmPhase::Detach);
    assert!(started.is_empty(), "the drive would carry arm 1's apple into arm 0's held body: {started:?}");
    assert_eq!(c.stats().interference_deferred, 1);
    // On the tree, arm 0's body moves with the row, 0.6 m from arm 1's apple.
    let (_, started) = a_pick_beside(ArmPhase::Extend);
    assert_eq!(started.iter().map(|a| (a.arm, a.apple)).collect::<Vec<_>>(), vec![(ArmId(1), AppleId(2))]);
}
