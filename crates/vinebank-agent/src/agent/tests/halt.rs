//! Holding still: the emergency stop and the board freeze.

use super::*;

#[test]
fn an_emergency_stop_holds_the_arm_and_refuses_work() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut agent, t);
    agent.handle(t, &assignment(1));
    run(&mut agent, &mut d, &mut t, 1.0);
    agent.handle(t, &press(1));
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
    // A release of another stop (signed before this one was pressed) changes nothing.
    agent.handle(t, &release(&[99], 1));
    assert!(agent.halted(), "the stop latched");
    // The release: the pick, not holding its fruit yet, is given up (the
    // apple may have moved meanwhile) and reported; the arm works again.
    agent.handle(t, &release(&[1], 2));
    assert!(!agent.halted());
    let r = reports(&run(&mut agent, &mut d, &mut t, 15.0));
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!((r[0].apple, r[0].result.clone()), (AppleId(1), PickResult::Failed("aborted".into())), "{r:?}");
    assert_eq!(agent.phase(), PickPhase::Idle);
}

#[test]
fn an_arm_tells_a_change_of_the_stop_in_its_next_period_not_its_next_heartbeat_slot() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    run(&mut agent, &mut d, &mut t, 0.7);
    let beat_latch = |msgs: &[Message]| msgs.iter().find_map(|m| if let Message::Heartbeat(h) = m { Some(h.stop.clone()) } else { None });
    agent.handle(t, &press(4));
    let msgs = run(&mut agent, &mut d, &mut t, 0.002);
    assert_eq!(beat_latch(&msgs), Some(Some(StopLatch::of(StopId(4)))), "the press told at once");
    let msgs = run(&mut agent, &mut d, &mut t, 0.1);
    assert_eq!(beat_latch(&msgs), None, "once: the slots go on at their period");
    agent.handle(t, &release(&[4], 1));
    let msgs = run(&mut agent, &mut d, &mut t, 0.002);
    assert!(beat_latch(&msgs).is_some_and(|l| l.is_some_and(|l| !l.engaged())), "the release told at once");
}

#[test]
fn a_stopped_arm_holding_its_fruit_keeps_pressure_and_grip_and_finishes_the_pick_after_release() {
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
    let before = *agent.last_command();
    agent.handle(t, &press(5));
    let (length, msgs) = (d.0.state().length_m, run_heard(&mut agent, &mut d, &mut t, 30.0));
    let held = *agent.last_command();
    assert!(held.gripper_closed && before.gripper_closed, "the gripper stays closed: no drop");
    assert_eq!(held.pressure_setpoint_pa, before.pressure_setpoint_pa, "the pressure is kept: no vent");
    assert_eq!(held.rope_speed_mps, 0.0);
    assert!((d.0.state().length_m - length).abs() < 0.01, "it held position for 30 s");
    assert!(reports(&msgs).is_empty(), "no phase timed out during the stop: {:?}", reports(&msgs));
    assert_eq!(agent.phase(), PickPhase::Detach);
    agent.handle(t, &release(&[5], 1));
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
    let engaged = StopLatch::of(StopId(4));
    numbered(&mut agent, 0.0);
    agent.handle(0.0, &assignment_from(1, 1, engaged.clone()));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
    assert!(agent.halted() && agent.current_apple().is_none());
    // A coordinator heartbeat carries the latch too; its word alone does not release it.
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
fn the_coordinators_word_never_lifts_a_stop_but_the_operators_release_it_carries_does() {
    // The attack: any credential that may publish a heartbeat (or an
    // assignment) says "no stop", or puts a forged release in its latch.
    let (mut agent, mut d) = setup();
    let mut t = 10.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &press(9));
    assert!(agent.halted());
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::NEVER), ..heartbeat_of_epoch(t, 1) }));
    assert!(agent.halted(), "a heartbeat saying no stop lifted the stop");
    agent.handle(t, &assignment_from(1, 1, StopLatch::NEVER));
    assert!(agent.halted(), "an assignment saying no stop lifted the stop");
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert_eq!(r[0].result, PickResult::Failed("emergency stop engaged".into()));
    assert!(ignored_line(&agent, t).is_none(), "the sender's state is not a command: not counted");
    let mut forged = samples::release(&[9], 3);
    forged.signature[10] ^= 1;
    let carrying = StopLatch { in_force: vec![], releases: vec![forged] };
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(carrying), ..heartbeat_of_epoch(t, 1) }));
    assert!(agent.halted(), "a forged release in a heartbeat lifted the stop");
    assert!(ignored_line(&agent, t).is_some_and(|l| l.contains("signature")), "{:?}", ignored_line(&agent, t));
    let length = d.0.state().length_m;
    run(&mut agent, &mut d, &mut t, 0.5);
    assert!((d.0.state().length_m - length).abs() < 1e-3, "held");
    assert_eq!(agent.stop_latch().map(|l| l.in_force.clone()), Some(vec![StopId(9)]));
    // The operator's own release, passed on unchanged (this agent missed it), lifts it.
    let carrying = StopLatch { in_force: vec![], releases: vec![samples::release(&[9], 4)] };
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(carrying), ..heartbeat_of_epoch(t, 1) }));
    assert!(!agent.halted(), "the operator's release passed on");
    // A relayed stop still engages; a relayed copy of the lifted one does not.
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::of(StopId(9))), ..heartbeat_of_epoch(t, 1) }));
    assert!(!agent.halted(), "a late copy of a lifted stop re-engaged");
    agent.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::of(StopId(10))), ..heartbeat_of_epoch(t, 1) }));
    assert!(agent.halted(), "a relayed stop engages");
}

