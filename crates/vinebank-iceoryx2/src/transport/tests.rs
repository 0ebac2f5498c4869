//! The transport's tests: the conformance suite over both service types,
//! and the bus, liveness, wake and status behaviour of their own; also
//! [`isolated`], the settings of a bus no other test meets, which the
//! other modules' tests use.

use super::liveness::process_alive;
use super::*;
use crate::envelope::Envelope;
use crate::tuning::STATUS_SERVICE_CHECK;
use crate::{IpcTransport, LocalTransport};
use std::sync::atomic::AtomicU32;
use vinebank_msg::{ArmId, TopicKind};
use vinebank_transport::conformance::{self, Harness};

static N: AtomicU32 = AtomicU32::new(0);

/// Settings of a bus no other test meets; its files go with it.
pub(crate) struct Isolated(BusSettings);

impl std::ops::Deref for Isolated {
    type Target = BusSettings;
    fn deref(&self) -> &BusSettings {
        &self.0
    }
}

impl Drop for Isolated {
    fn drop(&mut self) {
        let _ = crate::remove_prefix_files(&self.0.prefix);
    }
}

pub(crate) fn isolated(name: &str) -> Isolated {
    let n = N.fetch_add(1, Ordering::Relaxed);
    Isolated(BusSettings::new(&format!("{name}-{n}")).with_prefix(&format!("vbt{}_{n}_", std::process::id())))
}

struct Bank<S> {
    settings: BusSettings,
    _s: std::marker::PhantomData<S>,
}

impl<S> Drop for Bank<S> {
    fn drop(&mut self) {
        let _ = crate::remove_prefix_files(&self.settings.prefix);
    }
}

impl<S: Service + 'static> Harness for Bank<S>
where
    Notifier<S>: Send,
    crate::FramePublisher<S>: Send,
    Iceoryx2Transport<S>: Send,
{
    type Endpoint = Iceoryx2Transport<S>;
    fn endpoint(&mut self) -> Self::Endpoint {
        Iceoryx2Transport::open(&self.settings).expect("open")
    }
    fn settle(&mut self, endpoints: &mut [&mut Self::Endpoint]) {
        // Shared memory delivers at once; what takes time is the
        // liveness check, which runs at most every LIVENESS_CHECK.
        for e in endpoints {
            let _ = e.wait(LIVENESS_CHECK + Duration::from_millis(5));
        }
    }
}

#[test]
fn the_local_service_passes_the_conformance_suite() {
    conformance::run_all(&mut || Bank::<local_threadsafe::Service> {
        settings: isolated("conf-local").0.clone(),
        _s: std::marker::PhantomData,
    });
}

#[test]
fn the_ipc_service_passes_the_conformance_suite() {
    conformance::run_all(&mut || Bank::<ipc_threadsafe::Service> {
        settings: isolated("conf-ipc").0.clone(),
        _s: std::marker::PhantomData,
    });
}

#[test]
fn a_process_is_alive_until_it_exits_and_a_zombie_counts_as_dead() {
    assert!(process_alive(std::process::id()));
    let mut child = std::process::Command::new("true").spawn().expect("spawn true");
    let pid = child.id();
    // Not reaped yet: once it has exited it is a zombie, which holds its
    // iceoryx2 locks but is dead.
    let t0 = Instant::now();
    while process_alive(pid) {
        assert!(t0.elapsed() < Duration::from_secs(5), "the child never exited");
        std::thread::yield_now();
    }
    child.wait().expect("reap");
    assert!(!process_alive(pid), "reaped: gone");
}

#[test]
fn a_message_larger_than_a_sample_arrives_whole() {
    let settings = isolated("fragments");
    let mut a = LocalTransport::open(&settings).unwrap();
    let mut b = LocalTransport::open(&settings).unwrap();
    let sub = b.subscribe(TopicFilter::all(TopicKind::Detections)).unwrap();
    let big: Vec<u8> = (0..settings.reliable_sample_bytes * 5 + 17).map(|i| (i * 7 % 251) as u8).collect();
    a.publish(&Topic::bank(TopicKind::Detections), &big).unwrap();
    // A latest-value topic too large for its bus goes reliable, whole.
    let state = Topic::arm(TopicKind::ArmState, ArmId(1));
    let sub_state = b.subscribe(TopicFilter::all(TopicKind::ArmState)).unwrap();
    a.publish(&state, &big[..settings.latest_sample_bytes * 3]).unwrap();
    let mut got = Vec::new();
    b.poll(sub, &mut got).unwrap();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].payload, big);
    let mut got = Vec::new();
    b.poll(sub_state, &mut got).unwrap();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].payload, &big[..settings.latest_sample_bytes * 3]);
    let c = b.counters();
    assert_eq!(c.malformed.load(Ordering::Relaxed), 0);
    assert_eq!(c.repeats.load(Ordering::Relaxed), 0);
    assert_eq!(c.gaps.load(Ordering::Relaxed), 0);
}

