//! The platform: when a stop is left, when it is stayed at, and stops of its own.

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
    let PlatformOrder::Leave { stop_next_at_x_m, .. } = orders[0].order else { panic!("a leave order: {:?}", orders[0]) };
    let at = stop_next_at_x_m.expect("a stop inside the window");
    let windows = &c.apple(AppleId(1)).unwrap().windows;
    assert!(
        at < 2.0 && windows.iter().any(|w| at >= w.from_x_m && at <= w.to_x_m - 0.05 - STOP_INSIDE_WINDOW_M + 1e-12),
        "inside one of its windows, short of the configured stop: {at} for {windows:?}"
    );
    assert_eq!(c.stats().stops_added, 1);
    // Greedy keeps the configured motion: no order at all.
    let mut g = coordinator(&[(0, 0.0)]);
    g.params.stop_spacing_m = Some(2.0);
    detect(&mut g, 1, [shift, 1.3, 1.6]);
    g.tick(0.01);
    assert!(!g.drain_outbox().any(|m| matches!(m, Message::PlatformCommand(_))));
}

/// The stay orders in the outbox, as their leases.
fn stays(c: &mut Coordinator) -> Vec<(f64, f64)> {
    c.drain_outbox()
        .filter_map(|m| match m {
            Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Stay { stop_x_m, for_s }, .. }) => Some((stop_x_m, for_s)),
            _ => None,
        })
        .collect()
}

/// A look-ahead coordinator at the stop at x = 0 with `left_s` of its dwell
/// left, one arm working on an apple the next stop would lose.
fn near_the_end_of_a_stop(left_s: f64) -> Coordinator {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.handle(0.0, &Message::PlatformOdometry(samples::odometry(0.0, 0.0, left_s)));
    detect(&mut c, 1, [-0.6, 1.3, 1.6]);
    let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    assert!(closes < 0.45, "the apple is lost by moving to the next stop: {closes}");
    c
}

#[test]
fn lookahead_stays_past_the_dwell_while_moving_on_would_lose_an_apple_and_leaves_once_it_is_picked() {
    let mut c = near_the_end_of_a_stop(2.0);
    c.tick(0.01);
    let out: Vec<Message> = c.drain_outbox().collect();
    let started = out.iter().filter(|m| matches!(m, Message::Assignment(_))).count();
    assert_eq!(started, 1, "started although the dwell has 2 s left of a 7 s pick: the policy stays for it");
    let leases: Vec<&Message> = out.iter().filter(|m| matches!(m, Message::PlatformCommand(_))).collect();
    assert!(
        matches!(leases.as_slice(), [Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Stay { stop_x_m: 0.0, for_s }, .. })] if *for_s == STAY_LEASE_S),
        "a lease at this stop: {leases:?}"
    );
    // Not repeated until the odometry had time to show it taken...
    c.tick(0.5);
    assert!(stays(&mut c).is_empty(), "not before {STAY_RESEND_S} s");
    // ...and repeated if it still does not (a lost order).
    c.handle(1.0, &arm_beat(0, 1.0, None));
    c.tick(0.01 + STAY_RESEND_S + 0.01);
    assert_eq!(stays(&mut c).len(), 1, "renewed");
    // The drive took it: more than the lead left, nothing to order.
    c.handle(1.2, &Message::PlatformOdometry(samples::odometry(1.2, 0.0, STAY_LEASE_S)));
    c.handle(2.5, &arm_beat(0, 2.5, None));
    c.tick(2.5);
    assert!(stays(&mut c).is_empty(), "{STAY_LEASE_S} s left: no order needed yet");
    assert_eq!(c.stats().stays_ordered, 2);
    // Picked: nothing left to lose, the stop is left.
    c.handle(4.0, &report(0, 1, PickResult::Picked));
    c.tick(4.01);
    let orders: Vec<PlatformOrder> =
        c.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p.order) } else { None }).collect();
    assert!(matches!(orders.as_slice(), [PlatformOrder::Leave { .. }]), "{orders:?}");
}

#[test]
fn no_stay_for_a_bank_that_makes_no_progress_nor_for_a_policy_that_keeps_the_configured_dwell() {
    let mut c = near_the_end_of_a_stop(2.0);
    c.tick(0.01);
    assert_eq!(assignments(&mut c).len(), 1);
    // The pick never ends: after the stall time the platform is let go.
    let late = 0.01 + STAY_STALL_S + 0.1;
    c.handle(late, &Message::PlatformOdometry(samples::odometry(late, 0.0, 1.0)));
    c.handle(late, &arm_beat(0, late, None));
    c.handle(late, &working_on(0, Some(1)));
    c.tick(late);
    assert!(c.arms().all(|s| s.workable() && s.work.apple == Some(AppleId(1))), "the arm still works on it");
    assert!(stays(&mut c).is_empty(), "no pick started or ended for {STAY_STALL_S} s");
    // Greedy keeps the configured dwell, however much it leaves behind.
    let mut g = near_the_end_of_a_stop(2.0);
    g.policy = Box::new(GreedySoonest);
    g.tick(0.01);
    g.tick(0.02);
    assert!(stays(&mut g).is_empty());
    // With time enough left, no lease is needed yet.
    let mut early = near_the_end_of_a_stop(30.0);
    early.tick(0.01);
    early.tick(0.02);
    assert!(stays(&mut early).is_empty());
}

