//! The layout sent with every recording: the 3D bank large, per-arm plots
//! in a grid beside it, apple counts and re-plans under them, the events
//! under the 3D view.

use rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial3DView, StateTimelineView, Tabs, TextLogView, TimeSeriesView, Vertical,
};
use vinebank_config::BankConfig;

/// One grid of per-arm plots, each showing `parts` of its arm.
fn arm_grid(bank: &BankConfig, name: &str, parts: &[&str]) -> ContainerLike {
    let views = bank.arms.iter().map(|a| {
        let contents: Vec<String> = parts.iter().map(|p| format!("/bank/arm/{}/{p}/**", a.id)).collect();
        ContainerLike::from(TimeSeriesView::new(format!("arm {}", a.id)).with_origin("/").with_contents(contents))
    });
    Grid::new(views).with_name(name).into()
}

/// The blueprint for `bank`.
#[must_use]
pub fn blueprint(bank: &BankConfig) -> Blueprint {
    let plots = Tabs::new([
        arm_grid(bank, "pitch & rotation", &["pitch_deg", "rotation_deg"]),
        arm_grid(bank, "length", &["length_m"]),
        arm_grid(bank, "motors", &["motor_deg"]),
        arm_grid(bank, "pressure", &["pressure_kpa"]),
    ])
    .with_name("per-arm plots");
    let counts = Horizontal::new([
        TimeSeriesView::new("apples by state").with_origin("/").with_contents(["/coordinator/apples/**"]).into(),
        TimeSeriesView::new("re-plan latency").with_origin("/").with_contents(["/coordinator/replan_us"]).into(),
    ]);
    let right = Vertical::new([
        plots.into(),
        StateTimelineView::new("pick phase").with_origin("/").with_contents(["/bank/**"]).into(),
        counts.into(),
    ])
    .with_row_shares([3.0, 1.2, 1.6]);
    let left = Vertical::new([
        Spatial3DView::new("bank").with_origin("/").with_contents(["/**"]).into(),
        TextLogView::new("events").with_origin("/").with_contents(["/events"]).into(),
    ])
    .with_row_shares([4.0, 1.0]);
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([3.0, 2.0])).with_auto_views(false)
}
