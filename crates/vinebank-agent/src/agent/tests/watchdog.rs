//! The coordinator watchdog.

use super::*;

#[test]
fn the_watchdog_aborts_a_pick_and_holds_the_arm_until_heartbeats_return() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(1));
    run(&mut agent, &mut d, &mut t, 1.9);
    assert!(!agent.watchdog_tripped(), "within the watchdog time");
    let msgs = run(&mut agent, &mut d, &mut t, 15.0);
    assert!(agent.watchdog_tripped());
    let r = reports(&msgs);
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(matches!(&r[0].result, PickResult::Failed(_)), "{r:?}");
    assert_eq!(agent.phase(), PickPhase::Idle, "retracted and idle");
    assert!(d.0.state().length_m < 0.35, "held retracted: {} m", d.0.state().length_m);
    let report = agent.status_report(t, LoopTiming::default());
    assert!(report.watchdog_tripped && report.faults.iter().any(|f| f.contains("coordinator")), "{report:?}");
    assert_eq!(report.watchdog_trips, 1, "tripped once, however long it held");
    agent.handle(t, &coordinator_heartbeat(t));
    assert!(!agent.watchdog_tripped());
    assert_eq!(agent.status_report(t, LoopTiming::default()).watchdog_trips, 1, "the count stays once heartbeats return");
    agent.handle(t, &assignment(3));
    assert_eq!(agent.current_apple(), Some(AppleId(3)), "work again once the coordinator is back");
}

#[test]
fn an_assignment_after_the_watchdog_tripped_is_the_coordinator_back_and_is_taken() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    run(&mut agent, &mut d, &mut t, 3.0);
    assert!(agent.watchdog_tripped());
    // A healed partition: the coordinator's assignment may come before its next heartbeat.
    agent.handle(t, &assignment(2));
    assert!(!agent.watchdog_tripped(), "the coordinator was heard");
    assert_eq!(agent.current_apple(), Some(AppleId(2)));
    assert!(reports(&agent.drain_outbox().collect::<Vec<_>>()).is_empty(), "no refusal to count against the apple");
    run(&mut agent, &mut d, &mut t, 2.5);
    assert!(agent.watchdog_tripped(), "and watched again from that assignment on");
}

#[test]
fn no_pick_is_taken_before_the_first_heartbeat_and_one_taken_after_is_watched() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    // The coordinator's first heartbeat is still on its way: the agent does
    // not know where its numbering stands (this could be a replay of its
    // predecessor's work), so it starts nothing and says nothing.
    agent.handle(t, &assignment(1));
    assert_eq!(agent.current_apple(), None);
    assert!(agent.drain_outbox().all(|m| !matches!(m, Message::PickReport(_))));
    assert_eq!(agent.status_report(t, LoopTiming::default()).refused_assignments, 1);
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(1)); // sent again by the coordinator, which saw the arm idle without it
    assert_eq!(agent.current_apple(), Some(AppleId(1)));
    let msgs = run(&mut agent, &mut d, &mut t, 15.0);
    assert!(agent.watchdog_tripped(), "no heartbeat ever came: the arm must hold");
    let r = reports(&msgs);
    assert!(r.len() == 1 && matches!(&r[0].result, PickResult::Failed(_)), "aborted: {r:?}");
    assert!(d.0.state().length_m < 0.35, "held retracted: {} m", d.0.state().length_m);
}

#[test]
fn the_watchdog_lets_a_pick_holding_an_apple_finish() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    agent.handle(t, &coordinator_heartbeat(t));
    agent.handle(t, &assignment(7));
    let target = agent.world_to_arm(&Vector3::from(APPLE_WORLD), t);
    d.0.place_fruit(Fruit::on_tree(target, 0.2));
    let mut msgs = Vec::new();
    // Keep the coordinator alive until the gripper holds the apple.
    while agent.phase() != PickPhase::Detach && t < 20.0 {
        agent.handle(t, &coordinator_heartbeat(t));
        msgs.extend(run(&mut agent, &mut d, &mut t, 0.01));
    }
    assert_eq!(agent.phase(), PickPhase::Detach);
    msgs.extend(run(&mut agent, &mut d, &mut t, 20.0));
    assert!(agent.watchdog_tripped());
    let r = reports(&msgs);
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].result, PickResult::Picked, "the held apple reaches the catcher");
}

#[test]
fn an_agent_that_never_heard_a_coordinator_does_not_trip() {
    let (mut agent, mut d) = setup();
    let mut t = 0.0;
    run(&mut agent, &mut d, &mut t, 5.0);
    assert!(!agent.watchdog_tripped());
}
