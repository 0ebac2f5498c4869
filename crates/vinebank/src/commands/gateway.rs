//! `vinebank gateway`: joins a host's iceoryx2 processes to the bank's Zenoh.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, bus_settings, open_local_bus, open_transport, stop_on_signals};
use anyhow::Result;
use vinebank_transport::Transport;

/// `vinebank gateway` arguments.
#[derive(Debug, clap::Args)]
pub struct GatewayArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// An arm computer's gateway: export only these arms' keys (state,
    /// outcomes, heartbeats, tip samples, liveliness, status) and the stop
    /// and its release, e.g. `--arms 1,2,3`. Without: every key (the
    /// coordinator's host).
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub arms: Option<Vec<u16>>,
}

/// `vinebank gateway`
pub fn run(ctx: &Context, args: &GatewayArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let exports: Option<Vec<vinebank_msg::ArmId>> = match &args.arms {
        Some(ids) => {
            for &a in ids {
                crate::shared::context::check_arm(&bank, a)?;
            }
            Some(ids.iter().map(|&a| vinebank_msg::ArmId(a)).collect())
        }
        None => None,
    };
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
    let s = vinebank_node::run_gateway(local, remote, &stop, turn, exports.as_deref(), &|line| say!("gateway {pid}: {line}"))?;
    say!(
        "gateway {}: stopped: {} messages to Zenoh, {} from Zenoh, {} status answers, {} local messages not exported",
        std::process::id(),
        s.to_remote,
        s.to_local,
        s.status_answers,
        s.not_exported
    );
    Ok(())
}
