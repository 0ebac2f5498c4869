//! The motion plan stops when the odometry is lost or the drive does not
//! follow its orders, says why, and takes up again when both are back.

use super::*;

fn platform_orders(c: &mut Coordinator) -> Vec<PlatformOrder> {
    c.drain_outbox().filter_map(|m| if let Message::PlatformCommand(p) = m { Some(p.order) } else { None }).collect()
}

fn odometry_at(t: f64, x_m: f64, speed_mps: f64, stop_left_s: f64) -> Message {
    Message::PlatformOdometry(PlatformOdometry { time_s: t, x_m, speed_mps, stop_left_s })
}

#[test]
fn lost_odometry_stops_the_motion_plan_and_says_so_until_it_is_back() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.odometry_lost_s = 1.0;
    // 2 s of dwell left, an apple the next stop would lose: a stay lease.
    c.handle(0.0, &odometry_at(0.0, 0.0, 0.0, 2.0));
    detect(&mut c, 1, [-0.6, 1.3, 1.6]);
    c.tick(0.01);
    assert!(platform_orders(&mut c).iter().any(|o| matches!(o, PlatformOrder::Stay { .. })), "a stay while it sees the platform");
    assert_eq!(c.motion_off(), None);
    // No odometry since: a stay would be due again, none goes out.
    c.handle(1.5, &arm_beat(0, 1.5, None));
    c.tick(1.5);
    let why = c.motion_off().expect("the motion plan stopped").to_owned();
    assert!(why.contains("no odometry for 1.5 s"), "{why}");
    assert!(platform_orders(&mut c).is_empty(), "no order to a platform it cannot see");
    assert_eq!(c.status_report(1.5).motion.as_deref(), Some(why.as_str()), "the status says why");
    assert_eq!(c.stats().motion_planning_stopped, 1);
    c.tick(1.7);
    assert_eq!(c.stats().motion_planning_stopped, 1, "counted once while it lasts");
    // Back: planned again (the stay is renewed).
    c.handle(1.8, &odometry_at(1.8, 0.0, 0.0, 0.3));
    c.tick(1.81);
    assert_eq!(c.motion_off(), None);
    assert!(platform_orders(&mut c).iter().any(|o| matches!(o, PlatformOrder::Stay { .. })), "planned again");
}

#[test]
fn a_drive_that_does_not_leave_its_stop_when_told_gets_no_more_orders_until_it_moves() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.odometry_lost_s = 1.0;
    c.tick(0.01);
    assert!(matches!(platform_orders(&mut c).as_slice(), [PlatformOrder::Leave { .. }]), "nothing to pick here: leave");
    // The odometry keeps saying it stands there.
    let mut t = 0.0;
    while t < 3.0 {
        t += 0.25;
        c.handle(t, &odometry_at(t, 0.0, 0.0, 50.0));
        c.tick(t);
    }
    assert_eq!(c.motion_off(), None, "repeated, not yet given up on");
    platform_orders(&mut c);
    t += 0.25;
    c.handle(t, &odometry_at(t, 0.0, 0.0, 50.0));
    c.tick(t);
    let why = c.motion_off().expect("given up on").to_owned();
    assert!(why.contains("not left the stop at 0.00 m"), "{why}");
    for _ in 0..8 {
        t += 0.25;
        c.handle(t, &odometry_at(t, 0.0, 0.0, 50.0));
        c.tick(t);
    }
    assert!(platform_orders(&mut c).is_empty(), "no more orders, the leave not repeated");
    assert!(c.motion_off().is_some_and(|w| w.contains("did not leave")), "{:?}", c.motion_off());
    // It drives: planned again.
    t += 0.25;
    c.handle(t, &odometry_at(t, 0.05, 0.25, 0.0));
    c.tick(t);
    assert_eq!(c.motion_off(), None);
    assert_eq!(c.stats().motion_planning_stopped, 1);
}

#[test]
fn a_drive_that_runs_over_its_speed_cap_gets_no_more_speed_orders() {
    let mut c = coordinator(&[(0, 0.0)]);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.stop_spacing_m = None;
    c.params.odometry_lost_s = 1.0;
    c.handle(0.0, &odometry_at(0.0, 0.0, 0.25, 0.0));
    // Fruit ahead: the plan slows the platform below its 0.25 m/s.
    for i in 0..6u32 {
        detect(&mut c, i + 1, [0.1 * f64::from(i), 1.3, 1.6]);
    }
    c.tick(0.01);
    let caps: Vec<f64> = platform_orders(&mut c)
        .iter()
        .filter_map(|o| if let PlatformOrder::Speed { max_speed_mps, .. } = o { Some(*max_speed_mps) } else { None })
        .collect();
    let cap = *caps.first().expect("a speed order");
    assert!(cap < 0.25, "slowed for the fruit: {cap}");
    // The drive keeps 0.25 m/s regardless.
    let mut t = 0.01;
    let mut x = 0.0;
    for _ in 0..20 {
        t += 0.2;
        x += 0.25 * 0.2;
        c.handle(t, &odometry_at(t, x, 0.25, 0.0));
        c.tick(t);
    }
    let why = c.motion_off().expect("given up on").to_owned();
    assert!(why.contains("over the ordered"), "{why}");
    platform_orders(&mut c);
    for _ in 0..10 {
        t += 0.2;
        x += 0.25 * 0.2;
        c.handle(t, &odometry_at(t, x, 0.25, 0.0));
        c.tick(t);
    }
    assert!(platform_orders(&mut c).iter().all(|o| !matches!(o, PlatformOrder::Speed { .. })), "no speed orders while off");
}
