//! What Zenoh itself drops and tells only at trace level: a message past a
//! receiver's `transport.link.rx.max_message_size` ("Defragmentation
//! buffer full") or whose fragments broke off. Zenoh counts nothing and
//! logs these among per-frame trace lines nobody runs with; this
//! `tracing` layer listens to those two call sites alone (nothing else of
//! Zenoh's trace output is enabled or formatted), counts each drop
//! ([`zenoh_refusals`]) and hands its text to the process's log.
//!
//! The call sites are found by file and message in zenoh-transport 1.10
//! (pinned): `a_message_past_the_receivers_size_limit_is_counted` in this
//! crate's tests fails if an upgrade moves them.

use std::sync::atomic::{AtomicU64, Ordering};
use tracing::subscriber::Interest;
use tracing::{Event, Metadata};
use tracing_subscriber::layer::{Context, Layer};

static REFUSED: AtomicU64 = AtomicU64::new(0);

/// Messages Zenoh dropped in this process for their size or broken
/// fragments, since it started (0 until [`RefusalWatch`] is installed).
#[must_use]
pub fn zenoh_refusals() -> u64 {
    REFUSED.load(Ordering::Relaxed)
}

/// The file of Zenoh's unicast receive path, where both drops are traced,
/// and their lines in zenoh-transport 1.10.0 (the file also traces every
/// frame received: those are neither enabled nor formatted).
const RX_FILE: &str = "unicast/universal/rx.rs";
const RX_DROP_LINES: [u32; 2] = [192, 215];

/// The `tracing` layer that counts and reports Zenoh's silent drops.
pub struct RefusalWatch {
    report: Box<dyn Fn(&str) + Send + Sync>,
}

impl RefusalWatch {
    /// A watch that hands each drop's text to `report` (the process's log).
    pub fn new(report: impl Fn(&str) + Send + Sync + 'static) -> Self {
        Self { report: Box::new(report) }
    }

    fn watched(meta: &Metadata<'_>) -> bool {
        meta.is_event()
            && *meta.level() == tracing::Level::TRACE
            && meta.target().starts_with("zenoh_transport")
            && meta.file().is_some_and(|f| f.replace('\\', "/").ends_with(RX_FILE))
            && meta.line().is_some_and(|l| RX_DROP_LINES.contains(&l))
    }
}

/// The event's message, formatted.
#[derive(Default)]
struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: tracing::Subscriber> Layer<S> for RefusalWatch {
    fn register_callsite(&self, meta: &'static Metadata<'static>) -> Interest {
        if Self::watched(meta) { Interest::always() } else { Interest::never() }
    }

    fn enabled(&self, meta: &Metadata<'_>, _: Context<'_, S>) -> bool {
        Self::watched(meta)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let mut m = Message::default();
        event.record(&mut m);
        if m.0.contains("Defragmentation") {
            REFUSED.fetch_add(1, Ordering::Relaxed);
            // Zenoh's text ends with the source location of its error: not the user's business.
            let text = m.0.split(" at /").next().unwrap_or(&m.0).trim_end_matches('.');
            let n = REFUSED.load(Ordering::Relaxed);
            (self.report)(&format!(
                "Zenoh dropped a message on receipt: {text} (transport.link.rx.max_message_size; {n} so far in this process)"
            ));
        }
    }
}

/// Installs a [`RefusalWatch`] reporting to `report` as this process's
/// `tracing` subscriber (Zenoh traces through `tracing`; vinebank logs
/// nothing else through it). False if a subscriber was installed already.
pub fn install_refusal_watch(report: impl Fn(&str) + Send + Sync + 'static) -> bool {
    use tracing_subscriber::layer::SubscriberExt as _;
    tracing::subscriber::set_global_default(tracing_subscriber::registry().with(RefusalWatch::new(report))).is_ok()
}
