//! The conformance suite: written once, run against every transport.
//!
//! A transport's test module implements [`Harness`] (how to make endpoints
//! that can reach each other, and how to wait until what was sent has
//! arrived) and calls [`run_all`]. Each case panics with a message on failure.

use crate::{LivelinessEvent, PayloadFormat, Peer, Received, Transport};
use std::time::Duration;
use vinebank_msg::{ArmId, Topic, TopicFilter, TopicKind};

/// What the suite needs from a transport under test.
pub trait Harness {
    /// The endpoint type.
    type Endpoint: Transport;
    /// A new endpoint connected to every other endpoint of this harness.
    fn endpoint(&mut self) -> Self::Endpoint;
    /// Waits (by observation, never by sleeping a fixed time) until messages
    /// and liveliness changes already sent have reached these endpoints.
    fn settle(&mut self, endpoints: &mut [&mut Self::Endpoint]);
}

/// Runs every case, each on a fresh harness.
pub fn run_all<H: Harness>(make: &mut dyn FnMut() -> H) {
    delivers_to_matching_subscribers(&mut make());
    per_arm_filters_select_one_arm(&mut make());
    keeps_publication_order(&mut make());
    unsubscribe_stops_delivery(&mut make());
    payload_bytes_arrive_unchanged(&mut make());
    liveliness_reports_present_and_departed_peers(&mut make());
    a_dropped_endpoint_is_gone(&mut make());
    json_payloads_arrive_marked_as_json(&mut make());
    wait_reports_waiting_traffic(&mut make());
    status_queries_get_the_latest_answer(&mut make());
    an_endpoint_that_hears_only_others_misses_its_own(&mut make());
}

fn state(arm: u16) -> Topic {
    Topic::arm(TopicKind::ArmState, ArmId(arm))
}

fn drain<E: Transport>(e: &mut E, sub: crate::SubscriptionId) -> Vec<Received> {
    let mut out = Vec::new();
    e.poll(sub, &mut out).expect("poll");
    out
}

/// A publication reaches every subscriber whose filter matches, and no other.
pub fn delivers_to_matching_subscribers<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut a = h.endpoint();
    let mut b = h.endpoint();
    let sa = a.subscribe(TopicFilter::all(TopicKind::ArmState)).expect("subscribe");
    let sb = b.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut a, &mut b]);
    publisher.publish(&state(1), b"hello").expect("publish");
    let outcome = Topic::arm(TopicKind::ArmOutcome, ArmId(1));
    publisher.publish(&outcome, b"done").expect("publish");
    h.settle(&mut [&mut publisher, &mut a, &mut b]);
    let got_a = drain(&mut a, sa);
    let got_b = drain(&mut b, sb);
    assert_eq!(got_a, vec![Received::postcard(state(1), b"hello".to_vec())], "state subscriber");
    assert_eq!(got_b, vec![Received::postcard(outcome, b"done".to_vec())], "outcome subscriber");
}

/// A per-arm filter receives that arm only.
pub fn per_arm_filters_select_one_arm<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::arm(TopicKind::ArmState, ArmId(2))).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    for arm in 0..4 {
        publisher.publish(&state(arm), &[arm as u8]).expect("publish");
    }
    h.settle(&mut [&mut publisher, &mut sub]);
    let got = drain(&mut sub, s);
    assert_eq!(got.len(), 1, "one arm's messages only: {got:?}");
    assert_eq!(got[0].topic, state(2));
    assert_eq!(got[0].payload, vec![2]);
}

/// One publisher's messages on one topic arrive in order, none lost.
pub fn keeps_publication_order<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::all(TopicKind::ArmState)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    for i in 0u32..200 {
        publisher.publish(&state(0), &i.to_le_bytes()).expect("publish");
    }
    let mut got = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut publisher, &mut sub]);
        got.extend(drain(&mut sub, s));
        if got.len() >= 200 {
            break;
        }
    }
    let seq: Vec<u32> = got.iter().map(|r| u32::from_le_bytes(r.payload[..4].try_into().expect("4 bytes"))).collect();
    assert_eq!(seq, (0..200).collect::<Vec<_>>(), "order or completeness broken");
}

