//! The transport's tests: the conformance suite over loopback sessions, and
//! the status, wake, encoding, liveliness-key and foreign-key behaviour of
//! their own.

use super::bus::format_of;
use super::liveness::peer_of;
use super::*;
use crate::config::{free_port, loopback_config};
use std::sync::atomic::Ordering;
use vinebank_msg::{ArmId, TopicKind};
use vinebank_transport::conformance::{self, Harness};

/// Sessions on loopback, each listening on a free port and connected to
/// every earlier one (peers do not relay since Zenoh 1.9: a full mesh).
struct Loopback {
    ports: Vec<u16>,
    bank: String,
}

impl Harness for Loopback {
    type Endpoint = ZenohTransport;
    fn endpoint(&mut self) -> ZenohTransport {
        let port = free_port().expect("free port");
        let t = ZenohTransport::open(loopback_config(port, &self.ports).expect("config"), &self.bank).expect("open");
        self.ports.push(port);
        t
    }
    fn settle(&mut self, endpoints: &mut [&mut ZenohTransport]) {
        if endpoints.len() == 1 {
            // Nobody to meet: give a departure or late sample time to arrive.
            let _ = endpoints[0].wait(Duration::from_millis(200));
            return;
        }
        for i in 0..endpoints.len() {
            for j in 0..endpoints.len() {
                if i != j {
                    let zid = endpoints[j].zid();
                    assert!(endpoints[i].barrier(&zid, Duration::from_secs(5)).expect("barrier"), "no barrier reply from {zid}");
                }
            }
        }
    }
}

#[test]
fn the_zenoh_transport_passes_the_conformance_suite() {
    let mut n = 0;
    conformance::run_all(&mut || {
        n += 1;
        Loopback { ports: Vec::new(), bank: format!("conformance-{}-{n}", std::process::id()) }
    });
}

#[test]
fn a_status_served_on_demand_is_built_once_per_turn_with_queries() {
    let mut h = Loopback { ports: Vec::new(), bank: format!("on-demand-{}", std::process::id()) };
    let mut server = h.endpoint();
    let mut asker = h.endpoint();
    let peer = Peer::Coordinator;
    let mut builds = 0;
    assert_eq!(server.answer_status_queries(peer, &mut || -> Vec<u8> { panic!("built though nobody asked") }).expect("serve"), 0);
    h.settle(&mut [&mut server, &mut asker]);
    std::thread::scope(|scope| {
        let asking = scope.spawn(move || {
            let a = asker.query_status(peer, Duration::from_secs(10)).expect("query");
            let b = asker.query_status(peer, Duration::from_secs(10)).expect("query");
            (a, b)
        });
        let mut answered = 0;
        while answered < 2 {
            // The runner's turn: it sleeps until the query arrives.
            server.wait(Duration::from_secs(10)).expect("wait");
            answered += server
                .answer_status_queries(peer, &mut || {
                    builds += 1;
                    format!("{{\"build\":{builds}}}").into_bytes()
                })
                .expect("answer");
        }
        let (a, b) = asking.join().expect("asker");
        assert_eq!(a.as_deref(), Some(&b"{\"build\":1}"[..]), "built when asked");
        assert_eq!(b.as_deref(), Some(&b"{\"build\":2}"[..]), "a later query gets a later build");
    });
    assert_eq!(builds, 2, "one build per turn with queries, none without");
}

#[test]
fn a_waker_ends_a_wait_early() {
    let port = free_port().expect("port");
    let mut t = ZenohTransport::open(loopback_config(port, &[]).expect("config"), "waker").expect("open");
    let wake = t.waker().expect("zenoh can block");
    let waker = std::thread::spawn(wake);
    let started = std::time::Instant::now();
    let got = t.wait(Duration::from_secs(30)).expect("wait");
    waker.join().expect("waker thread");
    assert!(!got, "woken, but no traffic waits");
    assert!(started.elapsed() < Duration::from_secs(10), "the wait was not ended by the waker");
}

