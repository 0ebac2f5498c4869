//! `vinebank model`: the paper's kinematic model (eq. 1 and 2) and its inverse.

use crate::shared::Context;
use crate::shared::parse::triple;
use anyhow::{Context as _, Result, ensure};
use clap::{Args, Subcommand};
use serde_json::json;
use vinebank_config::ArmConfig;
use vinebank_model::PaperModel;

/// `vinebank model ...`
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Which direction.
    #[command(subcommand)]
    pub direction: ModelCommand,
}

/// `vinebank model ...`
#[derive(Debug, Clone, Copy, Subcommand)]
pub enum ModelCommand {
    /// Motor angles -> pitch, rotation, sector. Prints JSON.
    Forward {
        /// Motor angles 1,2,3 in degrees (one must be 0).
        #[arg(long, value_name = "A,B,C", value_parser = triple, allow_hyphen_values = true)]
        phi_deg: [f64; 3],
        /// Model coefficient (default: from the arm config).
        #[arg(long, allow_hyphen_values = true)]
        k: Option<f64>,
    },
    /// Pitch and rotation -> motor angles of the sector's two motors. Prints JSON.
    Inverse {
        /// Pitch alpha, degrees (0..90).
        #[arg(long, allow_hyphen_values = true)]
        pitch_deg: f64,
        /// Rotation theta, degrees.
        #[arg(long, allow_hyphen_values = true)]
        rotation_deg: f64,
        /// Model coefficient (default: from the arm config).
        #[arg(long, allow_hyphen_values = true)]
        k: Option<f64>,
    },
}

fn model_with_k(config: &ArmConfig, k: Option<f64>) -> Result<PaperModel> {
    let mut m = config.model();
    if let Some(k) = k {
        m.k = k;
    }
    ensure!(m.k.is_finite() && m.k > 0.0, "--k {} must be a positive number", m.k);
    Ok(m)
}

pub fn run(ctx: &Context, args: &ModelArgs) -> Result<()> {
    let config = ctx.arm();
    match args.direction {
        ModelCommand::Forward { phi_deg, k } => {
            let m = model_with_k(config, k)?;
            let f = m.forward(phi_deg).context("forward model")?;
            println!("{}", json!({"pitch_deg": f.pitch_deg, "rotation_deg": f.rotation_deg, "sector": f.sector.number()}));
        }
        ModelCommand::Inverse { pitch_deg, rotation_deg, k } => {
            let m = model_with_k(config, k)?;
            let inv = m.inverse(pitch_deg, rotation_deg).context("inverse model")?;
            println!("{}", json!({"phi_deg": inv.phi_deg, "sector": inv.sector.number()}));
        }
    }
    Ok(())
}
