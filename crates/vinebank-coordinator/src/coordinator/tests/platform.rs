//! The platform: when a stop is left, and stops of its own.

use super::*;

#[test]
fn a_fruit_in_the_gripper_does_not_keep_the_platform_at_its_stop() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    detect(&mut c, 1, [-0.6, 1.3, 1.6]);
    let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    assert!(closes > 0.05 && closes < 0.45, "the apple is lost by moving to the next stop: {closes}");
    let leave_orders = |c: &mut Coordinator| c.drain_outbox().filter(|m| matches!(m, Message::PlatformCommand(_))).count();
    c.tick(0.01);
    assert_eq!(assignments(&mut c).len(), 1);
    let status = |phase| Message::ArmStatus(ArmStatus::synthetic(ArmId(0), 0.1, phase, Some(AppleId(1))));
    // The arm's last status from its previous pick (fruit in the gripper)
    // says nothing of this one.
    c.handle(0.05, &Message::ArmStatus(ArmStatus::synthetic(ArmId(0), 0.05, ArmPhase::Release, Some(AppleId(99)))));
    c.tick(0.06);
    assert_eq!(leave_orders(&mut c), 0, "a stale status of the last pick: stay");
    c.handle(0.1, &status(ArmPhase::Extend));
    c.tick(0.11);
    assert_eq!(leave_orders(&mut c), 0, "growing to an apple the next stop would lose: stay");
    c.handle(0.2, &status(ArmPhase::Grasp));
    c.tick(0.21);
    assert_eq!(leave_orders(&mut c), 0, "still on the tree");
    c.handle(0.3, &status(ArmPhase::Detach));
    c.tick(0.31);
    assert_eq!(leave_orders(&mut c), 1, "held: moving on loses nothing");
}

#[test]
fn no_pick_starts_at_a_stop_the_platform_was_just_told_to_leave_that_its_window_would_not_outlast() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.tick(0.01);
    let leave = c.drain_outbox().filter(|m| matches!(m, Message::PlatformCommand(_))).count();
    assert_eq!(leave, 1, "nothing to pick here: leave");
    // An apple seen before the odometry says the platform has started.
    detect(&mut c, 1, [-0.6, 1.3, 1.6]);
    let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    assert!(closes > 0.05 && closes < 0.45, "its window closes short of the next stop: {closes}");
    c.tick(0.02);
    assert!(assignments(&mut c).is_empty(), "the platform is leaving: the pick would be carried out of reach");
    // Had the platform stayed, it would have been started.
    let mut stay = coordinator(&[(0, 0.0)]);
    detect(&mut stay, 1, [-0.6, 1.3, 1.6]);
    stay.tick(0.02);
    assert_eq!(assignments(&mut stay).len(), 1);
}

#[test]
fn an_apple_whose_only_window_lies_between_two_stops_gets_a_stop_of_its_own() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.stop_spacing_m = Some(2.0);
    // Where the window of an apple at x = 0 lies, to shift it between the stops at 0 and 2 m.
    let probe = windows_for_all(&c.params.arms, &Vector3::new(0.0, 1.3, 1.6));
    let (from, to) = (probe[0].from_x_m, probe[0].to_x_m);
    assert!(to - from < 1.6, "the window must fit between two stops: {from}..{to}");
    let shift = 0.3 - from;
    detect(&mut c, 1, [shift, 1.3, 1.6]);
    let w = c.apple(AppleId(1)).unwrap().windows[0];
    assert!(w.from_x_m > 0.0 && !w.holds_a_later_stop(0.0, 2.0, 0.05), "{w:?}");
    c.tick(0.01);
    let orders: Vec<PlatformCommand> =
        c.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p) } else { None }).collect();
    assert_eq!(orders.len(), 1, "nothing to do here: leave");
    let at = orders[0].stop_next_at_x_m.expect("a stop inside the window");
    assert!(at > w.from_x_m && at <= w.from_x_m + STOP_INSIDE_WINDOW_M + 1e-12 && at < 2.0, "{at} for {w:?}");
    assert_eq!(c.stats().stops_added, 1);
    // Greedy keeps the configured motion: no order at all.
    let mut g = coordinator(&[(0, 0.0)]);
    g.params.stop_spacing_m = Some(2.0);
    detect(&mut g, 1, [shift, 1.3, 1.6]);
    g.tick(0.01);
    assert!(!g.drain_outbox().any(|m| matches!(m, Message::PlatformCommand(_))));
}
