//! Holding still: the emergency stop and the board freeze.

use super::*;

#[test]
fn an_emergency_stop_holds_the_arm_and_refuses_work() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &assignment(1));
    run(&mut agent, &mut d, &mut t, 1.0);
    agent.handle(t, &estop(true, 1.0));
    let msgs = run(&mut agent, &mut d, &mut t, 0.05);
    assert_eq!(agent.last_command().rope_speed_mps, 0.0);
    assert!(msgs.iter().any(|m| matches!(m, Message::ArmStatus(s) if s.phase == ArmPhase::Halted)));
    let since = agent.status_report(t, LoopTiming::default()).estop_since_s.expect("since when");
    assert!((since - 1.0).abs() < 1e-9, "held since the period it came in: {since}");
    let length = d.0.state().length_m;
    run(&mut agent, &mut d, &mut t, 1.0);
    assert!((d.0.state().length_m - length).abs() < 0.01, "the arm kept moving under e-stop");
    agent.handle(t, &assignment(2));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
    // A release issued before the stop (late, or from a skewed tool) changes nothing.
    agent.handle(t, &estop(false, 0.5));
    assert!(agent.halted(), "the stop latched");
    // The release: the pick, not holding its fruit yet, is given up (the
    // apple may have moved meanwhile) and reported; the arm works again.
    agent.handle(t, &estop(false, 3.0));
    assert!(!agent.halted());
    let r = reports(&run(&mut agent, &mut d, &mut t, 15.0));
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!((r[0].apple, r[0].result.clone()), (AppleId(1), PickResult::Failed("aborted".into())), "{r:?}");
    assert_eq!(agent.phase(), PickPhase::Idle);
}

#[test]
fn a_stopped_arm_holding_its_fruit_keeps_pressure_and_grip_and_finishes_the_pick_after_release() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    while agent.phase() != PickPhase::Detach && t < 20.0 {
        run_heard(&mut agent, &mut d, &mut t, 0.01);
    }
    assert_eq!(agent.phase(), PickPhase::Detach);
    let before = *agent.last_command();
    agent.handle(t, &estop(true, t));
    let (length, msgs) = (d.0.state().length_m, run_heard(&mut agent, &mut d, &mut t, 30.0));
    let held = *agent.last_command();
    assert!(held.gripper_closed && before.gripper_closed, "the gripper stays closed: no drop");
    assert_eq!(held.pressure_setpoint_pa, before.pressure_setpoint_pa, "the pressure is kept: no vent");
    assert_eq!(held.rope_speed_mps, 0.0);
    assert!((d.0.state().length_m - length).abs() < 0.01, "it held position for 30 s");
    assert!(reports(&msgs).is_empty(), "no phase timed out during the stop: {:?}", reports(&msgs));
    assert_eq!(agent.phase(), PickPhase::Detach);
    agent.handle(t, &estop(false, t));
    let r = reports(&run_heard(&mut agent, &mut d, &mut t, 20.0));
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(r[0].result, PickResult::Picked, "the held fruit reaches the catcher after the release");
    assert!(r[0].cycle_s < 20.0, "the stop is not counted in the cycle: {}", r[0].cycle_s);
}

#[test]
fn an_agent_learns_a_stop_in_force_from_the_coordinator_and_never_starts_under_it() {
    // Started after the stop was engaged: it never heard the stop message itself.
    let (mut agent, mut d) = setup();
    assert_eq!(agent.stop_latch(), None);
    let report = agent.status_report(0.0, LoopTiming::default());
    assert!(report.faults.iter().any(|f| f.contains("not known")), "{report:?}");
    let engaged = StopLatch { engaged: true, issued_s: -5.0 };
    agent.handle(0.0, &assignment_from(1, 1, engaged));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
    assert!(agent.halted() && agent.current_apple().is_none());
    // A coordinator heartbeat carries the latch too; an older latch does not release it.
    let mut t = 0.0;
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::NEVER), ..heartbeat_of_epoch(t, 1) }));
    assert!(agent.halted());
    let msgs = run(&mut agent, &mut d, &mut t, 0.6);
    let beat = msgs.into_iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h) } else { None });
    assert_eq!(beat.and_then(|h| h.stop), Some(engaged), "its own heartbeats pass the latch on");
}

#[test]
fn a_board_fault_before_the_grasp_fails_the_pick_for_re_planning() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(1));
    run_heard(&mut agent, &mut d, &mut t, 0.5);
    assert!(matches!(agent.phase(), PickPhase::Aim | PickPhase::Extend), "{:?}", agent.phase());
    let msgs = run_board_fault(&mut agent, &mut d, &mut t, 0.2, ArmFault::BoardSilent { silent_ms: 150 });
    let r = reports(&msgs);
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(matches!(&r[0].result, PickResult::Failed(why) if why.contains("board silent")), "{r:?}");
    assert_eq!(agent.current_apple(), None);
}

