//! `vinebank estop`: engages (or releases) the emergency stop of a running bank.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport};
use crate::tuning::TOOL_PATIENCE;
use anyhow::{Result, bail};
use clap::Args;
use std::time::{Duration, Instant};
use vinebank_msg::{EmergencyStop, Message, encode};
use vinebank_transport::Transport;

/// `vinebank estop ...`
#[derive(Debug, Args)]
pub struct EstopArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Release the stop instead of engaging it.
    #[arg(long)]
    pub release: bool,
    /// Why (logged by the arms).
    #[arg(long, default_value = "operator")]
    pub reason: String,
}

/// `vinebank estop`
pub fn run(ctx: &Context, args: &EstopArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let mut t = open_transport(&bank, "estop", Patience::Within(TOOL_PATIENCE))?;
    let issued_s = vinebank_node::wall_now_s();
    let m = Message::EmergencyStop(EmergencyStop { engaged: !args.release, reason: args.reason.clone(), issued_s });
    // A put before the arms' subscriptions are known here would be lost.
    let deadline = Instant::now() + Duration::from_secs(3);
    while !t.has_subscribers(&m.topic())? {
        if Instant::now() > deadline {
            bail!("no arm of bank {} listens for the emergency stop", bank.name);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    t.publish(&m.topic(), &encode(&m))?;
    say!("emergency stop {}", if args.release { "released" } else { "engaged" });
    Ok(())
}
