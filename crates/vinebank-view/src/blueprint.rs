//! The layout sent with every recording: the 3D bank large, per-arm plots
//! in a grid beside it, apple counts and re-plans under them, the events
//! under the 3D view.

use crate::recorder::ViewError;
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Grid, Horizontal, Spatial3DView, StateTimelineView, Tabs, TextLogView, TimeSeriesView,
    Vertical,
};
use rerun::external::re_log_types::LogMsg;
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend};
use vinebank_config::BankConfig;

fn path_of(view: &ContainerLike) -> Option<String> {
    match view {
        ContainerLike::View(v) => Some(v.blueprint_path().to_string()),
        _ => None,
    }
}

/// One grid of per-arm plots, each showing `parts` of its arm; their
/// blueprint paths go to `small` (their legends are hidden: small plots).
fn arm_grid(bank: &BankConfig, name: &str, parts: &[&str], small: &mut Vec<String>) -> ContainerLike {
    let views: Vec<ContainerLike> = bank
        .arms
        .iter()
        .map(|a| {
            let contents: Vec<String> = parts.iter().map(|p| format!("/bank/arm/{}/{p}/**", a.id)).collect();
            ContainerLike::from(TimeSeriesView::new(format!("arm {}", a.id)).with_origin("/").with_contents(contents))
        })
        .collect();
    small.extend(views.iter().filter_map(path_of));
    Grid::new(views).with_name(name).into()
}

/// The blueprint, the 3D view's path and the small plots' paths.
struct Layout {
    blueprint: Blueprint,
    bank_view: Option<String>,
    small_plots: Vec<String>,
}

/// The blueprint for `bank`.
fn layout(bank: &BankConfig) -> Layout {
    let mut small = Vec::new();
    let plots = Tabs::new([
        arm_grid(bank, "pitch & rotation", &["pitch_deg", "rotation_deg"], &mut small),
        arm_grid(bank, "length", &["length_m"], &mut small),
        arm_grid(bank, "motors", &["motor_deg"], &mut small),
        arm_grid(bank, "pressure", &["pressure_kpa"], &mut small),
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
    let bank_view = ContainerLike::from(Spatial3DView::new("bank").with_origin("/").with_contents(["/**"]));
    let bank_view_path = path_of(&bank_view);
    let left = Vertical::new([bank_view, TextLogView::new("events").with_origin("/").with_contents(["/events"]).into()])
        .with_row_shares([4.0, 1.0]);
    let bp = Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([3.0, 2.0]))
        .with_auto_views(false)
        .with_blueprint_panel(rerun::blueprint::BlueprintPanel::from_state(rerun::blueprint::components::PanelState::Collapsed))
        .with_selection_panel(rerun::blueprint::SelectionPanel::from_state(rerun::blueprint::components::PanelState::Collapsed))
        .with_time_panel(rerun::blueprint::TimePanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed));
    Layout { blueprint: bp, bank_view: bank_view_path, small_plots: small }
}

/// Where the 3D eye starts: behind and beside the platform at the start of
/// the row, looking at the arms and the canopy; it follows the platform.
fn eye(bank: &BankConfig) -> EyeControls3D {
    let x = bank.platform.start_x_m as f32;
    let wall_y = bank.orchard.canopy_near_y_m as f32;
    EyeControls3D::new()
        .with_position([x - 3.2, -3.0, 3.6])
        .with_look_target([x + 0.6, wall_y * 0.8, 1.5])
        .with_eye_up([0.0, 0.0, 1.0])
        .with_tracking_entity("/platform")
}

fn err(e: impl std::fmt::Display) -> ViewError {
    ViewError::Log(format!("blueprint: {e}"))
}

/// Sends `bank`'s blueprint to `rec`, made active. The Rust blueprint API of
/// this Rerun version cannot set a 3D view's eye, so the blueprint's
/// messages are built in memory, the eye's property is added to the same
/// blueprint store, and the whole is sent as one blueprint.
pub fn send(rec: &RecordingStream, bank: &BankConfig) -> Result<(), ViewError> {
    let Layout { blueprint: bp, bank_view, small_plots } = layout(bank);
    let (mem, storage) = rerun::RecordingStreamBuilder::new("vinebank").memory().map_err(err)?;
    bp.send(&mem, BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    mem.flush_blocking().map_err(err)?;
    let mut msgs = storage.take();
    let Some(at) = msgs.iter().position(|m| matches!(m, LogMsg::BlueprintActivationCommand(_))) else {
        return Err(err("no activation command was made"));
    };
    let LogMsg::BlueprintActivationCommand(activation) = msgs.remove(at) else { return Err(err("unreachable")) };
    let id = activation.blueprint_id.clone();
    msgs.retain(|m| *m.store_id() == id);
    // View properties the Rust API does not reach, logged into the same blueprint store.
    let (props, prop_storage) = rerun::RecordingStreamBuilder::new("vinebank").blueprint().memory().map_err(err)?;
    props.set_time_sequence("blueprint", 0);
    if let Some(path) = bank_view {
        props.log(format!("{path}/EyeControls3D"), &eye(bank)).map_err(err)?;
    }
    for path in small_plots {
        props.log(format!("{path}/PlotLegend"), &PlotLegend::new().with_visible(false)).map_err(err)?;
    }
    props.flush_blocking().map_err(err)?;
    for mut m in prop_storage.take() {
        if matches!(m, LogMsg::ArrowMsg(..)) {
            m.set_store_id(id.clone());
            msgs.push(m);
        }
    }
    rec.send_blueprint(msgs, activation);
    Ok(())
}
