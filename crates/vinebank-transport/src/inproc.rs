//! The in-process bus: every endpoint shares one queue set. Single-threaded
//! (the simulation steps everything on one thread), deterministic order.

use crate::{LivelinessEvent, PayloadFormat, Peer, Received, SubscriptionId, Transport, TransportError};
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::rc::{Rc, Weak};
use std::time::Duration;
use vinebank_msg::{Topic, TopicFilter};

/// One subscription: its filter and the arrivals not yet polled.
type Subscription = (TopicFilter, VecDeque<Received>);

#[derive(Debug, Default)]
struct Bus {
    next_endpoint: u32,
    /// Endpoints that must not hear their own publications.
    deaf_to_self: BTreeSet<u32>,
    /// By endpoint id, then by subscription id (both handed out in
    /// order from 0): each live subscription's filter and unpolled
    /// arrivals (`None` once unsubscribed: ids are never used again, so
    /// the slot stays; a dropped endpoint has none). A publication
    /// reaches subscribers in this order: endpoint, then subscription.
    subscriptions: Vec<Vec<Option<Subscription>>>,
    /// Which endpoint declared which peers.
    tokens: BTreeMap<u32, BTreeSet<Peer>>,
    /// Endpoints watching liveliness, with their event queues.
    watchers: BTreeMap<u32, VecDeque<LivelinessEvent>>,
    /// Status answers: peer -> (serving endpoint, JSON).
    status: BTreeMap<Peer, (u32, Vec<u8>)>,
    /// Queries of a peer's status since its server last built an answer.
    asked: BTreeMap<Peer, usize>,
}

impl Bus {
    fn alive_count(&self, peer: Peer) -> usize {
        self.tokens.values().filter(|t| t.contains(&peer)).count()
    }

    fn broadcast(&mut self, event: LivelinessEvent) {
        for q in self.watchers.values_mut() {
            q.push_back(event);
        }
    }
}

/// The shared bus. Make one per simulated world and an endpoint per participant.
#[derive(Debug, Clone, Default)]
pub struct InProcBus {
    inner: Rc<RefCell<Bus>>,
}

impl InProcBus {
    /// A new, empty bus.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// A new participant. Dropping it withdraws its liveliness tokens, as a
    /// process's death does.
    #[must_use]
    pub fn endpoint(&self) -> InProcEndpoint {
        let mut bus = self.inner.borrow_mut();
        let id = bus.next_endpoint;
        bus.next_endpoint += 1;
        debug_assert_eq!(bus.subscriptions.len(), id as usize, "endpoint ids are handed out in order");
        bus.subscriptions.push(Vec::new());
        InProcEndpoint { bus: Rc::downgrade(&self.inner), id, next_sub: 0 }
    }
}

/// One participant's view of the bus.
#[derive(Debug)]
pub struct InProcEndpoint {
    bus: Weak<RefCell<Bus>>,
    id: u32,
    next_sub: u32,
}

impl InProcEndpoint {
    fn bus(&self) -> Result<Rc<RefCell<Bus>>, TransportError> {
        self.bus.upgrade().ok_or(TransportError::Closed)
    }
}

