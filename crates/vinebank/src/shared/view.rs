//! Where a Rerun recording goes (`sim`, `record`, the plan benchmark) and the line that says where it went.

use anyhow::{Result, ensure};
use clap::Args;
use std::path::PathBuf;
use vinebank_config::BankConfig;
use vinebank_view::{BankView, ViewClock, ViewSink, ViewStats};

/// Where a Rerun recording goes (`sim` and `record`).
#[derive(Debug, Args, Clone)]
pub struct ViewArgs {
    /// Write a Rerun recording (.rrd); open it with `rerun FILE`.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Start a Rerun viewer here and stream to it (needs `rerun` on the PATH).
    #[arg(long, conflicts_with_all = ["rrd", "connect"])]
    pub spawn: bool,
    /// Stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL", conflicts_with = "rrd")]
    pub connect: Option<String>,
    /// Frames per second of the view (bodies, targets, plots), in simulated time for `sim`.
    #[arg(long, default_value_t = 30.0)]
    pub view_rate_hz: f64,
}

/// Opens the Rerun view the arguments ask for (none without --rrd, --spawn or --connect).
pub fn open_view_for(view: &ViewArgs, bank: &BankConfig, clock: ViewClock) -> Result<Option<BankView>> {
    ensure!(
        view.view_rate_hz.is_finite() && view.view_rate_hz > 0.0 && view.view_rate_hz <= 1000.0,
        "--view-rate-hz {} must be in (0, 1000]",
        view.view_rate_hz
    );
    let sink = if let Some(path) = &view.rrd {
        ViewSink::File(path.clone())
    } else if let Some(url) = &view.connect {
        ViewSink::Connect(url.clone())
    } else if view.spawn {
        ViewSink::Spawn
    } else {
        return Ok(None);
    };
    Ok(Some(BankView::open(&sink, bank, clock)?))
}

/// Prints where the recording went and how big it is.
pub fn print_view_summary(view: &ViewArgs, v: &ViewStats, covered_s: f64) {
    println!("{}", view_summary(view, v, covered_s));
}

/// Where the recording went and how big it is, as one line.
pub fn view_summary(view: &ViewArgs, v: &ViewStats, covered_s: f64) -> String {
    let what = format!("{} frames, {} bodies, {} apple updates, {} events", v.frames, v.bodies, v.apple_updates, v.events);
    match &view.rrd {
        Some(path) => {
            let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            let per_min = if covered_s > 0.0 { bytes as f64 / (covered_s / 60.0) } else { 0.0 };
            format!(
                "  recording             {} ({:.1} MB, {:.2} MB per minute covered; {what}); view it with `rerun {}`",
                path.display(),
                bytes as f64 / 1e6,
                per_min / 1e6,
                path.display()
            )
        }
        None => format!("  view                  streamed to the viewer ({what})"),
    }
}
