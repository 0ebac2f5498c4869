//! `vinebank emulator`: one arm's board emulated on a pseudo-terminal (the serial protocol, the plant, the tracker), with a real link's faults.

use crate::shared::Context;
use crate::shared::context::check_arm;
use crate::shared::deploy::{DeployArgs, stop_on_signals, with_local_transport};
use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;

/// `vinebank emulator ...`
#[derive(Debug, Args)]
pub struct EmulatorArgs {
    /// The bank (for the arm's plant, and the bus its scene and tracker use).
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm's board.
    #[arg(long)]
    pub arm: u16,
    /// Path to link to the pseudo-terminal the board answers on (the
    /// agent's `--driver serial:PATH`).
    #[arg(long, value_name = "PATH")]
    pub pty: PathBuf,
    /// The board's watchdog: no valid frame for this long and it holds, ms.
    #[arg(long, default_value_t = 100)]
    pub watchdog_ms: u16,
    /// Probability that each byte, either way, is lost.
    #[arg(long, default_value_t = 0.0)]
    pub drop_bytes: f64,
    /// Probability that each byte, either way, has a bit flipped.
    #[arg(long, default_value_t = 0.0)]
    pub corrupt_bytes: f64,
    /// The board stalls (no frames in or out) at this time after start, s...
    #[arg(long, value_name = "S")]
    pub stall_at: Option<f64>,
    /// ...for this long, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub stall_for: f64,
    /// The board restarts at this time after start, s.
    #[arg(long, value_name = "S")]
    pub reset_at: Option<f64>,
    /// The board's hardware stop is pressed at this time after start, s...
    #[arg(long, value_name = "S")]
    pub estop_at: Option<f64>,
    /// ...for this long, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub estop_for: f64,
    /// Play no tracker: the agent then estimates its tip from the encoders.
    #[arg(long)]
    pub no_tracker: bool,
    /// The protocol version the board's frames carry (another one tests a mismatch).
    #[arg(long, default_value_t = vinebank_serial::PROTOCOL_VERSION)]
    pub protocol_version: u8,
    /// Plant noise and fault draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `vinebank emulator`
pub fn run(ctx: &Context, args: &EmulatorArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    check_arm(&bank, args.arm)?;
    for (name, p) in [("--drop-bytes", args.drop_bytes), ("--corrupt-bytes", args.corrupt_bytes)] {
        if !(0.0..=1.0).contains(&p) {
            bail!("{name} {p}: a probability is between 0 and 1");
        }
    }
    let stop = stop_on_signals()?;
    let faults = vinebank_sim::EmulatorFaults {
        drop_byte_probability: args.drop_bytes,
        corrupt_byte_probability: args.corrupt_bytes,
        stall: args.stall_at.map(|at| (at, args.stall_for)),
        reset_at_s: args.reset_at,
        estop: args.estop_at.map(|at| (at, args.estop_for)),
        protocol_version: args.protocol_version,
    };
    let opts = vinebank_node::EmulatorOptions {
        arm: args.arm,
        pty_link: args.pty.clone(),
        watchdog_ms: args.watchdog_ms,
        faults,
        seed: args.seed,
        tracker: !args.no_tracker,
    };
    let pid = std::process::id();
    let s = with_local_transport!(&bank, &format!("emulator {pid}"), &stop, |t| vinebank_node::run_emulator(
        t,
        &bank,
        &opts,
        &stop,
        &mut |pty| {
            say!(
                "emulator {pid}: arm {} board on {} (pty {}), protocol version {}, watchdog {} ms",
                args.arm,
                args.pty.display(),
                pty.display(),
                args.protocol_version,
                args.watchdog_ms
            );
        }
    )?);
    say!(
        "emulator {pid}: arm {} stopped: {} frames in, {} corrupt frames dropped, {} bytes dropped, {} corrupted, {} resets, {} tip samples, fruit in the gripper: {}",
        args.arm,
        s.counts.frames_in,
        s.counts.corrupt_frames_in,
        s.counts.bytes_dropped,
        s.counts.bytes_corrupted,
        s.counts.resets,
        s.tip_samples,
        if s.fruit_in_gripper { "yes" } else { "no" }
    );
    Ok(())
}
