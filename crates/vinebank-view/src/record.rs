//! `vinebank record`: a passive observer of a running bank.
//!
//! Two threads. The listener owns the transport: it waits for traffic,
//! folds every message into the [`TrafficFeed`] (never dropped), asks the
//! coordinator for its book once a second (waiting at most 0.3 s for the
//! answer; traffic queues in the transport's inbox meanwhile, nothing is
//! lost), and at the frame rate hands a copy of the book to the writer
//! through a short queue. The writer owns the Rerun stream: it draws frames
//! and flushes the sink. A slow viewer or disk fills the queue and frames
//! are dropped (counted), the listener never waits for the sink; a dropped
//! frame's events and apple changes stay in the book and go out with the
//! next frame that is sent (so do its apples' story lines and pick
//! timings). A writer that failed ends the recording with its error.

use crate::book::ViewBook;
use crate::recorder::{BankView, ViewError, ViewStats};
use crate::traffic_feed::TrafficFeed;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use vinebank_config::BankConfig;
use vinebank_msg::{TopicFilter, TopicKind};
use vinebank_node::inbound::{Incoming, decode_received};
use vinebank_node::{StopFlag, wall_now_s};
use vinebank_transport::{LivelinessEvent, Peer, Received, Transport, TransportError};

/// How the recorder paces itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordOptions {
    /// Seconds between frames (1/30 by default).
    pub frame_period_s: f64,
    /// Seconds between flushes of the sink (the file is valid up to the last).
    pub flush_period_s: f64,
    /// Seconds between queries of the coordinator's book.
    pub status_period_s: f64,
    /// How long a status query may take, s.
    pub status_timeout_s: f64,
    /// Frames that may wait for the writer before new ones are dropped.
    pub queue_frames: usize,
    /// Stop once the coordinator says the harvest is finished.
    pub exit_when_done: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            frame_period_s: 1.0 / 30.0,
            flush_period_s: 1.0,
            status_period_s: 1.0,
            status_timeout_s: 0.3,
            queue_frames: 8,
            exit_when_done: false,
        }
    }
}

/// What the writer reports after each flush.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlushNote {
    /// Frames in the sink so far.
    pub frames: u64,
    /// Wall time of the last frame flushed, Unix s.
    pub last_frame_s: f64,
    /// Frames dropped so far (the writer was behind).
    pub dropped: u64,
}

/// What a recording session saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordSummary {
    /// What the writer drew.
    pub view: ViewStats,
    /// Frames dropped because the writer was behind.
    pub frames_dropped: u64,
    /// Messages folded in.
    pub messages: u64,
    /// Payloads that did not decode.
    pub malformed: u64,
    /// Coordinator books folded in.
    pub statuses: u64,
    /// Wall seconds recorded.
    pub duration_s: f64,
}

/// Why a recording stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The recording failed.
    #[error(transparent)]
    View(#[from] ViewError),
    /// The writer thread could not start or died.
    #[error("the recording thread: {0}")]
    Writer(String),
}

/// Whether the recorder listens to a kind: everything the bank publishes
/// except the simulation's ground truth.
fn recorded(kind: TopicKind) -> bool {
    kind != TopicKind::SceneApples
}

type Frame = (f64, ViewBook);

fn writer(
    mut view: BankView,
    rx: &flume::Receiver<Frame>,
    flush_period: Duration,
    dropped: &AtomicU64,
    on_flush: &mut (dyn FnMut(FlushNote) + Send),
) -> Result<ViewStats, ViewError> {
    let mut last_flush = Instant::now();
    let mut last_t = 0.0;
    loop {
        let got = rx.recv_timeout(flush_period.saturating_sub(last_flush.elapsed()));
        let ended = matches!(got, Err(flume::RecvTimeoutError::Disconnected));
        if let Ok((t, mut book)) = got {
            view.frame(t, &mut book)?;
            last_t = t;
        }
        if ended || last_flush.elapsed() >= flush_period {
            view.flush()?;
            last_flush = Instant::now();
            on_flush(FlushNote { frames: view.stats().frames, last_frame_s: last_t, dropped: dropped.load(Ordering::Relaxed) });
        }
        if ended {
            return Ok(view.stats());
        }
    }
}

