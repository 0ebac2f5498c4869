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
//! An arm computer's gateway exports only an allowlist
//! ([`Gateway::export_only`]): its own arms' state, outcomes, heartbeats,
//! tip samples, liveliness and status, and the stop and its release. Any
//! process of the host's user may publish on the host's bus (iceoryx2 has
//! no authorisation), so without the allowlist such a process could speak
//! for the whole bank under the host's credential: assignments to any arm,
//! odometry, detections, another host's arms' state. What it refuses is
//! counted (`not_exported`). The coordinator host's gateway exports all.
//!
//! Generic over both transports, so its rules are tested with in-process
//! buses and run in the binary with iceoryx2 and Zenoh.

use crate::StopFlag;
use crate::tuning::LOCAL_STATUS_TIMEOUT;
use std::collections::BTreeSet;
use std::time::Duration;
use vinebank_msg::{ArmId, Topic, TopicFilter, TopicKind};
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
    /// Local messages (and liveliness) not exported: outside the allowlist.
    pub not_exported: u64,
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
    /// The stop's keys, forwarded on their own turn before anything else.
    local_stop_subs: Vec<SubscriptionId>,
    remote_stop_subs: Vec<SubscriptionId>,
    /// The arms whose keys this gateway exports (`None`: every key).
    exports: Option<BTreeSet<ArmId>>,
}

/// Whether a local message on `topic` may go out when only `arms`' keys are exported.
fn exported(topic: &Topic, arms: &BTreeSet<ArmId>) -> bool {
    match topic.kind {
        TopicKind::ArmState | TopicKind::ArmOutcome | TopicKind::ArmHeartbeat | TopicKind::ArmTip => {
            topic.arm.is_some_and(|a| arms.contains(&a))
        }
        // Anyone may press the stop; a release is checked by its signature wherever it arrives.
        TopicKind::Estop | TopicKind::EstopRelease => true,
        _ => false,
    }
}

/// The stop's kinds: forwarded first in every turn, and again before every
/// status query the gateway asks on a remote asker's behalf (each may wait
/// up to [`LOCAL_STATUS_TIMEOUT`]).
const STOP_KINDS: [TopicKind; 2] = [TopicKind::Estop, TopicKind::EstopRelease];

impl Gateway {
    /// Subscribes both sides to every topic and watches both sides' liveliness.
    ///
    /// # Errors
    /// [`TransportError`] from either side.
    pub fn start(local: &mut dyn Transport, remote: &mut dyn Transport) -> Result<Self, TransportError> {
        let mut g = Self::default();
        local.hear_only_others()?;
        remote.hear_only_others()?;
        for kind in STOP_KINDS {
            g.local_stop_subs.push(local.subscribe(TopicFilter::all(kind))?);
            g.remote_stop_subs.push(remote.subscribe(TopicFilter::all(kind))?);
        }
        for kind in TopicKind::ALL.into_iter().filter(|k| !STOP_KINDS.contains(k)) {
            g.local_subs.push(local.subscribe(TopicFilter::all(kind))?);
            g.remote_subs.push(remote.subscribe(TopicFilter::all(kind))?);
        }
        local.watch_liveliness()?;
        remote.watch_liveliness()?;
        Ok(g)
    }

    /// From now on exports only `arms`' keys, liveliness and status, and
    /// the stop and its release (an arm computer's gateway).
    pub fn export_only(&mut self, arms: impl IntoIterator<Item = ArmId>) {
        self.exports = Some(arms.into_iter().collect());
    }