/// After unsubscribing nothing more arrives.
pub fn unsubscribe_stops_delivery<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::all(TopicKind::Detections)).expect("subscribe");
    let keep = sub.subscribe(TopicFilter::all(TopicKind::Platform)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    sub.unsubscribe(s).expect("unsubscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    publisher.publish(&Topic::bank(TopicKind::Detections), b"x").expect("publish");
    publisher.publish(&Topic::bank(TopicKind::Platform), b"y").expect("publish");
    h.settle(&mut [&mut publisher, &mut sub]);
    assert!(sub.poll(s, &mut Vec::new()).is_err(), "polling a removed subscription must fail");
    assert_eq!(drain(&mut sub, keep).len(), 1, "the other subscription still works");
}

/// Arbitrary bytes (including empty and large) arrive unchanged.
pub fn payload_bytes_arrive_unchanged<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::all(TopicKind::Estop)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    let big: Vec<u8> = (0..65_536u32).map(|i| (i * 31 % 251) as u8).collect();
    let payloads: Vec<Vec<u8>> = vec![Vec::new(), vec![0, 255, 0], big];
    for p in &payloads {
        publisher.publish(&Topic::bank(TopicKind::Estop), p).expect("publish");
    }
    let mut got = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut publisher, &mut sub]);
        got.extend(drain(&mut sub, s));
        if got.len() >= payloads.len() {
            break;
        }
    }
    let bytes: Vec<Vec<u8>> = got.into_iter().map(|r| r.payload).collect();
    assert_eq!(bytes, payloads);
}

/// A watcher sees peers that were alive before it looked, and later changes.
pub fn liveliness_reports_present_and_departed_peers<H: Harness>(h: &mut H) {
    let mut arm = h.endpoint();
    let mut watcher = h.endpoint();
    arm.declare_alive(Peer::Arm(ArmId(4))).expect("declare");
    h.settle(&mut [&mut arm, &mut watcher]);
    watcher.watch_liveliness().expect("watch");
    h.settle(&mut [&mut arm, &mut watcher]);
    let mut ev = Vec::new();
    watcher.poll_liveliness(&mut ev).expect("poll");
    assert!(ev.contains(&LivelinessEvent::Alive(Peer::Arm(ArmId(4)))), "present peer not reported: {ev:?}");
    arm.declare_alive(Peer::Coordinator).expect("declare");
    arm.undeclare_alive(Peer::Arm(ArmId(4))).expect("undeclare");
    let mut ev = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut arm, &mut watcher]);
        watcher.poll_liveliness(&mut ev).expect("poll");
        if ev.contains(&LivelinessEvent::Gone(Peer::Arm(ArmId(4)))) && ev.contains(&LivelinessEvent::Alive(Peer::Coordinator)) {
            break;
        }
    }
    assert!(ev.contains(&LivelinessEvent::Alive(Peer::Coordinator)), "{ev:?}");
    assert!(ev.contains(&LivelinessEvent::Gone(Peer::Arm(ArmId(4)))), "{ev:?}");
}

/// Dropping an endpoint (a process dying) withdraws its tokens.
pub fn a_dropped_endpoint_is_gone<H: Harness>(h: &mut H) {
    let mut arm = h.endpoint();
    let mut watcher = h.endpoint();
    watcher.watch_liveliness().expect("watch");
    arm.declare_alive(Peer::Arm(ArmId(7))).expect("declare");
    h.settle(&mut [&mut arm, &mut watcher]);
    drop(arm);
    let mut ev = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut watcher]);
        watcher.poll_liveliness(&mut ev).expect("poll");
        if ev.contains(&LivelinessEvent::Gone(Peer::Arm(ArmId(7)))) {
            break;
        }
    }
    assert!(ev.contains(&LivelinessEvent::Gone(Peer::Arm(ArmId(7)))), "{ev:?}");
}