/// Records `bank` through `transport` into `view` until `stop` is set (or
/// the harvest is finished, if asked); `on_flush` hears of every flush.
pub fn run_recorder<T: Transport>(
    transport: &mut T,
    bank: &BankConfig,
    view: BankView,
    opts: &RecordOptions,
    stop: &StopFlag,
    mut on_flush: Box<dyn FnMut(FlushNote) + Send>,
) -> Result<RecordSummary, RecordError> {
    let secs = |v: f64, lo: f64, hi: f64, default: f64| Duration::from_secs_f64(if v.is_finite() { v.clamp(lo, hi) } else { default });
    let subs = TopicKind::ALL
        .into_iter()
        .filter(|k| recorded(*k))
        .map(|k| transport.subscribe(TopicFilter::all(k)))
        .collect::<Result<Vec<_>, _>>()?;
    transport.watch_liveliness()?;
    let (tx, rx) = flume::bounded::<Frame>(opts.queue_frames.max(1));
    let dropped = Arc::new(AtomicU64::new(0));
    let flush_period = secs(opts.flush_period_s, 0.05, 60.0, 1.0);
    let writer_dropped = Arc::clone(&dropped);
    let handle = std::thread::Builder::new()
        .name("record-writer".into())
        .spawn(move || writer(view, &rx, flush_period, &writer_dropped, &mut *on_flush))
        .map_err(|e| RecordError::Writer(e.to_string()))?;

    let mut feed = TrafficFeed::new(bank);
    let frame_period = secs(opts.frame_period_s, 0.001, 10.0, 1.0 / 30.0);
    let status_period = secs(opts.status_period_s, 0.05, 60.0, 1.0);
    let status_timeout = secs(opts.status_timeout_s, 0.01, 10.0, 0.3);
    // After the coordinator says "finished", wait for a book with every apple final (it closes its book then).
    let mut finished_since: Option<Instant> = None;
    let start = Instant::now();
    let mut next_frame = Instant::now();
    let mut next_status = Instant::now();
    let mut rx_buf: Vec<Received> = Vec::new();
    let mut events: Vec<LivelinessEvent> = Vec::new();
    let result = (|| -> Result<(), RecordError> {
        loop {
            // Read before polling: everything that arrived before the stop is folded in.
            let stopping = stop.is_set();
            if !stopping {
                transport.wait(next_frame.saturating_duration_since(Instant::now()))?;
            }
            for &sub in &subs {
                rx_buf.clear();
                transport.poll(sub, &mut rx_buf)?;
                for r in &rx_buf {
                    match decode_received(r) {
                        Ok(Incoming::Message(m)) => feed.message(&m),
                        // The coordinator's book brings them in with its next status.
                        Ok(Incoming::JsonDetections(_)) => {}
                        Err(_) => feed.malformed(),
                    }
                }
            }
            events.clear();
            transport.poll_liveliness(&mut events)?;
            for e in &events {
                match e {
                    LivelinessEvent::Alive(Peer::Arm(a)) => feed.liveliness(*a, true),
                    LivelinessEvent::Gone(Peer::Arm(a)) => feed.liveliness(*a, false),
                    _ => {}
                }
            }
            if Instant::now() >= next_status || stopping {
                next_status = Instant::now() + status_period;
                if let Some(json) = transport.query_status(Peer::Coordinator, status_timeout)? {
                    let _ = feed.coordinator_status(&json);
                }
            }
            if opts.exit_when_done && feed.finished() && !stopping {
                let since = *finished_since.get_or_insert_with(Instant::now);
                // Ask again soon: the closed book follows the first "finished" within a period.
                next_status = next_status.min(Instant::now() + Duration::from_millis(100));
                if feed.book().apples().all(|a| a.look.is_final()) || since.elapsed() > Duration::from_secs(10) {
                    // The next pass folds what is left and draws the last frame.
                    stop.stop();
                }
            }
            if Instant::now() >= next_frame || stopping {
                next_frame += frame_period;
                if next_frame < Instant::now() {
                    next_frame = Instant::now() + frame_period;
                }
                // A full queue drops the frame before the book is copied.
                let sent = if !stopping && tx.is_full() {
                    Err(flume::TrySendError::Full(()))
                } else if stopping {
                    tx.send((wall_now_s(), feed.book().clone())).map_err(|_| flume::TrySendError::Disconnected(()))
                } else {
                    tx.try_send((wall_now_s(), feed.book().clone())).map_err(|e| match e {
                        flume::TrySendError::Full(_) => flume::TrySendError::Full(()),
                        flume::TrySendError::Disconnected(_) => flume::TrySendError::Disconnected(()),
                    })
                };
                if let Err(flume::TrySendError::Disconnected(())) = sent {
                    // The writer stopped: its error ends the recording.
                    return Ok(());
                }
                if sent.is_ok() {
                    // The copy carries them: take them from the book.
                    feed.book_mut().clear_pending();
                } else {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            if stopping {
                return Ok(());
            }
        }
    })();
    drop(tx);
    let view = handle.join().map_err(|_| RecordError::Writer("it panicked".into()))?;
    result?;
    Ok(RecordSummary {
        view: view?,
        frames_dropped: dropped.load(Ordering::Relaxed),
        messages: feed.messages(),
        malformed: feed.malformed_count(),
        statuses: feed.statuses(),
        duration_s: start.elapsed().as_secs_f64(),
    })
}
