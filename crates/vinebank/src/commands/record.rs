//! `vinebank record`: joins a running bank over Zenoh as a passive observer
//! and records it for Rerun until SIGINT or SIGTERM.

use crate::shared::Context;
use crate::shared::deploy::{DeployArgs, Patience, open_transport, stop_on_signals};
use crate::shared::view::{ViewArgs, open_view_for, view_summary};
use anyhow::{Result, bail, ensure};
use clap::Args;
use vinebank_view::{RecordOptions, ViewClock, run_recorder};

/// `vinebank record ...`
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Where the recording goes (--rrd, --connect or --spawn).
    #[command(flatten)]
    pub view: ViewArgs,
    /// Seconds between flushes of the recording to its sink (the file is valid up to the last one).
    #[arg(long, default_value_t = 1.0)]
    pub flush_s: f64,
    /// Stop once the coordinator says the harvest is finished.
    #[arg(long)]
    pub exit_when_done: bool,
}

/// `vinebank record`
pub fn run(ctx: &Context, args: &RecordArgs) -> Result<()> {
    ensure!(args.flush_s.is_finite() && args.flush_s > 0.0, "--flush-s {} must be a positive number of seconds", args.flush_s);
    let bank = ctx.deploy_bank(&args.deploy)?;
    let Some(view) = open_view_for(&args.view, &bank, ViewClock::Wall)? else {
        bail!("record needs somewhere to put the recording: --rrd FILE, --connect URL or --spawn");
    };
    let stop = stop_on_signals()?;
    let mut transport = open_transport(&bank, &format!("record {}", std::process::id()), Patience::UntilStopped(&stop))?;
    say!("record {}: recording bank {} ({} arms); Ctrl-C stops", std::process::id(), bank.name, bank.arms.len());
    let opts = RecordOptions {
        frame_period_s: 1.0 / args.view.view_rate_hz,
        flush_period_s: args.flush_s,
        exit_when_done: args.exit_when_done,
        ..RecordOptions::default()
    };
    let on_flush = Box::new(|n: vinebank_view::FlushNote| {
        say!("record: flushed {} frames up to t={:.3} ({} dropped)", n.frames, n.last_frame_s, n.dropped);
    });
    let s = run_recorder(&mut transport, &bank, view, &opts, &stop, on_flush)?;
    say!(
        "vinebank record: bank {}, {:.1} s; {} messages, {} malformed, {} coordinator books; {} frames dropped (writer behind)\n{}",
        bank.name,
        s.duration_s,
        s.messages,
        s.malformed,
        s.statuses,
        s.frames_dropped,
        view_summary(&args.view, &s.view, s.duration_s)
    );
    Ok(())
}
