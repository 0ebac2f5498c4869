//! Odometry taken only inside its window, and the hold on stale odometry.

use super::*;

fn odometry(time_s: f64, x_m: f64) -> Message {
    Message::PlatformOdometry(samples::odometry(time_s, x_m, f64::INFINITY))
}

#[test]
fn odometry_dated_ahead_or_older_than_the_one_held_is_refused_and_counted() {
    let (mut agent, _) = setup();
    agent.handle(10.0, &odometry(10.0, 1.0));
    assert_eq!(agent.platform_x_m(10.0), 1.0);
    // A minute ahead (used, it would be extrapolated backwards and hide the real ones).
    agent.handle(10.01, &odometry(70.0, 9.0));
    // Older than the one held (a late or replayed message).
    agent.handle(10.02, &odometry(9.0, 5.0));
    assert_eq!(agent.platform_x_m(10.02), 1.0, "neither was taken");
    agent.handle(10.03, &odometry(10.03, 1.1));
    assert_eq!(agent.platform_x_m(10.03), 1.1, "the next real one is");
    assert_eq!(agent.status_report(10.03, LoopTiming::default()).refused_odometry, 2);
}

#[test]
fn with_stale_odometry_a_pick_without_its_fruit_is_aborted_and_no_work_taken() {
    let (agent, mut d) = setup();
    let mut params = agent.params().clone();
    params.odometry_stale_s = 1.0;
    let mut agent = Agent::new(params);
    let mut t = 0.0;
    agent.handle(t, &odometry(t, 0.0));
    numbered(&mut agent, t);
    agent.handle(t, &assignment(1));
    assert_eq!(agent.current_apple(), Some(AppleId(1)));
    // The odometry stops; the coordinator goes on.
    let mut msgs = Vec::new();
    for _ in 0..6 {
        agent.handle(t, &coordinator_heartbeat(t));
        msgs.extend(run(&mut agent, &mut d, &mut t, 0.5));
    }
    let r = reports(&msgs);
    assert!(r.len() == 1 && matches!(&r[0].result, PickResult::Failed(_)), "the pick was aborted: {r:?}");
    let status = agent.status_report(t, LoopTiming::default());
    assert!(status.faults.iter().any(|f| f.starts_with("odometry")), "{:?}", status.faults);
    agent.handle(t, &Message::Assignment(Assignment { seq: 2, ..samples::assignment(ARM.0, 2, APPLE_WORLD) }));
    let r = reports(&agent.drain_outbox().collect::<Vec<_>>());
    assert!(matches!(&r[0].result, PickResult::Failed(w) if w.contains("odometry")), "{r:?}");
    // Odometry again: work again.
    agent.handle(t, &odometry(t, 0.0));
    agent.handle(t, &Message::Assignment(Assignment { seq: 3, ..samples::assignment(ARM.0, 3, APPLE_WORLD) }));
    assert_eq!(agent.current_apple(), Some(AppleId(3)));
}