/// A payload published as JSON arrives marked as JSON; the default is postcard.
pub fn json_payloads_arrive_marked_as_json<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::all(TopicKind::Detections)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    let topic = Topic::bank(TopicKind::Detections);
    publisher.publish_as(&topic, br#"[{"id":1,"x":0,"y":1,"z":1}]"#, PayloadFormat::Json).expect("publish");
    publisher.publish(&topic, &[1, 2]).expect("publish");
    let mut got = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut publisher, &mut sub]);
        got.extend(drain(&mut sub, s));
        if got.len() >= 2 {
            break;
        }
    }
    let formats: Vec<PayloadFormat> = got.iter().map(|r| r.format).collect();
    assert_eq!(formats, vec![PayloadFormat::Json, PayloadFormat::Postcard], "{got:?}");
}

/// `wait` says whether traffic is waiting, and polling empties it.
pub fn wait_reports_waiting_traffic<H: Harness>(h: &mut H) {
    let mut publisher = h.endpoint();
    let mut sub = h.endpoint();
    let s = sub.subscribe(TopicFilter::all(TopicKind::Platform)).expect("subscribe");
    h.settle(&mut [&mut publisher, &mut sub]);
    assert!(!sub.wait(Duration::from_millis(20)).expect("wait"), "nothing was sent");
    publisher.publish(&Topic::bank(TopicKind::Platform), b"odo").expect("publish");
    h.settle(&mut [&mut publisher, &mut sub]);
    assert!(sub.wait(Duration::from_secs(5)).expect("wait"), "the message never came");
    assert_eq!(drain(&mut sub, s).len(), 1);
    assert!(!sub.wait(Duration::from_millis(20)).expect("wait"), "polled: nothing waits any more");
}

/// A status query gets the latest answer set, and nothing once the server is gone.
pub fn status_queries_get_the_latest_answer<H: Harness>(h: &mut H) {
    let mut arm = h.endpoint();
    let mut asker = h.endpoint();
    let peer = Peer::Arm(ArmId(3));
    assert_eq!(asker.query_status(peer, Duration::from_millis(100)).expect("query"), None, "nobody serves yet");
    arm.serve_status(peer, br#"{"v":1}"#.to_vec()).expect("serve");
    h.settle(&mut [&mut arm, &mut asker]);
    arm.serve_status(peer, br#"{"v":2}"#.to_vec()).expect("serve");
    let got = asker.query_status(peer, Duration::from_secs(5)).expect("query");
    assert_eq!(got.as_deref(), Some(&br#"{"v":2}"#[..]), "the latest answer");
    assert_eq!(asker.query_status(Peer::Coordinator, Duration::from_millis(100)).expect("query"), None, "another peer's status");
    drop(arm);
    h.settle(&mut [&mut asker]);
    assert_eq!(asker.query_status(peer, Duration::from_millis(200)).expect("query"), None, "the server is gone");
}

/// After `hear_only_others`, an endpoint hears others but not itself.
pub fn an_endpoint_that_hears_only_others_misses_its_own<H: Harness>(h: &mut H) {
    let mut gateway = h.endpoint();
    let mut other = h.endpoint();
    gateway.hear_only_others().expect("hear only others");
    let s = gateway.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).expect("subscribe");
    h.settle(&mut [&mut gateway, &mut other]);
    let topic = Topic::arm(TopicKind::ArmOutcome, ArmId(2));
    gateway.publish(&topic, b"mine").expect("publish");
    other.publish(&topic, b"theirs").expect("publish");
    let mut got = Vec::new();
    for _ in 0..50 {
        h.settle(&mut [&mut gateway, &mut other]);
        got.extend(drain(&mut gateway, s));
        if !got.is_empty() {
            break;
        }
    }
    h.settle(&mut [&mut gateway, &mut other]);
    got.extend(drain(&mut gateway, s));
    let payloads: Vec<&[u8]> = got.iter().map(|r| r.payload.as_slice()).collect();
    assert_eq!(payloads, vec![&b"theirs"[..]], "only the other's");
}
