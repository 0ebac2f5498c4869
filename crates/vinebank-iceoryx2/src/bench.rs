//! Full-rate frame latency, control thread to a reader on another thread:
//! through vinebank's path ([`FramePublisher`] `send` of a `StateFrame`:
//! convert, loan, write, send, notify; the reader blocks on the event and
//! takes the frame) against raw iceoryx2 `loan_uninit` + `send` of the same
//! 128-byte frame with the same wake-up (a notify, a listener wait),
//! interleaved in one run, on services of their own.

use crate::{ArmStateFrame, BusSettings, FramePublisher, FrameSubscriber, Iceoryx2Error};
use iceoryx2::prelude::*;
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};
use vinebank_msg::{AppleId, ArmId, ArmPhase, StateFrame};
use vinebank_transport::{LatencyStats, StateFrameSink};

/// The two paths of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLatency {
    /// Through vinebank's frame path.
    pub vinebank: LatencyStats,
    /// Raw iceoryx2 with the same wake-up.
    pub raw: LatencyStats,
}

impl FrameLatency {
    /// Median through vinebank over median of raw iceoryx2.
    #[must_use]
    pub fn ratio_p50(&self) -> f64 {
        self.vinebank.p50_us / self.raw.p50_us
    }
}

fn frame(seq: u64, sent_s: f64) -> StateFrame {
    StateFrame {
        arm: ArmId(0),
        seq,
        time_s: sent_s,
        phase: ArmPhase::Extend,
        faults: 0,
        target_apple: Some(AppleId(1)),
        measured: [0.8, 20.0, 90.0],
        set_point: [0.9, 21.0, 91.0],
        motor_deg: [1.0, 2.0, 3.0],
        length_motor_deg: 2000.0,
        pressure_pa: 55_000.0,
    }
}

/// A failed open of the raw path's `what`, as an error (for `map_err`).
fn open_err<E: Into<vinebank_transport::BoxError>>(what: &'static str) -> impl FnOnce(E) -> Iceoryx2Error {
    Iceoryx2Error::open::<E>(format!("raw {what}"))
}

/// Sends `samples` frames down each path, one at a time, `gap` apart.
///
/// # Errors
/// [`Iceoryx2Error`] if a service cannot be opened.
pub fn frame_latency(samples: usize, gap: Duration) -> Result<FrameLatency, Iceoryx2Error> {
    let prefix = format!("vbb{}_", std::process::id());
    let settings = BusSettings::new("bench").with_prefix(&prefix);
    let config = settings.iceoryx2_config()?;
    let base = Instant::now();
    // vinebank's path.
    let mut ours_pub = FramePublisher::<ipc_threadsafe::Service>::open(&settings, ArmId(0))?;
    let mut ours_sub = FrameSubscriber::<ipc_threadsafe::Service>::open(&settings, ArmId(0))?;
    // Raw iceoryx2, same frame, same wake-up.
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc_threadsafe::Service>()
        .map_err(open_err("node"))?;
    let name = ServiceName::new("raw/arm/0/state").map_err(open_err("service name"))?;
    let data = node.service_builder(&name).publish_subscribe::<ArmStateFrame>().open_or_create().map_err(open_err("frame service"))?;
    let event = node.service_builder(&name).event().open_or_create().map_err(open_err("event service"))?;
    let raw_pub = data.publisher_builder().create().map_err(open_err("publisher"))?;
    let raw_notifier = event.notifier_builder().create().map_err(open_err("notifier"))?;
    let raw_sub = data.subscriber_builder().create().map_err(open_err("subscriber"))?;
    let raw_listener = event.listener_builder().create().map_err(open_err("listener"))?;

    let (ours_tx, ours_rx) = channel::<f64>();
    let (raw_tx, raw_rx) = channel::<f64>();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (s1, s2) = (std::sync::Arc::clone(&stop), std::sync::Arc::clone(&stop));
    let ours = std::thread::spawn(move || {
        while !s1.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = ours_sub.wait(Duration::from_millis(50));
            while let Ok(Some(f)) = ours_sub.take_next() {
                let _ = ours_tx.send(base.elapsed().as_secs_f64() - f.time_s);
            }
        }
    });
    let raw = std::thread::spawn(move || {
        while !s2.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = raw_listener.timed_wait(|_| {}, Duration::from_millis(50));
            while let Ok(Some(s)) = raw_sub.receive() {
                let _ = raw_tx.send(base.elapsed().as_secs_f64() - s.payload().time_s);
            }
        }
    });
    let (mut ours_us, mut raw_us) = (Vec::with_capacity(samples), Vec::with_capacity(samples));
    let deadline = Duration::from_secs(2);
    for i in 0..samples as u64 {
        while ours_rx.try_recv().is_ok() || raw_rx.try_recv().is_ok() {}
        let _ = ours_pub.send(&frame(i + 1, base.elapsed().as_secs_f64()));
        if let Ok(s) = ours_rx.recv_timeout(deadline) {
            ours_us.push(s * 1e6);
        }
        std::thread::sleep(gap);
        let f = ArmStateFrame::from(&frame(i + 1, base.elapsed().as_secs_f64()));
        if let Ok(sample) = raw_pub.loan_uninit() {
            let _ = sample.write_payload(f).send();
            let _ = raw_notifier.notify();
        }
        if let Ok(s) = raw_rx.recv_timeout(deadline) {
            raw_us.push(s * 1e6);
        }
        std::thread::sleep(gap);
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = ours.join();
    let _ = raw.join();
    drop((ours_pub, raw_pub, raw_notifier, data, event, node));
    let _ = crate::remove_prefix_files(&prefix);
    Ok(FrameLatency { vinebank: LatencyStats::from_us(ours_us), raw: LatencyStats::from_us(raw_us) })
}