#[test]
fn payloads_are_tagged_with_type_and_version() {
    let m = vinebank_msg::Message::Heartbeat(vinebank_msg::Heartbeat {
        arm: None,
        seq: 1,
        time_s: 0.0,
        epoch: 1,
        starts: 1,
        stop: None,
        assignments_sent: 0,
    });
    let tag = encoding_of(&vinebank_msg::encode(&m)).to_string();
    assert_eq!(tag, format!("application/octet-stream;vinebank/Heartbeat/v{}", vinebank_msg::WIRE_VERSION));
    assert_eq!(format_of(&Encoding::APPLICATION_JSON), PayloadFormat::Json);
    assert_eq!(format_of(&Encoding::from("application/json;utf-8")), PayloadFormat::Json);
    assert_eq!(format_of(&encoding_of(&vinebank_msg::encode(&m))), PayloadFormat::Postcard);
}

#[test]
fn liveliness_keys_name_peers_of_this_bank_only() {
    assert_eq!(peer_of("b", "vinebank/b/alive/arm/3"), Some(Peer::Arm(ArmId(3))));
    assert_eq!(peer_of("b", "vinebank/b/alive/coordinator"), Some(Peer::Coordinator));
    assert_eq!(peer_of("b", "vinebank/c/alive/arm/3"), None);
    assert_eq!(peer_of("b", "vinebank/b/alive/arm/x"), None);
}

#[test]
fn samples_on_foreign_keys_are_counted_and_dropped() {
    let (pa, pb) = (free_port().expect("port"), free_port().expect("port"));
    let bank = format!("foreign-{}", std::process::id());
    let mut a = ZenohTransport::open(loopback_config(pa, &[]).expect("config"), &bank).expect("open");
    let mut b = ZenohTransport::open(loopback_config(pb, &[pa]).expect("config"), &bank).expect("open");
    // A subscription to every arm's state also matches keys like `arm/x/state`.
    let s = b.subscribe(TopicFilter::all(TopicKind::ArmState)).expect("subscribe");
    assert!(a.barrier(&b.zid(), Duration::from_secs(5)).expect("barrier"));
    a.session().put(format!("vinebank/{bank}/arm/x/state"), vec![1u8]).wait().expect("put");
    a.publish(&Topic::arm(TopicKind::ArmState, ArmId(1)), &[2]).expect("publish");
    assert!(a.barrier(&b.zid(), Duration::from_secs(5)).expect("barrier"));
    let mut got = Vec::new();
    b.poll(s, &mut got).expect("poll");
    assert_eq!(got.len(), 1, "{got:?}");
    assert_eq!(b.counters().foreign_keys.load(Ordering::Relaxed), 1);
}

#[test]
fn a_full_inbox_drops_and_counts_data_but_never_a_stop() {
    let mut h = Loopback { ports: Vec::new(), bank: format!("inbox-{}", std::process::id()) };
    let mut reader = h.endpoint();
    let mut sender = h.endpoint();
    let sub = reader.subscribe(TopicFilter::all(TopicKind::Detections)).expect("subscribe");
    let stops = reader.subscribe(TopicFilter::all(TopicKind::Estop)).expect("subscribe");
    h.settle(&mut [&mut reader, &mut sender]);
    // Five messages of a quarter of the inbox's bytes each, the reader taking none.
    let big = vec![7u8; crate::tuning::INBOX_MAX_BYTES / 4];
    for _ in 0..5 {
        sender.publish(&Topic::bank(TopicKind::Detections), &big).expect("publish");
    }
    sender.publish(&Topic::bank(TopicKind::Estop), b"stop").expect("publish the stop");
    h.settle(&mut [&mut sender, &mut reader]);
    let mut got = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while got.is_empty() && std::time::Instant::now() < deadline {
        let _ = reader.wait(Duration::from_millis(50));
        reader.poll(stops, &mut got).expect("poll");
    }
    assert_eq!(got.len(), 1, "the stop arrives through a full inbox");
    let mut data = Vec::new();
    reader.poll(sub, &mut data).expect("poll");
    assert_eq!(data.len(), 4, "four fit");
    assert_eq!(reader.counters().inbox_full.load(Ordering::Relaxed), 1, "the fifth was dropped and counted");
    // Taken, the room is there again.
    sender.publish(&Topic::bank(TopicKind::Detections), b"small").expect("publish");
    h.settle(&mut [&mut sender, &mut reader]);
    let mut later = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while later.is_empty() && std::time::Instant::now() < deadline {
        let _ = reader.wait(Duration::from_millis(50));
        reader.poll(sub, &mut later).expect("poll");
    }
    assert_eq!(later.len(), 1);
}

