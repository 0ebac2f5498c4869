//! The command line, as clap sees it: the command enum and the one match
//! that hands each command its arguments. Each command's arguments and
//! work live in its own file under `commands/`.

use crate::commands::bench::{self, BenchArgs};
use crate::commands::{
    agent, calibrate, coordinator, emulator, estop, faults, gateway, keys, model, operator_key, record, router, scene, sim, spec, status,
    step_response, up,
};
use crate::shared::Context;
use crate::shared::deploy::DeployArgs;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// vinebank: a bank of soft-growing arms harvesting apples.
#[derive(Debug, Parser)]
#[command(name = "vinebank", version, about)]
pub struct Cli {
    /// Arm configuration (TOML). Default: the compiled-in config/arm.toml
    /// (for `sim`: the bank's arm file; this replaces it, the bank's overrides still apply).
    #[arg(long, global = true, value_name = "FILE")]
    pub arm_config: Option<PathBuf>,
    /// Run a bank whose Zenoh endpoints are not all on this host without
    /// TLS and credentials (a test network). Also `VINEBANK_INSECURE=1`.
    #[arg(long, global = true)]
    pub insecure: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The paper's kinematic model (eq. 1 and 2) and its inverse.
    Model(model::ModelArgs),
    /// Run plant and controllers to one target and report how they settle.
    StepResponse(step_response::StepResponseArgs),
    /// Simulate a whole multi-arm harvest in one process.
    Sim(sim::SimArgs),
    /// Benchmarks: sim (the default), net, serial, replan, plan.
    Bench(BenchArgs),
    /// The paper's specification beside what the simulated arm measures.
    Spec(spec::SpecArgs),
    /// One arm's agent: control loop, state, liveliness, watchdog.
    Agent(agent::AgentArgs),
    /// The coordinator: assigns apples, re-plans on liveliness.
    Coordinator(coordinator::CoordinatorArgs),
    /// The scene: row, platform and vision of the simulation.
    Scene(scene::SceneArgs),
    /// The bank's Zenoh router (listens where `[zenoh] connect.endpoints` point).
    Router(DeployArgs),
    /// A host's gateway: joins its iceoryx2 processes to the bank's Zenoh (`[transport] local = "iceoryx2"`).
    Gateway(gateway::GatewayArgs),
    /// Router, gateway, scene, coordinator and every agent as child processes; Ctrl-C stops them all.
    Up(up::UpArgs),
    /// Ask a running bank for the coordinator's (or one arm's) JSON status.
    Status(status::StatusArgs),
    /// Run the paper's sweeps on a real (or emulated) arm and write its fitted k, sag stiffness and speed law into an arm config.
    Calibrate(calibrate::CalibrateArgs),
    /// One arm's board, emulated on a pseudo-terminal (the serial protocol, the plant, the tracker), with a real link's faults.
    Emulator(emulator::EmulatorArgs),
    /// Press the emergency stop of a running bank (or, with an operator's key, release the stops in force).
    Estop(estop::EstopArgs),
    /// Make an operator's key for releasing emergency stops, and print its config entry.
    OperatorKey(operator_key::OperatorKeyArgs),
    /// Make a secure bank's certificates and credentials (TLS, a password per process) from config/secure's templates.
    Keys(keys::KeysArgs),
    /// Inject process faults (on loopback) and, as root, network faults (network namespaces) into banks of processes, N trials each, and print the fault table.
    Faults(faults::FaultsArgs),
    /// Join a running bank as a passive observer and record it for Rerun until Ctrl-C.
    Record(record::RecordArgs),
    /// Old name of `bench net`.
    #[command(hide = true)]
    BenchNet(bench::net::NetBenchArgs),
    /// Old name of `bench plan`.
    #[command(hide = true)]
    PlanBench(bench::plan::PlanBenchArgs),
    /// Old name of `bench replan`.
    #[command(hide = true)]
    BenchReplan(bench::replan::ReplanBenchArgs),
}

impl Cli {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        let insecure = self.insecure || std::env::var_os(vinebank_node::process::INSECURE_ENV).is_some_and(|v| v == "1");
        let ctx = Context::load(self.arm_config)?.insecure(insecure);
        match &self.command {
            Command::Model(a) => model::run(&ctx, a),
            Command::StepResponse(a) => step_response::run(&ctx, a),
            Command::Sim(a) => sim::run(&ctx, a),
            Command::Bench(a) => bench::run(&ctx, a),
            Command::Spec(a) => spec::run(&ctx, a),
            Command::Agent(a) => agent::run(&ctx, a),
            Command::Coordinator(a) => coordinator::run(&ctx, a),
            Command::Scene(a) => scene::run(&ctx, a),
            Command::Router(a) => router::run(&ctx, a),
            Command::Gateway(a) => gateway::run(&ctx, a),
            Command::Up(a) => up::run(&ctx, a),
            Command::Status(a) => status::run(&ctx, a),
            Command::Calibrate(a) => calibrate::run(&ctx, a),
            Command::Emulator(a) => emulator::run(&ctx, a),
            Command::Estop(a) => estop::run(&ctx, a),
            Command::OperatorKey(a) => operator_key::run(a),
            Command::Keys(a) => keys::run(&ctx, a),
            Command::Faults(a) => faults::run(&ctx, a),
            Command::Record(a) => record::run(&ctx, a),
            Command::BenchNet(a) => bench::run_renamed("bench-net", "bench net", || bench::net::run(a)),
            Command::PlanBench(a) => bench::run_renamed("plan-bench", "bench plan", || bench::plan::run(&ctx, a)),
            Command::BenchReplan(a) => bench::run_renamed("bench-replan", "bench replan", || bench::replan::run(a)),
        }
    }
}
