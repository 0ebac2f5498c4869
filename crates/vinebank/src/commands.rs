//! What each subcommand does: parse, call the pure crates, print.

use crate::cli::{Cli, Command, ModelCommand, StepResponseArgs};
use anyhow::{Context, Result, bail, ensure};
use nalgebra::Vector3;
use serde_json::json;
use vinebank_config::ArmConfig;
use vinebank_lab::spec::{self, Figure};
use vinebank_lab::step_response::{self, StepResponseOptions};
use vinebank_model::units::psi_to_pa;
use vinebank_model::{PaperModel, Workspace};

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    let config = match &cli.arm_config {
        Some(path) => ArmConfig::load(path)?,
        None => ArmConfig::embedded_default(),
    };
    match cli.command {
        Command::Model { direction } => model(&config, direction),
        Command::StepResponse(args) => step_response(&config, &args),
        Command::Spec { json } => spec_table(&config, json),
        Command::Sim(args) => crate::sim_cmd::sim(&args, cli.arm_config.as_deref()),
        Command::Bench(args) => crate::sim_cmd::bench(&args),
        Command::Agent(args) => crate::deploy_cmd::agent(&args, cli.arm_config.as_deref()),
        Command::Calibrate(args) => crate::deploy_cmd::calibrate(&args, cli.arm_config.as_deref()),
        Command::Emulator(args) => crate::deploy_cmd::emulator(&args, cli.arm_config.as_deref()),
        Command::Coordinator(args) => crate::deploy_cmd::coordinator(&args, cli.arm_config.as_deref()),
        Command::Scene(args) => crate::deploy_cmd::scene(&args, cli.arm_config.as_deref()),
        Command::Router(args) => crate::deploy_cmd::router(&args, cli.arm_config.as_deref()),
        Command::Gateway(args) => crate::deploy_cmd::gateway(&args, cli.arm_config.as_deref()),
        Command::Up(args) => crate::deploy_cmd::up(&args, cli.arm_config.as_deref()),
        Command::Status(args) => crate::deploy_cmd::status(&args, cli.arm_config.as_deref()),
        Command::Estop(args) => crate::deploy_cmd::estop(&args, cli.arm_config.as_deref()),
        Command::Faults(args) => crate::faults_cmd::faults(&args, cli.arm_config.as_deref()),
        Command::BenchNet(args) => crate::bench_net::bench_net(&args),
        Command::Record(args) => crate::record_cmd::record(&args, cli.arm_config.as_deref()),
        Command::PlanBench(args) => crate::plan_bench::plan_bench(&args, cli.arm_config.as_deref()),
        Command::BenchReplan(args) => crate::bench_replan::bench_replan(&args),
    }
}

fn model_with_k(config: &ArmConfig, k: Option<f64>) -> Result<PaperModel> {
    let mut m = config.model();
    if let Some(k) = k {
        m.k = k;
    }
    ensure!(m.k.is_finite() && m.k > 0.0, "--k {} must be a positive number", m.k);
    Ok(m)
}

fn model(config: &ArmConfig, direction: ModelCommand) -> Result<()> {
    match direction {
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

fn step_response(config: &ArmConfig, args: &StepResponseArgs) -> Result<()> {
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

fn fmt_figure(f: &Figure) -> String {
    match f {
        Figure::Number(v) => format!("{v:.3}"),
        Figure::Range([a, b]) => format!("[{a:.1}, {b:.1})"),
        Figure::Ranges(rs) if rs.is_empty() => "none".into(),
        Figure::Ranges(rs) => rs.iter().map(|[a, b]| format!("[{a:.1}, {b:.1})")).collect::<Vec<_>>().join(" "),
        Figure::Text(t) => t.clone(),
        Figure::Missing => "not measured".into(),
    }
}

fn spec_table(config: &ArmConfig, as_json: bool) -> Result<()> {
    let rows = spec::spec_table(config);
    if as_json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let w = rows.iter().map(|r| r.name.len()).max().unwrap_or(10);
    let kind = |k: spec::FigureKind| match k {
        spec::FigureKind::Calibrated => "calibrated",
        spec::FigureKind::Emergent => "emergent",
    };
    println!("{:w$}  {:>10}  {:>34}  {:>34}  unit", "figure", "kind", "paper", "simulated (measured)");
    for r in &rows {
        println!("{:w$}  {:>10}  {:>34}  {:>34}  {}", r.name, kind(r.kind), fmt_figure(&r.paper), fmt_figure(&r.simulated), r.unit);
    }
    println!("calibrated: an input the plant was fitted to, read back (agreement proves the measurement, not the model);");
    println!("emergent: nothing was fitted to it.");
    Ok(())
}
