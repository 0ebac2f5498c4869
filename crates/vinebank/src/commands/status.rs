//! `vinebank status`: asks a running bank for the coordinator's (or one arm's) JSON status.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport};
use crate::tuning::TOOL_PATIENCE;
use anyhow::{Context as _, Result, bail};
use clap::Args;
use std::time::Duration;
use vinebank_msg::ArmId;
use vinebank_transport::{Peer, Transport};

/// `vinebank status ...`
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// One arm's status instead of the coordinator's.
    #[arg(long)]
    pub arm: Option<u16>,
    /// How long to wait for an answer, ms.
    #[arg(long, default_value_t = 3000)]
    pub timeout_ms: u64,
}

/// `vinebank status`
pub fn run(ctx: &Context, args: &StatusArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let mut t = open_transport(&bank, "status", Patience::Within(TOOL_PATIENCE))?;
    let (peer, who) = match args.arm {
        Some(a) => (Peer::Arm(ArmId(a)), format!("arm {a}")),
        None => (Peer::Coordinator, "the coordinator".to_owned()),
    };
    let timeout = Duration::from_millis(args.timeout_ms);
    let Some(json) = t.query_status(peer, timeout)? else {
        bail!("no answer from {who} of bank {} within {} ms (is it running, and is the router reachable?)", bank.name, args.timeout_ms);
    };
    let value: serde_json::Value = serde_json::from_slice(&json).context("the status answer is not JSON")?;
    println!("{}", serde_json::to_string_pretty(&value)?);
    Ok(())
}