#[test]
fn a_configured_inbox_bound_is_the_one_kept() {
    let mut h = Loopback { ports: Vec::new(), bank: format!("inbox-bound-{}", std::process::id()) };
    let mut reader = h.endpoint();
    reader.set_inbox_bounds(Some(1 << 20), Some(3));
    let mut sender = h.endpoint();
    let sub = reader.subscribe(TopicFilter::all(TopicKind::Detections)).expect("subscribe");
    h.settle(&mut [&mut reader, &mut sender]);
    for _ in 0..5 {
        sender.publish(&Topic::bank(TopicKind::Detections), b"small").expect("publish");
    }
    sender.publish(&Topic::bank(TopicKind::Detections), &vec![1u8; 2 << 20]).expect("publish");
    h.settle(&mut [&mut sender, &mut reader]);
    let mut data = Vec::new();
    reader.poll(sub, &mut data).expect("poll");
    assert_eq!(data.len(), 3, "three samples fit");
    assert_eq!(reader.counters().inbox_full.load(Ordering::Relaxed), 3, "two small ones and the one past the bytes counted");
}

#[test]
fn a_message_past_the_receivers_size_limit_is_counted() {
    use tracing_subscriber::layer::SubscriberExt as _;
    static TOLD: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let watch = crate::RefusalWatch::new(|line| TOLD.lock().expect("lock").push(line.to_owned()));
    tracing::subscriber::set_global_default(tracing_subscriber::registry().with(watch)).expect("the only subscriber of this test binary");
    let bank = format!("size-limit-{}", std::process::id());
    let reader_port = free_port().expect("port");
    let mut config = loopback_config(reader_port, &[]).expect("config");
    config.insert_json5("transport/link/rx/max_message_size", "1048576").expect("limit");
    let mut reader = ZenohTransport::open(config, &bank).expect("open");
    let sub = reader.subscribe(TopicFilter::all(TopicKind::Detections)).expect("subscribe");
    let mut sender =
        ZenohTransport::open(loopback_config(free_port().expect("port"), &[reader_port]).expect("config"), &bank).expect("open");
    let reader_zid = reader.zid();
    assert!(sender.barrier(&reader_zid, Duration::from_secs(5)).expect("barrier"), "met");
    let before = crate::zenoh_refusals();
    sender.publish(&Topic::bank(TopicKind::Detections), &vec![1u8; 2 << 20]).expect("publish past the limit");
    sender.publish(&Topic::bank(TopicKind::Detections), b"small").expect("publish");
    let mut got = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while got.is_empty() && std::time::Instant::now() < deadline {
        let _ = reader.wait(Duration::from_millis(50));
        reader.poll(sub, &mut got).expect("poll");
    }
    assert_eq!(got.iter().map(|r| r.payload.len()).collect::<Vec<_>>(), vec![5], "the small one only");
    assert_eq!(crate::zenoh_refusals() - before, 1, "the large one counted: {:?}", TOLD.lock().expect("lock"));
    let told = TOLD.lock().expect("lock").clone();
    assert!(told.iter().any(|l| l.contains("Defragmentation buffer full") && l.contains("max_message_size")), "{told:?}");
}
