//! `vinebank bench [sim|net|serial|replan|plan]`: every benchmark, each
//! printing its figures against a baseline measured in the same run. A bare
//! `vinebank bench` is `bench sim`.

pub mod net;
pub mod plan;
pub mod replan;
pub mod serial;
pub mod sim;

use crate::shared::Context;
use anyhow::Result;
use clap::{Args, Subcommand};

/// `vinebank bench ...`
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    /// Which benchmark (none: the simulation's speed).
    #[command(subcommand)]
    pub which: Option<BenchCommand>,
    /// A bare `vinebank bench`'s arguments: those of `bench sim`.
    #[command(flatten)]
    pub sim: sim::SimBenchArgs,
}

/// The benchmarks.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Simulation speed per arm count against the bare arms stepped alone (a bare `vinebank bench`).
    Sim(sim::SimBenchArgs),
    /// Deployment: control-loop jitter, state latency, coordinator capacity, the buses, a bank's load.
    Net(net::NetBenchArgs),
    /// The serial path against the firmware emulator on a pty, beside a bare pty echo.
    Serial(serial::SerialBenchArgs),
    /// Re-plan latency of one coordinator core with many apples in view, and a detection burst's intake.
    Replan(replan::ReplanBenchArgs),
    /// The same seeded scenes through every planning policy, against each run's upper bounds.
    Plan(plan::PlanBenchArgs),
}

/// Runs the benchmark asked for.
pub fn run(ctx: &Context, args: &BenchArgs) -> Result<()> {
    match &args.which {
        None => sim::run(&args.sim),
        Some(BenchCommand::Sim(a)) => sim::run(a),
        Some(BenchCommand::Net(a)) => net::run(a),
        Some(BenchCommand::Serial(a)) => serial::run(a),
        Some(BenchCommand::Replan(a)) => replan::run(a),
        Some(BenchCommand::Plan(a)) => plan::run(ctx, a),
    }
}

/// Runs a benchmark under its old name (`bench-net`, `bench-replan`,
/// `plan-bench`), after saying its new one: the old names go in the next release.
pub fn run_renamed(old: &str, new: &str, run: impl FnOnce() -> Result<()>) -> Result<()> {
    say!("note: `vinebank {old}` is now `vinebank {new}`; the old name goes in the next release");
    run()
}