#[test]
fn a_board_fault_while_holding_the_fruit_freezes_the_pick_which_finishes_afterwards() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(1));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    let mut waited = 0.0;
    while agent.phase() != PickPhase::Detach {
        run_heard(&mut agent, &mut d, &mut t, 0.01);
        waited += 0.01;
        assert!(waited < 20.0, "never reached detach: {:?}", agent.phase());
    }
    let grip = d.1.gripper_closed;
    let msgs = run_board_fault(&mut agent, &mut d, &mut t, 5.0, ArmFault::BoardSilent { silent_ms: 4000 });
    assert!(reports(&msgs).is_empty(), "no report while frozen: {:?}", reports(&msgs));
    assert_eq!(agent.phase(), PickPhase::Detach, "frozen, not timed out");
    assert!(grip && d.1.gripper_closed, "the grip is kept");
    assert_eq!(d.1.rope_speed_mps, 0.0, "the rope holds");
    let msgs = run_heard(&mut agent, &mut d, &mut t, 20.0);
    let r = reports(&msgs);
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(r[0].result, PickResult::Picked, "{r:?}");
}

/// The agent's status lines about refused stop commands.
fn ignored_line(agent: &Agent, t: f64) -> Option<String> {
    agent.status_report(t, LoopTiming::default()).faults.into_iter().find(|f| f.contains("stop commands ignored"))
}

#[test]
fn a_release_passed_on_by_the_coordinator_never_lifts_a_stop() {
    // The attack: any credential that may publish a heartbeat (or an
    // assignment) puts a release in its latch.
    let (mut agent, mut d) = setup();
    let mut t = 10.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &estop(true, 9.0));
    assert!(agent.halted());
    let released = StopLatch { engaged: false, issued_s: 9.5 };
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(released), ..heartbeat_of_epoch(t, 1) }));
    assert!(agent.halted(), "a relayed release in a heartbeat lifted the stop");
    agent.handle(t, &assignment_from(1, 1, released));
    assert!(agent.halted(), "a relayed release in an assignment lifted the stop");
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
    let length = d.0.state().length_m;
    run(&mut agent, &mut d, &mut t, 0.5);
    assert!((d.0.state().length_m - length).abs() < 1e-3, "held");
    assert_eq!(agent.stop_latch(), Some(StopLatch { engaged: true, issued_s: 9.0 }));
    assert!(ignored_line(&agent, t).is_none(), "a relayed release is the sender's state, not a command: not counted");
    // A relayed stop still engages, and the operator's own release lifts it.
    agent.handle(t, &estop(false, t));
    assert!(!agent.halted());
    agent.handle(
        t,
        &Message::Heartbeat(Heartbeat { stop: Some(StopLatch { engaged: true, issued_s: t + 0.1 }), ..heartbeat_of_epoch(t, 1) }),
    );
    assert!(agent.halted(), "a relayed stop engages");
}

#[test]
fn a_release_dated_in_the_future_does_not_disable_the_next_stop() {
    let (mut agent, _d) = setup();
    agent.handle(10.0, &estop(true, 10.0));
    // Dated years ahead, on the release key.
    agent.handle(10.5, &estop(false, 10.0 + 3.0e8));
    assert!(agent.halted(), "a release from the future lifted the stop");
    assert!(ignored_line(&agent, 10.5).is_some_and(|l| l.contains("ahead of this clock")));
    agent.handle(11.0, &estop(false, 11.0));
    assert!(!agent.halted(), "the operator's release, dated now");
    agent.handle(12.0, &estop(true, 12.0));
    assert!(agent.halted(), "the next stop stops");
}

#[test]
fn a_restarted_agent_holds_the_arm_as_it_finds_it_until_it_knows_the_stop() {
    // The old process got the arm out and holding a fruit, then died under a stop.
    let (mut old, mut d) = setup();
    let mut t = 0.0;
    old.handle(t, &assignment(7));
    let target = old.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    while old.phase() != PickPhase::Release && t < 20.0 {
        run_heard(&mut old, &mut d, &mut t, 0.01);
    }
    assert_eq!(d.0.fruit().map(|f| f.state), Some(vinebank_plant::FruitState::Held));
    old.handle(t, &estop(true, t));
    run(&mut old, &mut d, &mut t, 0.2);
    let (tip, length) = (d.0.state().tip_position_m, d.0.state().length_m);
    assert!(length > 0.5, "out in the canopy: {length}");
    // A new process: it knows nothing of the stop.
    let (mut fresh, _) = setup();
    assert_eq!(fresh.stop_latch(), None);
    run(&mut fresh, &mut d, &mut t, 2.0);
    let moved_m = (d.0.state().tip_position_m - tip).norm();
    assert!(moved_m < 0.005, "the tip moved {moved_m:.4} m before the stop was known");
    assert!(fresh.last_command().gripper_closed, "the gripper opened");
    assert_eq!(d.0.fruit().map(|f| f.state), Some(vinebank_plant::FruitState::Held), "the fruit was dropped");
    assert!(!fresh.halted() && fresh.status_report(t, LoopTiming::default()).faults.iter().any(|f| f.contains("not known")));
    // It learns the stop from the coordinator and keeps holding.
    fresh.handle(
        t,
        &Message::Heartbeat(Heartbeat { stop: Some(StopLatch { engaged: true, issued_s: t - 0.2 }), ..heartbeat_of_epoch(t, 1) }),
    );
    run(&mut fresh, &mut d, &mut t, 2.0);
    assert!(fresh.halted());
    assert!((d.0.state().tip_position_m - tip).norm() < 0.005 && fresh.last_command().gripper_closed);
    assert_eq!(d.0.fruit().map(|f| f.state), Some(vinebank_plant::FruitState::Held));
}
