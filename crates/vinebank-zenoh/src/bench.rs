//! State latency, agent to coordinator: through [`ZenohTransport`] (encode,
//! publish, callback, inbox, `wait`/`poll`, decode) against raw Zenoh put
//! and subscribe (default FIFO handler, `recv` on a thread) of the same
//! bytes, on the same two loopback sessions, interleaved in one run.

use crate::ZenohError;
use crate::config::{free_port, loopback_config};
use crate::transport::ZenohTransport;
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};
use vinebank_msg::{AppleId, ArmId, ArmPhase, ArmStatus, Message, Topic, TopicFilter, TopicKind, decode, encode};
use vinebank_transport::Transport;
use zenoh::Wait;

pub use vinebank_transport::LatencyStats;

/// The paths of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyComparison {
    /// Through the project's transport.
    pub transport: LatencyStats,
    /// Raw Zenoh, plain bytes (default encoding).
    pub raw: LatencyStats,
    /// Raw Zenoh, the same bytes tagged with the same encoding as the transport's.
    pub raw_tagged: LatencyStats,
}

impl LatencyComparison {
    /// Median through the transport over median of raw Zenoh.
    #[must_use]
    pub fn ratio_p50(&self) -> f64 {
        self.transport.p50_us / self.raw.p50_us
    }

    /// Median through the transport over median of raw Zenoh with the same tag.
    #[must_use]
    pub fn ratio_tagged_p50(&self) -> f64 {
        self.transport.p50_us / self.raw_tagged.p50_us
    }
}

fn stats(us: Vec<f64>) -> LatencyStats {
    LatencyStats::from_us(us)
}

fn status(seq: u32) -> Message {
    Message::ArmStatus(ArmStatus {
        picks: seq,
        ..ArmStatus::synthetic(ArmId(1), f64::from(seq) * 0.02, ArmPhase::Extend, Some(AppleId(seq)))
    })
}

/// How long the bench's two sessions have to see each other, s.
const SETUP_S: u64 = 20;

/// A failed step of the bench's set-up, as an error.
fn bench<E: Into<vinebank_transport::BoxError>>(context: &'static str) -> impl FnOnce(E) -> ZenohError {
    move |e| ZenohError::Bench { context, source: e.into() }
}

/// Runs `samples` messages down each path, one at a time, `gap` apart.
pub fn state_latency(samples: usize, gap: Duration) -> Result<LatencyComparison, ZenohError> {
    let bank = format!("bench-{}", std::process::id());
    let (pc, pa) = (free_port().map_err(bench("a free port"))?, free_port().map_err(bench("a free port"))?);
    let mut coordinator = ZenohTransport::open(loopback_config(pc, &[])?, &bank)?;
    let mut agent = ZenohTransport::open(loopback_config(pa, &[pc])?, &bank)?;
    let raw_key = format!("vinebank/{bank}/raw/state");
    let sub = coordinator.subscribe(TopicFilter::all(TopicKind::ArmState)).map_err(bench("the transport's subscriber"))?;
    let raw_sub = coordinator.session().declare_subscriber(&raw_key).wait().map_err(bench("the raw subscriber"))?;
    let raw_pub = agent.session().declare_publisher(raw_key.clone()).wait().map_err(bench("the raw publisher"))?;
    let topic = Topic::arm(TopicKind::ArmState, ArmId(1));
    let agent_zid = agent.zid();
    let setup_deadline = Instant::now() + Duration::from_secs(SETUP_S);
    while !agent.has_subscribers(&topic).unwrap_or(false)
        || !raw_pub.matching_status().wait().map(|m| m.matching()).unwrap_or(false)
        || !coordinator.barrier(&agent_zid, Duration::from_secs(5)).unwrap_or(false)
    {
        if Instant::now() > setup_deadline {
            return Err(ZenohError::BenchUnmatched { waited_s: SETUP_S });
        }
        std::thread::yield_now();
    }

    let (ours_tx, ours_rx) = channel::<Instant>();
    let (raw_tx, raw_rx) = channel::<Instant>();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_ours = std::sync::Arc::clone(&stop);
    let ours = std::thread::spawn(move || {
        let mut got = Vec::new();
        while !stop_ours.load(std::sync::atomic::Ordering::Relaxed) {
            if coordinator.wait(Duration::from_millis(50)).unwrap_or(false) {
                got.clear();
                let _ = coordinator.poll(sub, &mut got);
                for r in &got {
                    if decode(&r.payload).is_ok() {
                        let _ = ours_tx.send(Instant::now());
                    }
                }
            }
        }
    });
    let raw = std::thread::spawn(move || {
        while let Ok(sample) = raw_sub.recv() {
            let _ = sample.payload().to_bytes();
            if raw_tx.send(Instant::now()).is_err() {
                break;
            }
        }
    });

    let (mut ours_us, mut raw_us, mut tagged_us) = (Vec::with_capacity(samples), Vec::with_capacity(samples), Vec::with_capacity(samples));
    let tag = crate::transport::encoding_of(&encode(&status(0)));
    let deadline = Duration::from_secs(2);
    for i in 0..samples {
        let seq = u32::try_from(i).unwrap_or(u32::MAX);
        let bytes = encode(&status(seq));
        // A sample that came after its deadline must not count for the next one.
        while ours_rx.try_recv().is_ok() || raw_rx.try_recv().is_ok() {}
        let sent = Instant::now();
        let _ = agent.publish(&topic, &bytes);
        if let Ok(at) = ours_rx.recv_timeout(deadline) {
            ours_us.push(at.duration_since(sent).as_secs_f64() * 1e6);
        }
        std::thread::sleep(gap);
        while raw_rx.try_recv().is_ok() {}
        let sent = Instant::now();
        let _ = raw_pub.put(bytes.clone()).wait();
        if let Ok(at) = raw_rx.recv_timeout(deadline) {
            raw_us.push(at.duration_since(sent).as_secs_f64() * 1e6);
        }
        std::thread::sleep(gap);
        while raw_rx.try_recv().is_ok() {}
        let sent = Instant::now();
        let _ = raw_pub.put(bytes).encoding(tag.clone()).wait();
        if let Ok(at) = raw_rx.recv_timeout(deadline) {
            tagged_us.push(at.duration_since(sent).as_secs_f64() * 1e6);
        }
        std::thread::sleep(gap);
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = ours.join();
    // The raw thread ends when the coordinator's session (closed with its
    // transport above) drops the subscriber.
    drop(raw);
    Ok(LatencyComparison { transport: stats(ours_us), raw: stats(raw_us), raw_tagged: stats(tagged_us) })
}