    /// One turn: forward the stop, then what else waits on either side,
    /// follow liveliness, answer remote status queries for local peers
    /// (the stop forwarded again before each).
    ///
    /// # Errors
    /// [`TransportError`] from either side.
    pub fn turn(&mut self, local: &mut dyn Transport, remote: &mut dyn Transport) -> Result<(), TransportError> {
        self.forward_stops(local, remote)?;
        let exports = self.exports.clone();
        let allowed = |t: &Topic| exports.as_ref().is_none_or(|arms| exported(t, arms));
        let (out, refused) = forward(local, remote, &self.local_subs, &allowed)?;
        self.summary.to_remote += out;
        self.summary.not_exported += refused;
        self.summary.to_local += forward(remote, local, &self.remote_subs, &|_| true)?.0;
        // A peer alive on one side is declared on the other, unless it is
        // the other side's own proxy coming back (and, exporting an
        // allowlist, only its own arms).
        let peer_allowed = |p: &Peer| match (&exports, p) {
            (None, _) => true,
            (Some(arms), Peer::Arm(a)) => arms.contains(a),
            (Some(_), Peer::Coordinator) => false,
        };
        self.summary.not_exported += follow(local, remote, &mut self.local_peers, &self.remote_peers, &peer_allowed)?;
        follow(remote, local, &mut self.remote_peers, &self.local_peers, &|_| true)?;
        for peer in self.local_peers.clone() {
            self.forward_stops(local, remote)?;
            let mut answer: Option<Vec<u8>> = None;
            let n = remote.answer_status_queries(peer, &mut || {
                if answer.is_none() {
                    answer = local.query_status(peer, LOCAL_STATUS_TIMEOUT).ok().flatten();
                }
                answer.clone().unwrap_or_else(|| b"{\"error\":\"no answer on the local bus\"}".to_vec())
            })?;
            self.summary.status_answers += n as u64;
        }
        self.forward_stops(local, remote)?;
        self.summary.local_peers = self.local_peers.len();
        self.summary.remote_peers = self.remote_peers.len();
        Ok(())
    }

    /// Forwards the stop traffic waiting on either side.
    fn forward_stops(&mut self, local: &mut dyn Transport, remote: &mut dyn Transport) -> Result<(), TransportError> {
        self.summary.to_remote += forward(local, remote, &self.local_stop_subs, &|_| true)?.0;
        self.summary.to_local += forward(remote, local, &self.remote_stop_subs, &|_| true)?.0;
        Ok(())
    }

    /// What it did so far.
    #[must_use]
    pub fn summary(&self) -> &GatewaySummary {
        &self.summary
    }
}

/// Republishes on `to` everything waiting on `from`'s subscriptions that
/// `allowed` lets out; how many went, and how many were held back.
fn forward(
    from: &mut dyn Transport,
    to: &mut dyn Transport,
    subs: &[SubscriptionId],
    allowed: &dyn Fn(&Topic) -> bool,
) -> Result<(u64, u64), TransportError> {
    let mut rx: Vec<Received> = Vec::new();
    let (mut n, mut refused) = (0, 0);
    for &sub in subs {
        rx.clear();
        from.poll(sub, &mut rx)?;
        for r in &rx {
            if !allowed(&r.topic) {
                refused += 1;
                continue;
            }
            to.publish_as(&r.topic, &r.payload, r.format)?;
            n += 1;
        }
    }
    Ok((n, refused))
}

/// Declares on `to` the peers that came alive on `from` (`proxied`: the
/// ones declared so far) that `allowed` lets out, and withdraws those that
/// went; `to`'s own proxies (`theirs`) seen on `from` are left alone.
/// Returns how many were held back.
fn follow(
    from: &mut dyn Transport,
    to: &mut dyn Transport,
    proxied: &mut BTreeSet<Peer>,
    theirs: &BTreeSet<Peer>,
    allowed: &dyn Fn(&Peer) -> bool,
) -> Result<u64, TransportError> {
    let mut events = Vec::new();
    from.poll_liveliness(&mut events)?;
    let mut refused = 0;
    for e in events {
        match e {
            LivelinessEvent::Alive(p) if !allowed(&p) => refused += 1,
            LivelinessEvent::Alive(p) if !theirs.contains(&p) && proxied.insert(p) => to.declare_alive(p)?,
            LivelinessEvent::Gone(p) if proxied.remove(&p) => to.undeclare_alive(p)?,
            _ => {}
        }
    }
    Ok(refused)
}

