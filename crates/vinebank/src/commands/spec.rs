//! `vinebank spec`: the paper's specification beside what the simulated arm measures.

use crate::shared::Context;
use anyhow::Result;
use clap::Args;
use vinebank_lab::spec::{self, Figure};

/// `vinebank spec ...`
#[derive(Debug, Args)]
pub struct SpecArgs {
    /// JSON on stdout: a list of {name, paper, simulated, unit}.
    #[arg(long)]
    pub json: bool,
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

pub fn run(ctx: &Context, args: &SpecArgs) -> Result<()> {
    let rows = spec::spec_table(ctx.arm());
    if args.json {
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
