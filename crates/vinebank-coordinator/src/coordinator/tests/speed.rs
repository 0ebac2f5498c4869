//! The continuous platform's speed, planned with the picks.

use super::*;

/// A look-ahead coordinator on a continuous platform driving at 0.25 m/s.
fn continuous(arms: &[(u16, f64)]) -> Coordinator {
    let mut c = coordinator(arms);
    c.policy = Box::new(crate::policy::LookAhead);
    c.params.stop_spacing_m = None;
    c.handle(0.0, &Message::PlatformOdometry(PlatformOdometry { time_s: 0.0, x_m: 0.0, speed_mps: 0.25, stop_left_s: 0.0 }));
    c
}

/// The speed orders in the outbox.
fn speed_orders(c: &mut Coordinator) -> Vec<f64> {
    c.drain_outbox()
        .filter_map(|m| match m {
            Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Speed { max_speed_mps, for_s }, .. }) => {
                assert!(for_s > 0.0 && for_s <= vinebank_msg::coordinator_to_platform::MAX_LEASE_S);
                Some(max_speed_mps)
            }
            _ => None,
        })
        .collect()
}

#[test]
fn with_nothing_ahead_the_platform_keeps_its_configured_speed() {
    let mut c = continuous(&[(0, 0.0)]);
    c.tick(0.01);
    assert_eq!(speed_orders(&mut c), vec![0.25]);
}

#[test]
fn more_fruit_in_reach_slows_the_platform_more_and_a_pick_started_keeps_it_in_reach() {
    let mut c = continuous(&[(0, 0.0)]);
    let one = c.speed_plan_mps(0.0);
    detect(&mut c, 1, [0.0, 1.3, 1.6]);
    let with_one = c.speed_plan_mps(0.0);
    for id in 2..6 {
        detect(&mut c, id, [0.05 * f64::from(id), 1.3, 1.4 + 0.1 * f64::from(id)]);
    }
    let with_five = c.speed_plan_mps(0.0);
    assert_eq!(one, 0.25, "nothing to pick: the configured speed");
    assert!(with_one < 0.25 && with_five < with_one, "{with_one} then {with_five}");
    // One arm needs five cycles for five apples: the last of them must
    // still be in reach after 5 x 7 s.
    let last_closes =
        (1..6).flat_map(|id| c.apple(AppleId(id)).unwrap().windows.clone()).map(|w| w.to_x_m).fold(f64::NEG_INFINITY, f64::max);
    assert!(with_five * 35.0 <= last_closes, "{with_five} m/s for 35 s passes {last_closes}");
    // The order goes out, and the picks are planned at that speed: a pick
    // starts though its window is shorter than 7 s at the configured 0.25 m/s.
    c.tick(0.01);
    let out: Vec<Message> = c.drain_outbox().collect();
    assert!(out.iter().any(|m| matches!(m, Message::Assignment(_))), "{out:?}");
    let ordered: Vec<f64> = out
        .iter()
        .filter_map(|m| {
            if let Message::PlatformCommand(PlatformCommand { order: PlatformOrder::Speed { max_speed_mps, .. }, .. }) = m {
                Some(*max_speed_mps)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(ordered.len(), 1, "{out:?}");
    assert!(ordered[0] <= with_five + 1e-12);
    assert_eq!(c.stats().speed_orders, 1);
}

#[test]
fn the_speed_never_drops_below_its_floor_nor_is_planned_at_a_stop_and_go_platform_or_for_greedy() {
    let mut c = continuous(&[(0, 0.0)]);
    // Many apples about to leave the only arm's reach.
    for id in 1..40 {
        detect(&mut c, id, [-0.5 + 0.01 * f64::from(id), 1.3, 1.6]);
    }
    let v = c.speed_plan_mps(0.0);
    assert!((v - 0.25 * crate::tuning::SPEED_FLOOR_SHARE).abs() < 1e-12, "{v}");
    let mut g = continuous(&[(0, 0.0)]);
    g.policy = Box::new(GreedySoonest);
    detect(&mut g, 1, [0.0, 1.3, 1.6]);
    g.tick(0.01);
    assert!(speed_orders(&mut g).is_empty(), "greedy keeps the configured motion");
    let mut s = coordinator(&[(0, 0.0)]);
    s.policy = Box::new(crate::policy::LookAhead);
    detect(&mut s, 1, [0.0, 1.3, 1.6]);
    s.tick(0.01);
    assert!(speed_orders(&mut s).is_empty(), "stop-and-go: no speed plan");
}

#[test]
fn an_unchanged_speed_is_ordered_again_only_to_renew_its_lease() {
    let mut c = continuous(&[(0, 0.0)]);
    c.tick(0.01);
    assert_eq!(speed_orders(&mut c).len(), 1);
    c.tick(0.3);
    c.tick(0.6);
    assert!(speed_orders(&mut c).is_empty(), "unchanged, lease fresh");
    c.tick(1.02);
    assert_eq!(speed_orders(&mut c).len(), 1, "renewed after {} s", crate::tuning::SPEED_RESEND_S);
}
