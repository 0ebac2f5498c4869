//! Liveliness: one iceoryx2 node per declared peer, and the watcher that
//! finds peers alive or gone (`/proc` between full node listings) and
//! removes what dead processes left behind.

use super::wake::LIVENESS_EVENT;
use super::{Iceoryx2Transport, err, node_name};
use crate::tuning::{FULL_LIST_PERIOD, LIVENESS_CHECK};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::time::Instant;
use vinebank_transport::{LivelinessEvent, Peer, TransportError};

/// A peer seen alive: its process and node.
pub(super) struct Watched {
    pid: u32,
    node: u128,
}

/// Whether process `pid` runs (exists, and is not a zombie).
pub(super) fn process_alive(pid: u32) -> bool {
    if pid == 0 {
        return true; // unknown: leave it to the node listing
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // "pid (comm) S ...": the state follows the last ')'.
        Ok(stat) => {
            stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next()).is_none_or(|state| state != 'Z' && state != 'X')
        }
        Err(_) => !std::path::Path::new("/proc/self").exists(), // no /proc: cannot tell here
    }
}

impl<S: Service> Iceoryx2Transport<S> {
    /// Declares `peer` alive: creates its alive node (idempotent) and wakes
    /// the watchers.
    pub(super) fn declare_alive_node(&mut self, peer: Peer) -> Result<(), TransportError> {
        if self.alive_nodes.contains_key(&peer) {
            return Ok(());
        }
        let node = NodeBuilder::new()
            .name(&node_name(&alive_name(&self.settings.bank, peer)).map_err(|e| err("alive name", e))?)
            .config(self.node.config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| err("alive node", e))?;
        self.alive_nodes.insert(peer, node);
        let _ = self.notifier.notify_with_custom_event_id(LIVENESS_EVENT);
        Ok(())
    }

    /// Withdraws `peer`: drops its alive node and wakes the watchers.
    pub(super) fn undeclare_alive_node(&mut self, peer: Peer) -> Result<(), TransportError> {
        self.alive_nodes.remove(&peer);
        let _ = self.notifier.notify_with_custom_event_id(LIVENESS_EVENT);
        Ok(())
    }

    /// Starts watching the bank's peers, with a listing at once.
    pub(super) fn start_watching(&mut self) -> Result<(), TransportError> {
        self.watching = true;
        self.check_liveness(true)
    }

    /// Moves the liveliness events found so far into `out`, checking first.
    pub(super) fn drain_liveliness(&mut self, out: &mut Vec<LivelinessEvent>) -> Result<(), TransportError> {
        self.check_liveness(false)?;
        out.extend(self.events.drain(..));
        Ok(())
    }

    pub(super) fn check_liveness(&mut self, force: bool) -> Result<(), TransportError> {
        if !self.watching {
            return Ok(());
        }
        self.full_list_due |= force;
        if !self.events.is_empty() {
            // Whatever is found out now can wait until the runner has heard
            // what is already known: a full listing (tens of milliseconds in
            // a debug build) must not hold a `Gone` back.
            return Ok(());
        }
        if !self.stale.is_empty() {
            for view in self.stale.drain(..) {
                // A dead process's ports stay in the services until someone
                // removes them; a reader that died must not hold back publishers.
                self.dead_nodes.remove(&view.id().value());
                let who = view.details().as_ref().map_or_else(
                    || "a dead process".to_owned(),
                    |d| format!("dead process {} ({})", d.process_id().value(), d.name().as_str()),
                );
                if view.try_remove_stale_resources().is_ok() {
                    self.counters.dead_nodes_removed.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    self.notices.push(format!("iceoryx2: removed what {who} left on the bus"));
                }
            }
        }
        let now = Instant::now();
        let full_due = self.full_list_due || self.last_full_list.is_none_or(|t| now.duration_since(t) >= FULL_LIST_PERIOD);
        if full_due {
            return self.list_nodes();
        }
        if self.last_liveness.is_some_and(|t| now.duration_since(t) < LIVENESS_CHECK) {
            return Ok(());
        }
        // Between full listings (which cost milliseconds for a bank's
        // nodes), look only at the processes of the peers seen alive: a
        // SIGKILLed process is gone from /proc (or a zombie) at once.
        let mut died = Vec::new();
        for (peer, w) in &self.seen_alive {
            if !process_alive(w.pid) {
                died.push(*peer);
            }
        }
        for peer in died {
            if let Some(w) = self.seen_alive.remove(&peer) {
                self.dead_nodes.insert(w.node);
                self.events.push_back(LivelinessEvent::Gone(peer));
                self.full_list_due = true; // clean up after it at the next turn
            }
        }
        self.last_liveness = Some(Instant::now());
        Ok(())
    }

    /// Lists the nodes: who is alive, who is new, and what the dead left behind.
    fn list_nodes(&mut self) -> Result<(), TransportError> {
        let prefix = format!("vinebank/{}/alive/", self.settings.bank);
        let mut alive: BTreeMap<Peer, Watched> = BTreeMap::new();
        let mut dead = Vec::new();
        let dead_nodes = &self.dead_nodes;
        Node::<S>::list(self.node.config(), |state| {
            match state {
                NodeState::Alive(view) => {
                    let node = view.id().value();
                    if let Some(d) = view.details().as_ref()
                        && let Some(peer) = peer_of_name(d.name().as_str(), &prefix)
                        && !dead_nodes.contains(&node)
                    {
                        let pid = u32::try_from(d.process_id().value()).unwrap_or(0);
                        // A zombie still holds its node's locks: iceoryx2 calls it alive.
                        if process_alive(pid) {
                            alive.insert(peer, Watched { pid, node });
                        }
                    }
                }
                NodeState::Dead(view) => dead.push(view),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err("node list", e))?;
        for gone in self.seen_alive.keys().filter(|p| !alive.contains_key(p)) {
            self.events.push_back(LivelinessEvent::Gone(*gone));
        }
        for new in alive.keys().filter(|p| !self.seen_alive.contains_key(p)) {
            self.events.push_back(LivelinessEvent::Alive(*new));
        }
        self.seen_alive = alive;
        // Removed at the next turn with nothing to report (see `stale`).
        self.stale = dead;
        self.full_list_due = false;
        self.last_full_list = Some(Instant::now());
        self.last_liveness = self.last_full_list;
        Ok(())
    }
}

/// Removes what SIGKILLed processes left behind under `config`'s prefix.
pub(crate) fn remove_dead_nodes<S: Service>(config: &Config) {
    let mut dead = Vec::new();
    let _ = Node::<S>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
}

fn peer_of_name(name: &str, prefix: &str) -> Option<Peer> {
    match name.strip_prefix(prefix)? {
        "coordinator" => Some(Peer::Coordinator),
        rest => rest.strip_prefix("arm/")?.parse().ok().map(|a| Peer::Arm(vinebank_msg::ArmId(a))),
    }
}

fn alive_name(bank: &str, peer: Peer) -> String {
    match peer {
        Peer::Arm(a) => format!("vinebank/{bank}/alive/arm/{}", a.0),
        Peer::Coordinator => format!("vinebank/{bank}/alive/coordinator"),
    }
}
