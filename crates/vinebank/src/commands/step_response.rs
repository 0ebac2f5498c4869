//! `vinebank step-response`: plant and controllers run to one target, and how they settle.

use crate::shared::Context;
use crate::shared::parse::triple;
use anyhow::{Context as _, Result, bail, ensure};
use clap::Args;
use nalgebra::Vector3;
use std::path::PathBuf;
use vinebank_lab::step_response::{self, StepResponseOptions};
use vinebank_model::Workspace;
use vinebank_model::units::psi_to_pa;

/// `vinebank step-response ...`
#[derive(Debug, Args)]
pub struct StepResponseArgs {
    /// Target in the arm frame, metres.
    #[arg(long, value_name = "X,Y,Z", value_parser = triple, allow_hyphen_values = true)]
    pub target: [f64; 3],
    /// PID alone, without the model feedforward (same gains).
    #[arg(long)]
    pub no_feedforward: bool,
    /// Arm pressure, psi (default: the operating pressure).
    #[arg(long)]
    pub pressure_psi: Option<f64>,
    /// How long to run, seconds.
    #[arg(long, default_value_t = 6.0)]
    pub duration_s: f64,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (every 10 ms) as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

pub fn run(ctx: &Context, args: &StepResponseArgs) -> Result<()> {
    let config = ctx.arm();
    let [x, y, z] = args.target;
    let target = Vector3::new(x, y, z);
    let ws: Workspace = config.workspace();
    ws.check(&target, None).map_err(|why| anyhow::anyhow!("--target {x},{y},{z} is unreachable: {why}"))?;
    let mut opts = StepResponseOptions::new(config, target);
    opts.feedforward = !args.no_feedforward;
    opts.seed = args.seed;
    ensure!(args.duration_s.is_finite() && args.duration_s > 0.5, "--duration-s {} must be more than 0.5", args.duration_s);
    opts.duration_s = args.duration_s;
    if let Some(psi) = args.pressure_psi {
        let limit = config.pressure.operating_limit_psi;
        if !(psi.is_finite() && psi > 0.0 && psi <= limit) {
            bail!("--pressure-psi {psi} is outside (0, {limit}] (the operating limit in the arm config)");
        }
        opts.pressure_pa = psi_to_pa(psi);
    }
    let r = step_response::run(config, &opts);
    if let Some(path) = &args.csv {
        let mut w = csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
        w.write_record([
            "t_s",
            "x_m",
            "y_m",
            "z_m",
            "pitch_deg",
            "rotation_deg",
            "length_m",
            "phi1_deg",
            "phi2_deg",
            "phi3_deg",
            "error_m",
        ])?;
        for s in &r.trajectory {
            let row = [
                s.t_s,
                s.tip_m[0],
                s.tip_m[1],
                s.tip_m[2],
                s.pitch_deg,
                s.rotation_deg,
                s.length_m,
                s.motor_deg[0],
                s.motor_deg[1],
                s.motor_deg[2],
                s.error_m,
            ];
            w.write_record(row.iter().map(|v| format!("{v:.6}")))?;
        }
        w.flush().with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        let settle = r.settling_time_s.map_or("never (within the run)".to_owned(), |t| format!("{t:.3} s"));
        println!("target            {x:.3}, {y:.3}, {z:.3} m (arm frame), feedforward {}", if r.feedforward { "on" } else { "off" });
        println!("settling time     {settle}");
        println!(
            "steady-state err  {:.4} m, pitch {:.2} deg, rotation {:.2} deg",
            r.steady_state_error_m, r.steady_state_error_pitch_deg, r.steady_state_error_rotation_deg
        );
        println!("overshoot         {:.4} m", r.overshoot_m);
    }
    Ok(())
}