impl Transport for InProcEndpoint {
    fn publish_as(&mut self, topic: &Topic, payload: &[u8], format: PayloadFormat) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let skip = bus.deaf_to_self.contains(&self.id).then_some(self.id as usize);
        for (endpoint, subs) in bus.subscriptions.iter_mut().enumerate() {
            if Some(endpoint) == skip {
                continue;
            }
            for (filter, queue) in subs.iter_mut().flatten() {
                if filter.matches(topic) {
                    queue.push_back(Received { topic: *topic, payload: payload.to_vec(), format });
                }
            }
        }
        Ok(())
    }

    fn hear_only_others(&mut self) -> Result<(), TransportError> {
        self.bus()?.borrow_mut().deaf_to_self.insert(self.id);
        Ok(())
    }

    fn subscribe(&mut self, filter: TopicFilter) -> Result<SubscriptionId, TransportError> {
        let bus = self.bus()?;
        let id = SubscriptionId(self.next_sub);
        self.next_sub += 1;
        let mut bus = bus.borrow_mut();
        let subs = bus.subscriptions.get_mut(self.id as usize).ok_or(TransportError::Closed)?;
        debug_assert_eq!(subs.len(), id.0 as usize, "subscription ids are handed out in order");
        subs.push(Some((filter, VecDeque::new())));
        Ok(id)
    }

    fn unsubscribe(&mut self, sub: SubscriptionId) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let removed =
            bus.borrow_mut().subscriptions.get_mut(self.id as usize).and_then(|s| s.get_mut(sub.0 as usize)).and_then(Option::take);
        removed.map(|_| ()).ok_or(TransportError::UnknownSubscription(sub))
    }

    fn poll(&mut self, sub: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let (_, queue) = bus
            .subscriptions
            .get_mut(self.id as usize)
            .and_then(|s| s.get_mut(sub.0 as usize))
            .and_then(Option::as_mut)
            .ok_or(TransportError::UnknownSubscription(sub))?;
        if !queue.is_empty() {
            out.extend(queue.drain(..));
        }
        Ok(())
    }

    fn declare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let was = bus.alive_count(peer);
        if bus.tokens.entry(self.id).or_default().insert(peer) && was == 0 {
            bus.broadcast(LivelinessEvent::Alive(peer));
        }
        Ok(())
    }

    fn undeclare_alive(&mut self, peer: Peer) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let removed = bus.tokens.get_mut(&self.id).is_some_and(|t| t.remove(&peer));
        if removed && bus.alive_count(peer) == 0 {
            bus.broadcast(LivelinessEvent::Gone(peer));
        }
        Ok(())
    }

    fn watch_liveliness(&mut self) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let alive: BTreeSet<Peer> = bus.tokens.values().flatten().copied().collect();
        let q = bus.watchers.entry(self.id).or_default();
        q.extend(alive.into_iter().map(LivelinessEvent::Alive));
        Ok(())
    }

    fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        if let Some(q) = bus.watchers.get_mut(&self.id) {
            out.extend(q.drain(..));
        }
        Ok(())
    }

    fn wait(&mut self, _timeout: Duration) -> Result<bool, TransportError> {
        let bus = self.bus()?;
        let bus = bus.borrow();
        let messages = bus.subscriptions.get(self.id as usize).is_some_and(|s| s.iter().flatten().any(|(_, q)| !q.is_empty()));
        let events = bus.watchers.get(&self.id).is_some_and(|q| !q.is_empty());
        Ok(messages || events)
    }

    fn serve_status(&mut self, peer: Peer, json: Vec<u8>) -> Result<(), TransportError> {
        let bus = self.bus()?;
        bus.borrow_mut().status.insert(peer, (self.id, json));
        Ok(())
    }

    fn answer_status_queries(&mut self, peer: Peer, build: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let first = !bus.status.contains_key(&peer);
        let asked = bus.asked.remove(&peer).unwrap_or(0);
        if first || asked > 0 {
            bus.status.insert(peer, (self.id, build()));
        }
        Ok(asked)
    }

    fn query_status(&mut self, peer: Peer, _timeout: Duration) -> Result<Option<Vec<u8>>, TransportError> {
        let bus = self.bus()?;
        let mut bus = bus.borrow_mut();
        let answer = bus.status.get(&peer).map(|(_, json)| json.clone());
        if answer.is_some() {
            *bus.asked.entry(peer).or_insert(0) += 1;
        }
        Ok(answer)
    }
}

impl Drop for InProcEndpoint {
    fn drop(&mut self) {
        let Some(bus) = self.bus.upgrade() else { return };
        let mut bus = bus.borrow_mut();
        if let Some(subs) = bus.subscriptions.get_mut(self.id as usize) {
            subs.clear();
        }
        bus.watchers.remove(&self.id);
        let id = self.id;
        bus.status.retain(|_, (owner, _)| *owner != id);
        if let Some(tokens) = bus.tokens.remove(&self.id) {
            for peer in tokens {
                if bus.alive_count(peer) == 0 {
                    bus.broadcast(LivelinessEvent::Gone(peer));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conformance::{self, Harness};

    struct InProc(InProcBus);

    impl Harness for InProc {
        type Endpoint = InProcEndpoint;
        fn endpoint(&mut self) -> InProcEndpoint {
            self.0.endpoint()
        }
        fn settle(&mut self, _endpoints: &mut [&mut InProcEndpoint]) {
            // Delivery is synchronous: nothing to wait for.
        }
    }

    #[test]
    fn a_status_built_on_demand_is_built_again_only_after_a_query() {
        let bus = InProcBus::default();
        let mut server = bus.endpoint();
        let mut asker = bus.endpoint();
        let peer = Peer::Coordinator;
        let mut builds = 0;
        let build = |n: &mut i32| {
            *n += 1;
            format!("{n}").into_bytes()
        };
        assert_eq!(server.answer_status_queries(peer, &mut || build(&mut builds)).expect("serve"), 0);
        assert_eq!(builds, 1, "the first call builds, so that a query finds an answer");
        assert_eq!(server.answer_status_queries(peer, &mut || build(&mut builds)).expect("serve"), 0);
        assert_eq!(builds, 1, "nobody asked: no build");
        assert_eq!(asker.query_status(peer, Duration::ZERO).expect("query").as_deref(), Some(&b"1"[..]));
        assert_eq!(server.answer_status_queries(peer, &mut || build(&mut builds)).expect("serve"), 1);
        assert_eq!(asker.query_status(peer, Duration::ZERO).expect("query").as_deref(), Some(&b"2"[..]), "asked: built again");
    }

    #[test]
    fn the_in_process_bus_passes_the_conformance_suite() {
        conformance::run_all(&mut || InProc(InProcBus::new()));
    }
}
