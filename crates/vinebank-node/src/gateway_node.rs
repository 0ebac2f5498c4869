//! The gateway: the one process of a host that speaks the cross-host
//! transport (Zenoh) for every process of the host that speaks the local
//! one (iceoryx2).
//!
//! It forwards every message it hears on one side to the other, unchanged
//! (same topic, same bytes, same format). Neither side hears the gateway's
//! own publications (the iceoryx2 bus skips an endpoint's own samples; the
//! Zenoh session is told to hear only others), so nothing loops and each
//! consumer gets each message once: a local consumer straight from the
//! local bus, a remote one through its own host's gateway. Liveliness
//! follows: a peer alive locally is declared remotely by the gateway, and a
//! remote peer locally, each side's proxies told apart from its own peers.
//! A remote status query for a local peer is asked on the local side.
//!
//! Generic over both transports, so its rules are tested with in-process
//! buses and run in the binary with iceoryx2 and Zenoh.

use crate::StopFlag;
use crate::tuning::LOCAL_STATUS_TIMEOUT;
use std::collections::BTreeSet;
use std::time::Duration;
use vinebank_msg::{TopicFilter, TopicKind};
use vinebank_transport::{LivelinessEvent, Peer, Received, SubscriptionId, Transport, TransportError};

/// What a gateway did.
#[derive(Debug, Default, Clone)]
pub struct GatewaySummary {
    /// Messages forwarded local -> remote.
    pub to_remote: u64,
    /// Messages forwarded remote -> local.
    pub to_local: u64,
    /// Local peers declared on the remote side, at the end.
    pub local_peers: usize,
    /// Remote peers declared on the local side, at the end.
    pub remote_peers: usize,
    /// Status queries answered for remote askers.
    pub status_answers: u64,
}

/// The gateway's state between turns: which proxies it declared.
#[derive(Default)]
pub struct Gateway {
    /// Local peers this gateway declared on the remote side.
    local_peers: BTreeSet<Peer>,
    /// Remote peers this gateway declared on the local side.
    remote_peers: BTreeSet<Peer>,
    summary: GatewaySummary,
    local_subs: Vec<SubscriptionId>,
    remote_subs: Vec<SubscriptionId>,
}

impl Gateway {
    /// Subscribes both sides to every topic and watches both sides' liveliness.
    ///
    /// # Errors
    /// [`TransportError`] from either side.
    pub fn start(local: &mut dyn Transport, remote: &mut dyn Transport) -> Result<Self, TransportError> {
        let mut g = Self::default();
        local.hear_only_others()?;
        remote.hear_only_others()?;
        for kind in TopicKind::ALL {
            g.local_subs.push(local.subscribe(TopicFilter::all(kind))?);
            g.remote_subs.push(remote.subscribe(TopicFilter::all(kind))?);
        }
        local.watch_liveliness()?;
        remote.watch_liveliness()?;
        Ok(g)
    }

    /// One turn: forward what waits on either side, follow liveliness,
    /// answer remote status queries for local peers.
    ///
    /// # Errors
    /// [`TransportError`] from either side.
    pub fn turn(&mut self, local: &mut dyn Transport, remote: &mut dyn Transport) -> Result<(), TransportError> {
        self.summary.to_remote += forward(local, remote, &self.local_subs)?;
        self.summary.to_local += forward(remote, local, &self.remote_subs)?;
        // A peer alive on one side is declared on the other, unless it is
        // the other side's own proxy coming back.
        follow(local, remote, &mut self.local_peers, &self.remote_peers)?;
        follow(remote, local, &mut self.remote_peers, &self.local_peers)?;
        for peer in self.local_peers.clone() {
            let mut answer: Option<Vec<u8>> = None;
            let n = remote.answer_status_queries(peer, &mut || {
                if answer.is_none() {
                    answer = local.query_status(peer, LOCAL_STATUS_TIMEOUT).ok().flatten();
                }
                answer.clone().unwrap_or_else(|| b"{\"error\":\"no answer on the local bus\"}".to_vec())
            })?;
            self.summary.status_answers += n as u64;
        }
        self.summary.local_peers = self.local_peers.len();
        self.summary.remote_peers = self.remote_peers.len();
        Ok(())
    }

    /// What it did so far.
    #[must_use]
    pub fn summary(&self) -> &GatewaySummary {
        &self.summary
    }
}