#[test]
fn a_slow_reader_of_latest_values_loses_the_oldest_and_counts_them_but_never_the_reliable_ones() {
    let settings = isolated("overflow");
    let mut a = LocalTransport::open(&settings).unwrap();
    let mut b = LocalTransport::open(&settings).unwrap();
    let s_state = b.subscribe(TopicFilter::all(TopicKind::ArmState)).unwrap();
    let s_out = b.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
    // One first, so the reader knows where this publisher's sequence starts.
    a.publish(&Topic::arm(TopicKind::ArmState, ArmId(0)), &u32::MAX.to_le_bytes()).unwrap();
    b.poll(s_state, &mut Vec::new()).unwrap();
    let n = settings.latest_buffer * 3;
    for i in 0..n {
        a.publish(&Topic::arm(TopicKind::ArmState, ArmId(0)), &(i as u32).to_le_bytes()).unwrap();
    }
    // Fewer than the reader's buffer: a reliable publisher never waits here.
    for i in 0..settings.reliable_buffer {
        a.publish(&Topic::arm(TopicKind::ArmOutcome, ArmId(0)), &(i as u32).to_le_bytes()).unwrap();
    }
    let mut got = Vec::new();
    b.poll(s_state, &mut got).unwrap();
    let seen: Vec<u32> = got.iter().map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap())).collect();
    assert_eq!(seen.len(), settings.latest_buffer, "the buffer's worth survives");
    assert_eq!(*seen.last().unwrap(), (n - 1) as u32, "the newest survives");
    assert!(seen.windows(2).all(|w| w[1] == w[0] + 1), "in order, no repeats: {seen:?}");
    assert_eq!(b.counters().gaps.load(Ordering::Relaxed), (n - settings.latest_buffer) as u64);
    let mut got = Vec::new();
    b.poll(s_out, &mut got).unwrap();
    assert_eq!(got.len(), settings.reliable_buffer, "every outcome");
}

#[test]
fn a_full_reliable_reader_makes_the_publisher_wait_until_it_reads() {
    let settings = isolated("backpressure");
    let mut a = IpcTransport::open(&settings).unwrap();
    let mut b = IpcTransport::open(&settings).unwrap();
    let sub = b.subscribe(TopicFilter::all(TopicKind::ArmAssignment)).unwrap();
    let total = settings.reliable_buffer * 4;
    let topic = Topic::arm(TopicKind::ArmAssignment, ArmId(2));
    let writer = std::thread::spawn(move || {
        for i in 0..total {
            a.publish(&topic, &(i as u32).to_le_bytes()).unwrap();
        }
        a.counters().undelivered.load(Ordering::Relaxed)
    });
    let mut seen = Vec::new();
    while seen.len() < total {
        let mut got = Vec::new();
        b.wait(Duration::from_millis(100)).unwrap();
        b.poll(sub, &mut got).unwrap();
        seen.extend(got.iter().map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap())));
    }
    assert_eq!(writer.join().unwrap(), 0, "nothing given up");
    assert_eq!(seen, (0..total as u32).collect::<Vec<_>>(), "all, in order, once");
}

#[test]
fn a_waker_from_another_thread_ends_a_wait() {
    let settings = isolated("waker");
    let mut a = IpcTransport::open(&settings).unwrap();
    let waker = a.waker().expect("a waker");
    let t0 = Instant::now();
    let th = std::thread::spawn(waker);
    a.wait(Duration::from_secs(10)).unwrap();
    th.join().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(5), "woken, not timed out: {:?}", t0.elapsed());
}

