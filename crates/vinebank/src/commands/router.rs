//! `vinebank router`: the bank's Zenoh router, listening where `[zenoh] connect.endpoints` point.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, stop_on_signals};
use anyhow::Result;
use std::time::Duration;

/// `vinebank router`
pub fn run(ctx: &Context, args: &DeployArgs) -> Result<()> {
    let bank = ctx.deploy_bank(args)?;
    let stop = stop_on_signals()?;
    let router = vinebank_zenoh::Router::start(&bank.zenoh)?;
    say!("router {}: bank {} routing as {}", std::process::id(), bank.name, router.zid());
    while !stop.is_set() {
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(router);
    say!("router {}: stopped", std::process::id());
    Ok(())
}