#[test]
fn a_release_unsigned_by_an_operator_replayed_or_dated_anywhere_never_lifts_a_new_stop() {
    let (mut agent, _d) = setup();
    agent.handle(10.0, &press(1));
    let mallory = vinebank_msg::OperatorSecret::from_seed([1; 32]);
    let unknown = vinebank_msg::StopRelease::sign(samples::TEST_BANK, vec![StopId(1)], 5, 10.0, "mallory", &mallory);
    agent.handle(10.5, &Message::StopRelease(unknown));
    let as_operator = vinebank_msg::StopRelease::sign(samples::TEST_BANK, vec![StopId(1)], 6, 10.0, samples::TEST_OPERATOR, &mallory);
    agent.handle(10.5, &Message::StopRelease(as_operator));
    assert!(agent.halted(), "a release nobody of the bank signed lifted the stop");
    assert!(ignored_line(&agent, 10.5).is_some_and(|l| l.starts_with("2 stop commands ignored")));
    // Dated years ahead or behind: the date orders nothing; the signature and the ids do.
    let mut future = samples::release(&[1], 7);
    future.issued_s = 10.0 + 3.0e8;
    agent.handle(11.0, &Message::StopRelease(future.clone()));
    assert!(agent.halted(), "an altered date breaks the signature");
    agent.handle(11.0, &release(&[1], 7));
    assert!(!agent.halted(), "the operator's release");
    agent.handle(12.0, &press(2));
    agent.handle(12.5, &release(&[1], 7));
    assert!(agent.halted(), "a replayed release lifted the next stop");
    assert!(ignored_line(&agent, 12.5).is_some_and(|l| l.starts_with("3 stop commands ignored")), "a repeat is not counted");
    agent.handle(12.5, &release(&[1], 8));
    assert!(agent.halted(), "a fresh release that does not name the new stop lifted it");
    agent.handle(13.0, &release(&[2], 9));
    assert!(!agent.halted());
    agent.handle(13.5, &press(1));
    assert!(!agent.halted(), "a late copy of a lifted press re-engaged");
    agent.handle(14.0, &press(3));
    assert!(agent.halted(), "the next press stops");
}

#[test]
fn a_restarted_agent_holds_the_arm_as_it_finds_it_until_it_knows_the_stop() {
    // The old process got the arm out and holding a fruit, then died under a stop.
    let (mut old, mut d) = setup();
    let mut t = 0.0;
    numbered(&mut old, t);
    old.handle(t, &assignment(7));
    let target = old.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    while old.phase() != PickPhase::Release && t < 20.0 {
        run_heard(&mut old, &mut d, &mut t, 0.01);
    }
    assert_eq!(d.0.fruit().map(|f| f.state), Some(vinebank_plant::FruitState::Held));
    old.handle(t, &press(1));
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
    // A forged release cannot make it known as free.
    let mut forged = samples::release(&[1], 2);
    forged.signature[0] ^= 1;
    fresh.handle(t, &Message::StopRelease(forged));
    assert_eq!(fresh.stop_latch(), None, "a refused release taught it something");
    // Nor a valid one: it cannot say that no other stop is in force.
    fresh.handle(t, &release(&[1], 3));
    assert_eq!(fresh.stop_latch(), None, "a release taught an agent that knew nothing that no stop is in force");
    run(&mut fresh, &mut d, &mut t, 0.5);
    assert!((d.0.state().tip_position_m - tip).norm() < 0.005, "it moved after a release it could not place");
    // It learns the stop from the coordinator and keeps holding.
    fresh.handle(t, &Message::Heartbeat(Heartbeat { stop: Some(StopLatch::of(StopId(1))), ..heartbeat_of_epoch(t, 1) }));
    run(&mut fresh, &mut d, &mut t, 2.0);
    assert!(fresh.halted());
    assert!((d.0.state().tip_position_m - tip).norm() < 0.005 && fresh.last_command().gripper_closed);
    assert_eq!(d.0.fruit().map(|f| f.state), Some(vinebank_plant::FruitState::Held));
}

#[test]
fn a_hold_before_the_stop_is_known_keeps_the_pressure_it_found_whatever_the_sensor_drifts_to() {
    // The pressure sensor drifts 50 Pa a period: a hold that followed it
    // would ramp the arm's pressure up by 100 kPa in 2 s.
    struct Drifting<'a>(&'a mut PlantDriver, f64);
    impl ArmDriver for Drifting<'_> {
        fn sensors(&mut self) -> vinebank_model::ArmSensors {
            vinebank_model::ArmSensors { pressure_pa: self.0.sensors().pressure_pa + self.1, ..self.0.sensors() }
        }
        fn command(&mut self, cmd: &ArmCommand) {
            self.0.command(cmd);
        }
    }
    let (mut fresh, mut d) = setup();
    let first_pa = d.sensors().pressure_pa + 50.0;
    let mut commanded = Vec::new();
    let mut t = 0.0;
    for _ in 0..2000 {
        t += 0.001;
        let mut drifting = Drifting(&mut d, (commanded.len() + 1) as f64 * 50.0);
        fresh.step(t, 0.001, &mut drifting);
        let cmd = d.1;
        d.0.step(0.001, &cmd);
        commanded.push(cmd.pressure_setpoint_pa);
    }
    assert!(fresh.stop_latch().is_none());
    let (lo, hi) = commanded.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    assert!(hi - lo < 1.0, "the held pressure set point drifted from {lo:.0} to {hi:.0} Pa");
    assert!((commanded[0] - first_pa).abs() < 1.0, "held at the pressure first measured: {} vs {first_pa}", commanded[0]);
}