/// Runs a gateway between `local` and `remote` until `stop` is set (what
/// either transport notices on its own goes to `say`), each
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
    exports: Option<&[ArmId]>,
    say: &dyn Fn(&str),
) -> Result<GatewaySummary, TransportError> {
    let mut g = Gateway::start(&mut local, &mut remote)?;
    if let Some(arms) = exports {
        g.export_only(arms.iter().copied());
    }
    let mut told_not_exported = false;
    while !stop.is_set() {
        local.wait(turn)?;
        g.turn(&mut local, &mut remote)?;
        for notice in local.take_notices().into_iter().chain(remote.take_notices()) {
            say(&notice);
        }
        if g.summary.not_exported > 0 && !told_not_exported {
            told_not_exported = true;
            say("held back a local message outside this gateway's export allowlist (counted in its summary; told once)");
        }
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
    use vinebank_transport::{InProcBus, Transport};

    /// Two buses, a host's and the "wide" one (kept alive by the caller),
    /// and on them: the gateway's local and wide ends, a process of the
    /// host, a process across.
    fn two_hosts() -> ([InProcBus; 2], [vinebank_transport::InProcEndpoint; 4]) {
        let (local, wide) = (InProcBus::new(), InProcBus::new());
        let ends = [local.endpoint(), wide.endpoint(), local.endpoint(), wide.endpoint()];
        ([local, wide], ends)
    }

    /// Two hosts, each a bus; the gateway joins host A's bus to the "wide" bus B.
    #[test]
    fn the_gateway_forwards_each_message_once_each_way_and_never_back() {
        let (_buses, [mut gw_local, mut gw_wide, mut agent, mut remote_coordinator]) = two_hosts();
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

    /// An arm computer's gateway for arms 1 and 2: a process of the host
    /// (any process of its user may publish on the bus) speaking for other
    /// arms or for the coordinator gets nothing out.
    #[test]
    fn an_arm_computer_s_gateway_exports_only_its_own_arms_and_the_stop() {
        let (_buses, [mut gw_local, mut gw_wide, mut host, mut remote]) = two_hosts();
        let subs: Vec<_> = TopicKind::ALL.iter().map(|&k| remote.subscribe(TopicFilter::all(k)).unwrap()).collect();
        remote.watch_liveliness().unwrap();
        let mut g = Gateway::start(&mut gw_local, &mut gw_wide).unwrap();
        g.export_only([ArmId(1), ArmId(2)]);
        let ours = [Topic::arm(TopicKind::ArmState, ArmId(1)), Topic::arm(TopicKind::ArmOutcome, ArmId(2)), Topic::bank(TopicKind::Estop)];
        let forged = [
            Topic::arm(TopicKind::ArmAssignment, ArmId(1)), // work for an arm: the coordinator's word
            Topic::arm(TopicKind::ArmState, ArmId(5)),      // another host's arm
            Topic::bank(TopicKind::CoordinatorHeartbeat),
            Topic::bank(TopicKind::Platform),
            Topic::bank(TopicKind::Detections),
        ];
        for t in ours.iter().chain(&forged) {
            host.publish(t, b"x").unwrap();
        }
        host.declare_alive(Peer::Arm(ArmId(1))).unwrap();
        host.declare_alive(Peer::Arm(ArmId(5))).unwrap();
        host.declare_alive(Peer::Coordinator).unwrap();
        for _ in 0..3 {
            g.turn(&mut gw_local, &mut gw_wide).unwrap();
        }
        let mut got = Vec::new();
        for &sub in &subs {
            remote.poll(sub, &mut got).unwrap();
        }
        let mut topics: Vec<Topic> = got.iter().map(|r| r.topic).collect();
        topics.sort_by_key(|t| format!("{t:?}"));
        let mut want = ours.to_vec();
        want.sort_by_key(|t| format!("{t:?}"));
        assert_eq!(topics, want, "only its own arms' keys and the stop went out");
        let mut events = Vec::new();
        remote.poll_liveliness(&mut events).unwrap();
        assert_eq!(events, vec![LivelinessEvent::Alive(Peer::Arm(ArmId(1)))], "only its own arm is declared remotely");
        assert_eq!(g.summary().not_exported, 7, "5 messages and 2 declarations held back");
    }

    /// A local bus whose status queries take their time: while the
    /// gateway waits on the first, a stop is pressed on the local bus.
    struct SlowLocal {
        inner: vinebank_transport::InProcEndpoint,
        presser: vinebank_transport::InProcEndpoint,
        /// The gateway took the stop off this bus (it forwards at once).
        stop_taken: bool,
        /// At each query: whether the stop had gone across.
        stop_across_at_query: Vec<bool>,
    }

    impl Transport for SlowLocal {
        fn publish_as(&mut self, t: &Topic, p: &[u8], f: vinebank_transport::PayloadFormat) -> Result<(), TransportError> {
            self.inner.publish_as(t, p, f)
        }
        fn hear_only_others(&mut self) -> Result<(), TransportError> {
            self.inner.hear_only_others()
        }
        fn subscribe(&mut self, f: TopicFilter) -> Result<SubscriptionId, TransportError> {
            self.inner.subscribe(f)
        }
        fn unsubscribe(&mut self, s: SubscriptionId) -> Result<(), TransportError> {
            self.inner.unsubscribe(s)
        }
        fn poll(&mut self, s: SubscriptionId, out: &mut Vec<Received>) -> Result<(), TransportError> {
            let before = out.len();
            self.inner.poll(s, out)?;
            self.stop_taken |= out[before..].iter().any(|r| r.topic.kind == TopicKind::Estop);
            Ok(())
        }
        fn declare_alive(&mut self, p: Peer) -> Result<(), TransportError> {
            self.inner.declare_alive(p)
        }
        fn undeclare_alive(&mut self, p: Peer) -> Result<(), TransportError> {
            self.inner.undeclare_alive(p)
        }
        fn watch_liveliness(&mut self) -> Result<(), TransportError> {
            self.inner.watch_liveliness()
        }
        fn poll_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
            self.inner.poll_liveliness(out)
        }
        fn wait(&mut self, t: Duration) -> Result<bool, TransportError> {
            self.inner.wait(t)
        }
        fn serve_status(&mut self, p: Peer, json: Vec<u8>) -> Result<(), TransportError> {
            self.inner.serve_status(p, json)
        }
        fn answer_status_queries(&mut self, p: Peer, b: &mut dyn FnMut() -> Vec<u8>) -> Result<usize, TransportError> {
            self.inner.answer_status_queries(p, b)
        }
        fn query_status(&mut self, p: Peer, t: Duration) -> Result<Option<Vec<u8>>, TransportError> {
            self.stop_across_at_query.push(self.stop_taken);
            if self.stop_across_at_query.len() == 1 {
                // Pressed while the gateway waits on this query.
                self.presser.publish(&Topic::bank(TopicKind::Estop), b"stop")?;
            }
            self.inner.query_status(p, t)
        }
    }

    #[test]
    fn a_stop_pressed_while_the_gateway_waits_on_a_status_query_goes_across_before_the_next_query() {
        let local_bus = InProcBus::new();
        let wide_bus = InProcBus::new();
        let mut wide = wide_bus.endpoint();
        let wide_stops = wide.subscribe(TopicFilter::all(TopicKind::Estop)).unwrap();
        let mut local =
            SlowLocal { inner: local_bus.endpoint(), presser: local_bus.endpoint(), stop_taken: false, stop_across_at_query: Vec::new() };
        let mut gw_wide = wide_bus.endpoint();
        let mut asker = wide_bus.endpoint();
        // Two arms on this host, each answering status queries.
        let mut arms: Vec<_> = (1..=2).map(|_| local_bus.endpoint()).collect();
        for (i, a) in arms.iter_mut().enumerate() {
            let peer = Peer::Arm(ArmId(i as u16 + 1));
            a.declare_alive(peer).unwrap();
            a.serve_status(peer, b"{}".to_vec()).unwrap();
        }
        let mut g = Gateway::start(&mut local, &mut gw_wide).unwrap();
        // The first turn asks each arm for the status it serves remotely.
        g.turn(&mut local, &mut gw_wide).unwrap();
        for arm in [1, 2] {
            let _ = asker.query_status(Peer::Arm(ArmId(arm)), Duration::ZERO);
        }
        g.turn(&mut local, &mut gw_wide).unwrap();
        let at = &local.stop_across_at_query;
        assert!(at.len() >= 2, "both arms asked: {at:?}");
        assert_eq!(at[..2], [false, true], "the stop waited behind the other query: {at:?}");
        let mut got = Vec::new();
        wide.poll(wide_stops, &mut got).unwrap();
        assert_eq!(got.len(), 1, "the stop went across once");
    }
}
