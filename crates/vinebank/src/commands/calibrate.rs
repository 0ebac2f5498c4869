//! `vinebank calibrate`: the paper's sweeps on a real (or emulated) arm, and its fitted k, sag stiffness and speed law written into an arm config.

use crate::shared::Context;
use crate::shared::context::check_arm;
use crate::shared::deploy::{DeployArgs, stop_on_signals, with_local_transport};
use crate::shared::parse;
use anyhow::{Context as _, Result, bail};
use clap::Args;
use std::path::PathBuf;

/// `vinebank calibrate ...`
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The bank (for the arm's mount and config, and the bus its tracker uses).
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// Which arm.
    #[arg(long)]
    pub arm: u16,
    /// The arm's board: `serial:<device>[,baud=N][,rate=HZ][,timeout_ms=N]`.
    #[arg(long, value_parser = parse::driver)]
    pub driver: vinebank_node::DriverSpec,
    /// Where to write the calibrated arm config (the input arm config with
    /// the fitted values in place).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Print the fit as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `vinebank calibrate`
pub fn run(ctx: &Context, args: &CalibrateArgs) -> Result<()> {
    let bank = ctx.deploy_bank(&args.deploy)?;
    check_arm(&bank, args.arm)?;
    let vinebank_node::DriverSpec::Serial(serial) = &args.driver else {
        bail!("calibration drives a real arm's board: --driver serial:<device>");
    };
    let (text, source) = match ctx.arm_config_path() {
        Some(p) => (std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?, p.display().to_string()),
        None => (vinebank_config::EMBEDDED_ARM_TOML.to_owned(), vinebank_config::EMBEDDED_NAME.to_owned()),
    };
    let stop = stop_on_signals()?;
    let pid = std::process::id();
    say!("calibrate {pid}: arm {} on serial:{} (the sweeps take about a minute; the arm moves)", args.arm, serial.device);
    let fit = with_local_transport!(&bank, &format!("calibrate {pid}"), &stop, |t| vinebank_node::run_calibration(
        t,
        &bank,
        args.arm,
        serial,
        &stop,
        &mut |p, corrected| {
            say!("calibrate {pid}: {:.0} % ({corrected} commands corrected by the limits)", p * 100.0);
        }
    )?);
    let pitch_note = format!("calibrated: {} pitch probes, rms {:.3} deg", fit.pitch_probes, fit.pitch_rms_deg);
    let speed_note = format!("calibrated: {} pressures, R^2 {:.5}", fit.speeds.len(), fit.speed_r2);
    let out = vinebank_config::set_values(
        &text,
        &args.out,
        &[
            ("kinematics.model_k_deg_per_deg", fit.k_deg_per_deg),
            ("gravity.bending_stiffness_nm_per_rad_per_psi", fit.bending_stiffness_nm_per_rad_per_psi),
        ],
        &pitch_note,
    )?;
    let out = vinebank_config::set_values(
        &out,
        &args.out,
        &[
            ("length_drive.extension_speed_per_psi_mps", fit.extension_speed_per_psi_mps),
            ("length_drive.eversion_threshold_psi", fit.eversion_threshold_psi),
        ],
        &speed_note,
    )?;
    let header = format!("# arm {} calibrated by `vinebank calibrate` from {source}\n", args.arm);
    std::fs::write(&args.out, header + &out).with_context(|| format!("{}: cannot write", args.out.display()))?;
    say!(
        "calibrate {pid}: k {:.4} deg/deg, sag stiffness {:.3} N*m/rad/psi (rms {:.3} deg over {} probes); eversion {:.4} m/s/psi above {:.2} psi (R^2 {:.5}); written to {}",
        fit.k_deg_per_deg,
        fit.bending_stiffness_nm_per_rad_per_psi,
        fit.pitch_rms_deg,
        fit.pitch_probes,
        fit.extension_speed_per_psi_mps,
        fit.eversion_threshold_psi,
        fit.speed_r2,
        args.out.display()
    );
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "k_deg_per_deg": fit.k_deg_per_deg,
                "bending_stiffness_nm_per_rad_per_psi": fit.bending_stiffness_nm_per_rad_per_psi,
                "pitch_rms_deg": fit.pitch_rms_deg,
                "pitch_probes": fit.pitch_probes,
                "extension_speed_per_psi_mps": fit.extension_speed_per_psi_mps,
                "eversion_threshold_psi": fit.eversion_threshold_psi,
                "speed_r2": fit.speed_r2,
                "speeds": fit.speeds,
            })
        );
    }
    Ok(())
}
