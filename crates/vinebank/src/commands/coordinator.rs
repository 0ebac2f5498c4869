//! `vinebank coordinator`: assigns apples across the bank and re-plans on liveliness, until SIGINT or SIGTERM.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, stop_on_signals, transport_name, with_local_transport};
use crate::shared::harvest_log;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// `vinebank coordinator ...`
#[derive(Debug, Args)]
pub struct CoordinatorArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// At exit, write the harvest log (CSV, one row per detected apple) here, and a per-tree summary beside it.
    #[arg(long, value_name = "FILE")]
    pub harvest_log: Option<PathBuf>,
}

/// `vinebank coordinator`
pub fn run(ctx: &Context, args: &CoordinatorArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let stop = stop_on_signals()?;
    let info = vinebank_node::ProcessInfo::started(&bank.name, "coordinator");
    say!(
        "coordinator {}: bank {} with {} arms up ({}; start {}, epoch {}, wire version {})",
        std::process::id(),
        bank.name,
        bank.arms.len(),
        transport_name(&bank),
        info.starts,
        info.epoch_us,
        vinebank_msg::WIRE_VERSION
    );
    let pid = std::process::id();
    let mut on_finished = |rows: &[vinebank_coordinator::harvest_log::HarvestRow]| {
        if let Some(path) = &args.harvest_log {
            match harvest_log::write(path, rows, &bank) {
                Ok(_) => say!("coordinator {pid}: harvest finished: log written to {}", path.display()),
                Err(e) => say!("coordinator {pid}: harvest finished, but the log could not be written: {e:#}"),
            }
        }
    };
    let s = with_local_transport!(&bank, &format!("coordinator {pid}"), &stop, |t| vinebank_node::run_coordinator_with(
        t,
        &bank,
        &stop,
        &info,
        &mut on_finished
    )?);
    let st = &s.status;
    say!(
        "coordinator {}: stopped: apples {}; {} re-plans (p50 {:.0} us, max {:.0} us); {} malformed messages",
        std::process::id(),
        serde_json::to_string(&st.apples_by_state)?,
        st.replans,
        st.replan_p50_us,
        st.replan_max_us,
        st.malformed_messages
    );
    if let Some(path) = &args.harvest_log {
        let trees = harvest_log::write(path, &s.harvest, &bank)?;
        say!("coordinator {}: harvest log {} (per tree: {})", std::process::id(), path.display(), trees.display());
    }
    Ok(())
}
