//! Wake events: the event services an endpoint sleeps on (`bus/wake`, and
//! the status thread's `status/wake`), the event ids that say why it woke,
//! and the [`Waker`] another thread of the runner ends a wait with.

use super::{Iceoryx2Transport, err, service_name};
use crate::{BusSettings, Iceoryx2Error};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::{ListenerKey, Notifier};
use iceoryx2::prelude::*;
use std::sync::Mutex;
use std::time::Duration;
use vinebank_transport::{TransportError, Waker};

/// The wake event of traffic.
pub(super) const TRAFFIC_EVENT: EventId = EventId::new(0);
/// The wake event of a peer declared or withdrawn: watchers list the nodes
/// at once instead of at their next check.
pub(super) const LIVENESS_EVENT: EventId = EventId::new(1);
/// The wake event of a [`Waker`]: the runner has work of its own.
const WAKER_EVENT: EventId = EventId::new(2);

/// Why a sleep ended (besides traffic and the timeout).
pub(super) struct Woken {
    /// A [`Waker`]: the runner has work of its own.
    pub(super) waker: bool,
    /// A peer was declared or withdrawn: list the nodes now.
    pub(super) liveness: bool,
}

/// Opens (or creates) the bank's event service `name`.
pub(super) fn open_event<S: Service>(
    node: &Node<S>,
    settings: &BusSettings,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, Iceoryx2Error> {
    let full = format!("vinebank/{}/{name}", settings.bank);
    node.service_builder(&service_name(&full)?)
        .event()
        .max_notifiers(settings.max_endpoints * 2)
        .max_listeners(settings.max_endpoints * 2)
        .max_nodes(settings.max_endpoints * 2)
        .open_or_create()
        .map_err(Iceoryx2Error::open(&full))
}

impl<S: Service> Iceoryx2Transport<S> {
    /// Sleeps on this endpoint's wake service for at most `slice`, or until
    /// a notification (or a signal) comes.
    pub(super) fn sleep(&self, slice: Duration) -> Result<Woken, TransportError> {
        let (mut waker, mut liveness) = (false, false);
        match self.listener.timed_wait(
            |a| {
                waker |= a.id == WAKER_EVENT;
                liveness |= a.id == LIVENESS_EVENT;
            },
            slice,
        ) {
            // A signal (SIGTERM to stop, SIGCHLD) ends the wait early: look again.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(err("wait", e)),
        }
        Ok(Woken { waker, liveness })
    }

    /// A [`Waker`] that notifies this endpoint's listener alone; `None` if
    /// the notifier cannot be made or does not find the listener.
    pub(super) fn make_waker(&mut self) -> Option<Waker>
    where
        S: 'static,
        Notifier<S>: Send,
    {
        let notifier = self.wake_factory.notifier_builder().create().ok()?;
        let me = self.listener.id();
        let mut key: Option<ListenerKey> = None;
        notifier.for_each_listener(|mono, details| {
            if details.listener_id == me {
                key = Some(mono.listener_key());
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        let key = key?;
        let notifier = Mutex::new(notifier);
        Some(Box::new(move || {
            if let Ok(n) = notifier.lock() {
                let _ = n.notify_single_listener_with_custom_event_id(&key, WAKER_EVENT);
            }
        }))
    }
}
