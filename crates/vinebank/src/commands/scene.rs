//! `vinebank scene`: the simulation's row, platform and vision as a process of the bank.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, stop_on_signals, transport_name, with_local_transport};
use anyhow::{Context as _, Result};
use clap::Args;
use std::path::PathBuf;

/// `vinebank scene ...`
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Row seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// At exit, write what the scene saw (every pick report) as JSON.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

/// `vinebank scene`
pub fn run(ctx: &Context, args: &SceneArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    let stop = stop_on_signals()?;
    say!("scene {}: bank {} row (seed {}) up ({})", std::process::id(), bank.name, args.seed, transport_name(&bank));
    let r = with_local_transport!(&bank, &format!("scene {}", std::process::id()), &stop, |t| vinebank_node::run_scene(
        t, &bank, args.seed, &stop
    )?);
    say!(
        "scene {}: stopped at x {:.2} m: {} apples picked, {} double picks, {} external apples",
        std::process::id(),
        r.platform_x_m,
        r.picked_by.len(),
        r.double_picks,
        r.apples_external
    );
    if let Some(path) = &args.report {
        std::fs::write(path, serde_json::to_vec_pretty(&r)?).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