#[test]
fn a_status_built_on_demand_answers_a_query_from_another_thread() {
    let settings = isolated("on-demand");
    let mut server = IpcTransport::open(&settings).unwrap();
    let peer = Peer::Coordinator;
    // Serving starts with the first call.
    let mut builds = 0;
    assert_eq!(server.answer_status_queries(peer, &mut || unreachable!()).unwrap(), 0);
    let asker_settings = settings.clone();
    let asker = std::thread::spawn(move || {
        let mut asker = IpcTransport::open(&asker_settings).unwrap();
        asker.query_status(peer, Duration::from_secs(5)).unwrap()
    });
    let t0 = Instant::now();
    while builds == 0 && t0.elapsed() < Duration::from_secs(5) {
        server.wait(Duration::from_millis(50)).unwrap();
        server
            .answer_status_queries(peer, &mut || {
                builds += 1;
                br#"{"built":1}"#.to_vec()
            })
            .unwrap();
    }
    assert_eq!(builds, 1, "built once, when asked");
    assert_eq!(asker.join().unwrap().as_deref(), Some(&br#"{"built":1}"#[..]));
}

#[test]
fn a_status_server_whose_service_was_removed_from_under_it_opens_it_anew_and_answers_again() {
    let settings = isolated("orphan");
    let mut server = IpcTransport::open(&settings).unwrap();
    let peer = Peer::Arm(ArmId(7));
    server.serve_status(peer, br#"{"arm":7}"#.to_vec()).unwrap();
    let mut asker = IpcTransport::open(&settings).unwrap();
    assert_eq!(asker.query_status(peer, Duration::from_secs(5)).unwrap().as_deref(), Some(&br#"{"arm":7}"#[..]));
    // What a dead server's clean-up racing its successor's open left once:
    // the successor's publisher in a service no asker can open.
    let config = settings.iceoryx2_config().unwrap();
    let name = service_name(&format!("vinebank/{}/status/arm/7", settings.bank)).unwrap();
    let details = <ipc_threadsafe::Service as iceoryx2::service::Service>::details(&name, &config, MessagingPattern::PublishSubscribe)
        .unwrap()
        .expect("the status service exists");
    let file = format!("/tmp/iceoryx2/services/{}{}.service", settings.prefix, details.static_details.service_hash().as_str());
    std::fs::remove_file(&file).unwrap_or_else(|e| panic!("remove {file}: {e}"));
    assert!(
        !<ipc_threadsafe::Service as iceoryx2::service::Service>::does_exist(&name, &config, MessagingPattern::PublishSubscribe).unwrap(),
        "orphaned"
    );
    let t0 = Instant::now();
    let answer = loop {
        if let Some(a) = asker.query_status(peer, Duration::from_millis(100)).unwrap() {
            break a;
        }
        assert!(t0.elapsed() < STATUS_SERVICE_CHECK * 3 + Duration::from_secs(2), "never answered again");
        let _ = asker.wait(Duration::from_millis(20));
    };
    assert_eq!(answer, br#"{"arm":7}"#);
    println!("answered again after {:?}", t0.elapsed());
}

/// The static config file of `peer`'s status service in `settings`' bus.
fn status_static_file(settings: &BusSettings, peer: Peer) -> std::path::PathBuf {
    let Peer::Arm(arm) = peer else { unreachable!("arms only") };
    let name = service_name(&format!("vinebank/{}/status/arm/{}", settings.bank, arm.0)).unwrap();
    type Hasher = <ipc_threadsafe::Service as iceoryx2::service::Service>::ServiceNameHasher;
    let hash = iceoryx2::service::service_hash::ServiceHash::new::<Hasher>(&name, MessagingPattern::PublishSubscribe);
    std::path::PathBuf::from(format!("/tmp/iceoryx2/services/{}{}.service", settings.prefix, hash.as_str()))
}

/// Serves `peer` on a new endpoint of `settings`' bus over a half-made
/// service, and checks that the server removed it (counted, with a
/// notice) and that an asker then gets the answer.
fn serves_over_a_half_made_status_service(settings: &BusSettings, peer: Peer) {
    let mut server = IpcTransport::open(settings).unwrap();
    let t0 = Instant::now();
    server.serve_status(peer, br#"{"arm":7}"#.to_vec()).expect("served despite the half-made service");
    println!("served after {:?}", t0.elapsed());
    assert!(t0.elapsed() >= crate::tuning::HALF_MADE_AFTER, "waited for a creator first: {:?}", t0.elapsed());
    assert_eq!(server.counters().half_made_removed.load(Ordering::Relaxed), 0, "the status thread's endpoint removed it, not this one");
    let notices = server.take_notices();
    assert!(notices.iter().any(|n| n.contains("removed the half-made service") && n.contains("status/arm/7")), "{notices:?}");
    let mut asker = IpcTransport::open(settings).unwrap();
    assert_eq!(asker.query_status(peer, Duration::from_secs(5)).unwrap().as_deref(), Some(&br#"{"arm":7}"#[..]));
}

#[test]
fn a_status_service_whose_creator_died_before_finalising_it_is_removed_and_served() {
    // What a creator SIGKILLed half way through leaves: a static config
    // still in its creation mode (owner read-write), which iceoryx2 reads
    // as absent and yet creates nothing over. Without the removal a
    // server waited SERVICE_SETTLE_LIMIT and failed with HangsInCreation.
    let settings = isolated("unfinalised");
    let peer = Peer::Arm(ArmId(7));
    let file = status_static_file(&settings, peer);
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(&file, b"half").unwrap();
    std::fs::set_permissions(&file, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    serves_over_a_half_made_status_service(&settings, peer);
}

#[test]
fn a_status_service_whose_dynamic_config_is_gone_is_removed_and_served() {
    // What a remover stopped between its two steps leaves (iceoryx2 removes
    // the dynamic config first, the static one last): a finalised static
    // config and no dynamic one, which every open waits on as "in creation".
    let settings = isolated("no-dynamic");
    let peer = Peer::Arm(ArmId(7));
    let shm = |p: &str| -> std::collections::BTreeSet<String> {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(p) && n.ends_with(".dynamic"))
            .collect()
    };
    let config = settings.iceoryx2_config().unwrap();
    let node = NodeBuilder::new().config(&config).create::<ipc_threadsafe::Service>().unwrap();
    let before = shm(&settings.prefix);
    let factory = super::status::status_builder_on(&node, &settings, peer).unwrap().create().unwrap();
    let made: Vec<String> = shm(&settings.prefix).difference(&before).cloned().collect();
    assert_eq!(made.len(), 1, "one dynamic config: {made:?}");
    std::fs::remove_file(format!("/dev/shm/{}", made[0])).unwrap();
    std::mem::forget(factory); // its drop would deregister and remove the rest
    assert!(status_static_file(&settings, peer).exists(), "the static config stays");
    serves_over_a_half_made_status_service(&settings, peer);
}

/// A reader and a real publisher on one bus, and a forger beside them.
fn reader_publisher_forger(name: &str) -> (Isolated, LocalTransport, LocalTransport, LocalTransport, SubscriptionId) {
    let settings = isolated(name);
    let mut reader = LocalTransport::open(&settings).unwrap();
    let publisher = LocalTransport::open(&settings).unwrap();
    let forger = LocalTransport::open(&settings).unwrap();
    let sub = reader.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
    (settings, reader, publisher, forger, sub)
}

fn outcome() -> Topic {
    Topic::arm(TopicKind::ArmOutcome, ArmId(1))
}

fn take(reader: &mut LocalTransport, sub: SubscriptionId) -> Vec<Vec<u8>> {
    let mut rx = Vec::new();
    reader.poll(sub, &mut rx).unwrap();
    rx.into_iter().map(|r| r.payload).collect()
}

#[test]
fn a_forged_sequence_number_far_ahead_is_refused_and_the_real_publisher_still_heard() {
    let (_s, mut reader, mut publisher, mut forger, sub) = reader_publisher_forger("seq-jump");
    publisher.publish(&outcome(), b"one").unwrap();
    assert_eq!(take(&mut reader, sub), vec![b"one".to_vec()]);
    // The forger names the real publisher's id with the largest sequence number.
    let mut e = Envelope::message(&outcome(), PayloadFormat::Postcard);
    e.publisher = publisher.id;
    e.seq = u64::MAX;
    e.fragments = 1;
    forger.send_forged(BusClass::Reliable, e, b"forged");
    publisher.publish(&outcome(), b"two").unwrap();
    assert_eq!(take(&mut reader, sub), vec![b"two".to_vec()], "the forged sample dropped, the real one kept");
    assert_eq!(reader.counters().seq_jumps.load(Ordering::Relaxed), 1);
}

#[test]
fn a_message_announced_past_the_size_bound_is_refused_once_and_the_next_one_joined() {
    let (settings, mut reader, mut publisher, mut forger, sub) = reader_publisher_forger("oversized");
    // A first fragment that announces four times the bound, and a few more of it.
    let chunk = settings.reliable_sample_bytes;
    let fragments = u32::try_from(4 * settings.max_message_bytes / chunk).unwrap();
    for i in 0..3 {
        let mut e = Envelope::message(&outcome(), PayloadFormat::Postcard);
        e.publisher = 77;
        e.seq = u64::from(i) + 1;
        e.fragment = i;
        e.fragments = fragments;
        forger.send_forged(BusClass::Reliable, e, &vec![0u8; chunk]);
    }
    let big = vec![7u8; 3 * chunk + 1]; // four fragments, well inside the bound
    publisher.publish(&outcome(), &big).unwrap();
    assert_eq!(take(&mut reader, sub), vec![big]);
    let c = reader.counters();
    assert_eq!(c.oversized.load(Ordering::Relaxed), 1, "counted once, not per fragment");
    assert_eq!(c.malformed.load(Ordering::Relaxed), 0);
    // A publisher refuses to send past the bound, with an error.
    let too_big = vec![0u8; settings.max_message_bytes + 1];
    assert!(matches!(publisher.publish(&outcome(), &too_big), Err(TransportError::TooLarge { .. })));
}

/// First fragments from `bound + 10` forged publishers: at most `bound`
/// messages are joined and sequence numbers kept, the rest abandoned, and
/// the real publisher is still heard.
fn forged_first_fragments_stay_within(settings: Isolated, bound: usize) {
    let mut reader = LocalTransport::open(&settings).unwrap();
    let mut publisher = LocalTransport::open(&settings).unwrap();
    let mut forger = LocalTransport::open(&settings).unwrap();
    let sub = reader.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
    for p in 0..bound + 10 {
        let mut e = Envelope::message(&outcome(), PayloadFormat::Postcard);
        e.publisher = 1000 + p as u64;
        e.seq = 1;
        e.fragments = 2;
        forger.send_forged(BusClass::Reliable, e, b"half");
        if p % 32 == 31 {
            let _ = take(&mut reader, sub); // keep the reader drained
        }
    }
    let _ = take(&mut reader, sub);
    assert!(reader.partials.len() <= bound, "{} messages being joined", reader.partials.len());
    assert!(reader.counters().abandoned.load(Ordering::Relaxed) >= 10);
    assert!(reader.reliable_check_len() <= bound, "sequence numbers of at most the bound");
    publisher.publish(&outcome(), b"real").unwrap();
    assert_eq!(take(&mut reader, sub), vec![b"real".to_vec()]);
}

#[test]
fn first_fragments_from_many_forged_publishers_are_abandoned_past_the_tracking_bound() {
    forged_first_fragments_stay_within(isolated("abandoned"), crate::tuning::PUBLISHERS_TRACKED);
}

#[test]
fn a_configured_tracking_bound_is_the_one_kept() {
    let s = isolated("tracked-16");
    let settings = Isolated(s.0.clone().with_reader_bounds(crate::tuning::FRAGMENT_MAX_AGE, 16));
    std::mem::forget(s); // the same prefix: `settings` removes its files
    forged_first_fragments_stay_within(settings, 16);
}

#[test]
fn forged_fragments_of_many_large_messages_hold_at_most_twice_the_largest_message() {
    let settings = Isolated(BusSettings { max_message_bytes: 64 * 1024, ..isolated("joining").0.clone() });
    let mut reader = LocalTransport::open(&settings).unwrap();
    let mut forger = LocalTransport::open(&settings).unwrap();
    let sub = reader.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
    let chunk = settings.reliable_sample_bytes;
    let fragments = u32::try_from(settings.max_message_bytes / chunk).unwrap(); // each at the bound
    // Ten publishers, each sending all but the last fragment of a largest message.
    let mut seq = 0;
    for p in 0..10u64 {
        for i in 0..fragments - 1 {
            seq += 1;
            let mut e = Envelope::message(&outcome(), PayloadFormat::Postcard);
            e.publisher = 500 + p;
            e.seq = seq;
            e.fragment = i;
            e.fragments = fragments;
            forger.send_forged(BusClass::Reliable, e, &vec![1u8; chunk]);
            let _ = take(&mut reader, sub);
        }
    }
    let held = reader.joining_bytes();
    assert!(held <= 2 * settings.max_message_bytes, "{held} bytes held for unfinished messages");
    assert!(reader.counters().abandoned.load(Ordering::Relaxed) >= 7, "the oldest abandoned");
}