#[test]
fn with_nothing_to_wait_for_the_platform_is_sent_as_far_on_as_no_apple_is_passed() {
    let mut c = coordinator(&[(0, -1.0), (1, 1.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    // Seen far ahead, out of every arm's reach here.
    detect(&mut c, 1, [4.0, 1.3, 1.6]);
    let closes = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    c.tick(0.01);
    let orders: Vec<PlatformOrder> =
        c.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p.order) } else { None }).collect();
    let [PlatformOrder::Leave { stop_x_m, stop_next_at_x_m: Some(next) }] = orders.as_slice() else {
        panic!("one leave order with a stop: {orders:?}")
    };
    assert_eq!(*stop_x_m, 0.0);
    assert!(*next > 0.45 + 0.5, "well beyond the configured next stop at 0.45 m: {next}");
    assert!(*next <= closes - 0.05 - STOP_INSIDE_WINDOW_M + 1e-9, "short of the apple's last chance at {closes}: {next}");
    assert_eq!(c.stats().stops_further, 1);
    // An apple nearer (still out of reach here) holds the stop back to its last chance.
    let mut d = coordinator(&[(0, -1.0), (1, 1.0)]);
    d.policy = Box::new(crate::policy::LookAhead);
    detect(&mut d, 1, [4.0, 1.3, 1.6]);
    detect(&mut d, 2, [3.0, 1.3, 1.6]);
    let near_closes = d.apple(AppleId(2)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    assert!(near_closes < closes);
    d.tick(0.01);
    let orders: Vec<PlatformOrder> =
        d.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p.order) } else { None }).collect();
    let [PlatformOrder::Leave { stop_next_at_x_m: Some(next_d), .. }] = orders.as_slice() else {
        panic!("one leave order with a stop: {orders:?}")
    };
    assert!(*next_d < *next && *next_d <= near_closes - 0.05 + 1e-9, "{next_d} for an apple lost at {near_closes}");
}

#[test]
fn lookahead_hops_a_short_way_on_when_an_arm_stands_without_work_and_a_full_move_would_lose_an_apple() {
    // Arm 0 picks an apple whose last window closes 0.4 m on (short of the
    // next stop at 0.45 m); arm 1, 5 m on, has nothing in reach.
    let mut c = coordinator(&[(0, 0.0), (1, 5.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    let probe = windows_for_all(&c.params.arms, &Vector3::new(0.0, 1.3, 1.6));
    let closes = probe.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    detect(&mut c, 1, [0.4 - closes, 1.3, 1.6]);
    let last = c.apple(AppleId(1)).unwrap().windows.iter().map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    let arm_1_passed = c.apple(AppleId(1)).unwrap().windows.iter().all(|w| w.arm == ArmId(0) || w.to_x_m < 0.0);
    assert!((last - 0.4).abs() < 1e-9 && arm_1_passed, "{last}");
    c.tick(0.01);
    let out: Vec<Message> = c.drain_outbox().collect();
    assert_eq!(out.iter().filter(|m| matches!(m, Message::Assignment(a) if a.arm == ArmId(0))).count(), 1);
    let leaves: Vec<Option<f64>> = out
        .iter()
        .filter_map(|m| match m {
            Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Leave { stop_next_at_x_m, .. }, .. }) => {
                Some(*stop_next_at_x_m)
            }
            _ => None,
        })
        .collect();
    // As far as keeps the running pick's apple in its window with a pick's margin.
    let hop_to = 0.4 - c.params.min_window_left_m - STOP_INSIDE_WINDOW_M;
    assert_eq!(leaves.len(), 1, "{out:?}");
    assert!(leaves[0].is_some_and(|at| (at - hop_to).abs() < 1e-9), "{leaves:?}, expected {hop_to}");
    assert_eq!(c.stats().hops, 1);
    // With every arm at work, it stays for the apple instead.
    let mut busy = coordinator(&[(0, 0.0)]);
    busy.policy = Box::new(crate::policy::LookAhead);
    detect(&mut busy, 1, [0.4 - closes, 1.3, 1.6]);
    busy.tick(0.01);
    assert!(
        !busy.drain_outbox().any(|m| matches!(m, Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Leave { .. }, .. })))
    );
    assert_eq!(busy.stats().hops, 0);
}