/// Republishes on `to` everything waiting on `from`'s subscriptions; how many.
fn forward(from: &mut dyn Transport, to: &mut dyn Transport, subs: &[SubscriptionId]) -> Result<u64, TransportError> {
    let mut rx: Vec<Received> = Vec::new();
    let mut n = 0;
    for &sub in subs {
        rx.clear();
        from.poll(sub, &mut rx)?;
        for r in &rx {
            to.publish_as(&r.topic, &r.payload, r.format)?;
            n += 1;
        }
    }
    Ok(n)
}

/// Declares on `to` the peers that came alive on `from` (`proxied`: the
/// ones declared so far), and withdraws those that went; `to`'s own proxies
/// (`theirs`) seen on `from` are left alone.
fn follow(
    from: &mut dyn Transport,
    to: &mut dyn Transport,
    proxied: &mut BTreeSet<Peer>,
    theirs: &BTreeSet<Peer>,
) -> Result<(), TransportError> {
    let mut events = Vec::new();
    from.poll_liveliness(&mut events)?;
    for e in events {
        match e {
            LivelinessEvent::Alive(p) if !theirs.contains(&p) && proxied.insert(p) => to.declare_alive(p)?,
            LivelinessEvent::Gone(p) if proxied.remove(&p) => to.undeclare_alive(p)?,
            _ => {}
        }
    }
    Ok(())
}

/// Runs a gateway between `local` and `remote` until `stop` is set, each
/// turn after waiting on the local side at most `turn` ([`GATEWAY_TURN`](crate::tuning::GATEWAY_TURN)
/// if nothing wakes it for remote arrivals, [`GATEWAY_IDLE`](crate::tuning::GATEWAY_IDLE) if the
/// remote side calls the local side's waker on arrival).
///
/// # Errors
/// [`TransportError`] from either side.
pub fn run_gateway<L: Transport, R: Transport>(
    mut local: L,
    mut remote: R,
    stop: &StopFlag,
    turn: Duration,
) -> Result<GatewaySummary, TransportError> {
    let mut g = Gateway::start(&mut local, &mut remote)?;
    while !stop.is_set() {
        local.wait(turn)?;
        g.turn(&mut local, &mut remote)?;
    }
    // Withdraw the proxies: remote peers learn at once that this host's arms go.
    for p in std::mem::take(&mut g.local_peers) {
        let _ = remote.undeclare_alive(p);
    }
    Ok(g.summary.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinebank_msg::{ArmId, Topic};
    use vinebank_transport::InProcBus;

    /// Two hosts, each a bus; the gateway joins host A's bus to the "wide" bus B.
    #[test]
    fn the_gateway_forwards_each_message_once_each_way_and_never_back() {
        let local_bus = InProcBus::new();
        let wide_bus = InProcBus::new();
        let mut gw_local = local_bus.endpoint();
        let mut gw_wide = wide_bus.endpoint();
        let mut agent = local_bus.endpoint();
        let mut remote_coordinator = wide_bus.endpoint();
        let s_remote = remote_coordinator.subscribe(TopicFilter::all(TopicKind::ArmOutcome)).unwrap();
        let s_agent = agent.subscribe(TopicFilter::all(TopicKind::ArmAssignment)).unwrap();
        let mut g = Gateway::start(&mut gw_local, &mut gw_wide).unwrap();
        for i in 0..5u8 {
            agent.publish(&Topic::arm(TopicKind::ArmOutcome, ArmId(1)), &[i]).unwrap();
        }
        remote_coordinator.publish(&Topic::arm(TopicKind::ArmAssignment, ArmId(1)), b"go").unwrap();
        for _ in 0..3 {
            g.turn(&mut gw_local, &mut gw_wide).unwrap();
        }
        let mut got = Vec::new();
        remote_coordinator.poll(s_remote, &mut got).unwrap();
        assert_eq!(got.iter().map(|r| r.payload[0]).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4], "each outcome once, in order");
        let mut got = Vec::new();
        agent.poll(s_agent, &mut got).unwrap();
        assert_eq!(got.len(), 1, "the assignment once: {got:?}");
        assert_eq!(g.summary().to_remote, 5);
        assert_eq!(g.summary().to_local, 1);
    }
}
