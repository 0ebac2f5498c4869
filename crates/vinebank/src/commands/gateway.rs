//! `vinebank gateway`: joins a host's iceoryx2 processes to the bank's Zenoh.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, bus_settings, open_local_bus, open_transport, stop_on_signals};
use anyhow::Result;
use vinebank_transport::Transport;

/// `vinebank gateway`
pub fn run(ctx: &Context, args: &DeployArgs) -> Result<()> {
    let bank = ctx.deploy_bank(args)?;
    let stop = stop_on_signals()?;
    let mut local = open_local_bus(&bank)?;
    let mut remote = open_transport(&bank, &format!("gateway {}", std::process::id()), Patience::UntilStopped(&stop))?;
    // Zenoh's arrivals wake the gateway's wait on the bus: it never polls.
    let turn = match local.waker() {
        Some(w) => {
            remote.on_arrival(w);
            vinebank_node::tuning::GATEWAY_IDLE
        }
        None => vinebank_node::tuning::GATEWAY_TURN,
    };
    say!("gateway {}: bank {} iceoryx2 prefix {} <-> Zenoh", std::process::id(), bank.name, bus_settings(&bank).prefix);
    let pid = std::process::id();
    let s = vinebank_node::run_gateway(local, remote, &stop, turn, &|line| say!("gateway {pid}: {line}"))?;
    say!(
        "gateway {}: stopped: {} messages to Zenoh, {} from Zenoh, {} status answers",
        std::process::id(),
        s.to_remote,
        s.to_local,
        s.status_answers
    );
    Ok(())
}
