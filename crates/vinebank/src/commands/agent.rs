//! `vinebank agent`: one arm's agent (control loop, state, liveliness, watchdog) until SIGINT or SIGTERM.

use crate::shared::Context;
use crate::shared::context::check_arm;
use crate::shared::deploy::{DeployArgs, stop_on_signals, transport_name, with_local_transport};
use crate::shared::parse;
use anyhow::Result;
use clap::Args;
use vinebank_config::BankConfig;

/// `vinebank agent ...`
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// The bank.
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm of the bank.
    #[arg(long)]
    pub arm: u16,
    /// The arm driver: `sim` (the simulated arm), or
    /// `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]` (a real arm's
    /// board, or the firmware emulator's pty; default 921600 baud, 200 Hz
    /// link rate, 100 ms watchdog). See docs/serial-protocol.md.
    #[arg(long, default_value = "sim", value_parser = parse::driver)]
    pub driver: vinebank_node::DriverSpec,
    /// Noise seed of the simulated arm.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `vinebank agent`
pub fn run(ctx: &Context, args: &AgentArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    check_arm(&bank, args.arm)?;
    let stop = stop_on_signals()?;
    let info = vinebank_node::ProcessInfo::started(&bank.name, &format!("agent-{}", args.arm));
    say!(
        "agent {}: arm {} of bank {} up ({} Hz control, {}; start {}, wire version {})",
        std::process::id(),
        args.arm,
        bank.name,
        match &args.driver {
            vinebank_node::DriverSpec::Serial(serial) => serial.rate_hz,
            vinebank_node::DriverSpec::Sim => control_rate_hz(&bank, args.arm),
        },
        transport_name(&bank),
        info.starts,
        vinebank_msg::WIRE_VERSION
    );
    if let vinebank_node::DriverSpec::Serial(serial) = &args.driver {
        say!(
            "agent {}: arm {} on serial:{} ({} baud, {} Hz link, controllers at the link rate)",
            std::process::id(),
            args.arm,
            serial.device,
            serial.baud,
            serial.rate_hz
        );
    }
    let s = with_local_transport!(&bank, &format!("agent {}", std::process::id()), &stop, |t| vinebank_node::run_agent_driven(
        t,
        &bank,
        args.arm,
        &args.driver,
        args.seed,
        &stop,
        &info
    )?);
    say!(
        "agent {}: arm {} stopped: {} picks; control period jitter p50 {:.0} us, p99 {:.0} us, max {:.0} us over {} periods ({} scheduling); {} overruns; {} malformed",
        std::process::id(),
        args.arm,
        s.picks,
        s.timing.jitter_p50_us,
        s.timing.jitter_p99_us,
        s.timing.jitter_max_us,
        s.timing.ticks,
        if s.realtime { "real-time" } else { "normal" },
        s.timing.overruns,
        s.malformed
    );
    Ok(())
}

fn control_rate_hz(bank: &BankConfig, arm: u16) -> f64 {
    bank.arm(arm).map_or(0.0, |a| 1.0 / a.config.control_period_s())
}
