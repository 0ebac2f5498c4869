//! The layout sent with every recording: the 3D bank large, per-arm plots
//! in a grid beside it, apple counts and re-plans under them, the events
//! under the 3D view.

use crate::error::ViewError;
use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Grid, Horizontal, Spatial3DView, StateTimelineView, Tabs, TextLogView, TimeSeriesView,
    Vertical,
};
use rerun::external::re_log_types::LogMsg;
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend, TimeAxis};
use rerun::external::re_sdk_types::blueprint::components::LinkAxis;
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

/// A blueprint and the view properties the Rust API cannot set, logged
/// into the same blueprint store.
struct Layout {
    blueprint: Blueprint,
    /// 3D views' blueprint paths, with the entity each one's eye tracks.
    bank_views: Vec<(String, String)>,
    /// Small plots, legends hidden.
    small_plots: Vec<String>,
    /// Views that show the whole recording's time range as it grows
    /// (a state timeline left alone fits the data of its first frame and
    /// stays there while a live stream goes on).
    follow_global_time: Vec<String>,
}

fn collapsed_panels(bp: Blueprint) -> Blueprint {
    use rerun::blueprint::components::PanelState;
    bp.with_auto_views(false)
        .with_blueprint_panel(rerun::blueprint::BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(rerun::blueprint::SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(rerun::blueprint::TimePanel::new().with_state(PanelState::Collapsed))
}

/// Each arm's utilisation series under `root` (`/` or `/runs/<name>/`).
fn utilisation_contents(bank: &BankConfig, root: &str) -> Vec<String> {
    bank.arms.iter().map(|a| format!("{root}bank/arm/{}/utilisation_pct", a.id)).collect()
}

/// The 3D view's contents: everything but the apples' batch (each apple
/// is drawn as its own entity, so that selecting it shows its story).
fn bank_contents(root: &str) -> [String; 2] {
    [format!("{root}**"), format!("- {root}orchard/apples")]
}

/// The blueprint for `bank`.
fn layout(bank: &BankConfig) -> Layout {
    let mut small = Vec::new();
    let plots = Tabs::new([
        arm_grid(bank, "pitch & rotation", &["pitch_deg", "rotation_deg"], &mut small),
        arm_grid(bank, "length", &["length_m"], &mut small),
        arm_grid(bank, "motors", &["motor_deg"], &mut small),
        arm_grid(bank, "pressure", &["pressure_kpa"], &mut small),
        arm_grid(bank, "pick phases", &["pick_s"], &mut small),
    ])
    .with_name("per-arm plots");
    let counts = Horizontal::new([
        TimeSeriesView::new("apples by state").with_origin("/").with_contents(["/coordinator/apples/**"]).into(),
        TimeSeriesView::new("utilisation %").with_origin("/").with_contents(utilisation_contents(bank, "/")).into(),
        TimeSeriesView::new("re-plan latency").with_origin("/").with_contents(["/coordinator/replan_us"]).into(),
    ]);
    let phases = ContainerLike::from(StateTimelineView::new("pick phase").with_origin("/").with_contents(["/bank/**"]));
    let phases_path = path_of(&phases);
    let right = Vertical::new([plots.into(), phases, counts.into()]).with_row_shares([3.0, 1.2, 1.6]);
    let bank_view = ContainerLike::from(Spatial3DView::new("bank").with_origin("/").with_contents(bank_contents("/")));
    let bank_view_path = path_of(&bank_view);
    let left = Vertical::new([bank_view, TextLogView::new("events").with_origin("/").with_contents(["/events"]).into()])
        .with_row_shares([4.0, 1.0]);
    let bp = collapsed_panels(Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([3.0, 2.0])));
    Layout {
        blueprint: bp,
        bank_views: bank_view_path.map(|p| (p, "/platform".to_owned())).into_iter().collect(),
        small_plots: small,
        follow_global_time: phases_path.into_iter().collect(),
    }
}

/// One run among several: where it is and what to say about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunTab {
    /// The tab it goes in (runs of one scene share a tab).
    pub tab: String,
    /// The column's title.
    pub title: String,
    /// Its entity root, `runs/<name>`.
    pub root: String,
}

/// The blueprint for several runs of `bank`: one tab per scene, in it one
/// column per run with its 3D view, apples by state, per-arm utilisation
/// and its summary.
fn runs_layout(bank: &BankConfig, runs: &[RunTab]) -> Layout {
    let mut tabs: Vec<(String, Vec<ContainerLike>)> = Vec::new();
    let mut bank_views = Vec::new();
    for run in runs {
        let root = format!("/{}/", run.root.trim_matches('/'));
        let view = ContainerLike::from(
            Spatial3DView::new(format!("{} 3D", run.title)).with_origin(root.trim_end_matches('/')).with_contents(bank_contents(&root)),
        );
        if let Some(p) = path_of(&view) {
            bank_views.push((p, format!("{root}platform")));
        }
        let column = Vertical::new([
            view,
            TimeSeriesView::new(format!("{} apples by state", run.title))
                .with_origin("/")
                .with_contents([format!("{root}coordinator/apples/**")])
                .into(),
            TimeSeriesView::new(format!("{} utilisation %", run.title))
                .with_origin("/")
                .with_contents(utilisation_contents(bank, &root))
                .into(),
            rerun::blueprint::TextDocumentView::new(format!("{} summary", run.title))
                .with_origin("/")
                .with_contents([format!("{root}{}", crate::paths::RUN_SUMMARY)])
                .into(),
        ])
        .with_row_shares([3.0, 1.4, 1.4, 1.4])
        .with_name(run.title.clone())
        .into();
        match tabs.iter_mut().find(|(t, _)| *t == run.tab) {
            Some((_, cols)) => cols.push(column),
            None => tabs.push((run.tab.clone(), vec![column])),
        }
    }
    let tabs: Vec<ContainerLike> = tabs.into_iter().map(|(name, cols)| Horizontal::new(cols).with_name(name).into()).collect();
    Layout {
        blueprint: collapsed_panels(Blueprint::new(Tabs::new(tabs))),
        bank_views,
        small_plots: Vec::new(),
        follow_global_time: Vec::new(),
    }
}

/// Where the 3D eye starts: behind and beside the platform at the start of
/// the row, looking at the arms and the canopy; it follows `platform`.
fn eye(bank: &BankConfig, platform: &str) -> EyeControls3D {
    let x = bank.platform.start_x_m as f32;
    let wall_y = bank.orchard.canopy_near_y_m as f32;
    EyeControls3D::new()
        .with_position([x - 3.2, -3.0, 3.6])
        .with_look_target([x + 0.6, wall_y * 0.8, 1.5])
        .with_eye_up([0.0, 0.0, 1.0])
        .with_tracking_entity(platform.to_owned())
}

fn err(e: impl std::fmt::Display) -> ViewError {
    ViewError::Log(format!("blueprint: {e}"))
}

/// Sends `bank`'s blueprint to `rec`, made active.
pub fn send(rec: &RecordingStream, bank: &BankConfig) -> Result<(), ViewError> {
    send_layout(rec, bank, layout(bank))
}

/// Sends the blueprint of several runs of `bank` (each drawn by a
/// [`crate::BankView::run_among_others`] under its root), made active.
pub fn send_runs(rec: &RecordingStream, bank: &BankConfig, runs: &[RunTab]) -> Result<(), ViewError> {
    send_layout(rec, bank, runs_layout(bank, runs))
}

/// The Rust blueprint API of this Rerun version cannot set a 3D view's eye
/// or a view's time axis, so the blueprint's messages are built in memory,
/// those properties are added to the same blueprint store, and the whole
/// is sent as one blueprint.
fn send_layout(rec: &RecordingStream, bank: &BankConfig, layout: Layout) -> Result<(), ViewError> {
    let Layout { blueprint: bp, bank_views, small_plots, follow_global_time } = layout;
    // A blueprint applies to recordings of its own application id.
    let app = rec.store_info().map_or_else(|| "vinebank".into(), |i| i.application_id().clone());
    let (mem, storage) = rerun::RecordingStreamBuilder::new(app.clone()).memory().map_err(err)?;
    bp.send(&mem, BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    mem.flush_blocking().map_err(err)?;
    let mut msgs = storage.take();
    let Some(at) = msgs.iter().position(|m| matches!(m, LogMsg::BlueprintActivationCommand(_))) else {
        return Err(err("no activation command was made"));
    };
    let LogMsg::BlueprintActivationCommand(activation) = msgs.remove(at) else { return Err(err("unreachable")) };
    let id = activation.blueprint_id.clone();
    msgs.retain(|m| *m.store_id() == id);
    let (props, prop_storage) = rerun::RecordingStreamBuilder::new(app).blueprint().memory().map_err(err)?;
    props.set_time_sequence("blueprint", 0);
    for (path, platform) in bank_views {
        props.log(format!("{path}/EyeControls3D"), &eye(bank, &platform)).map_err(err)?;
    }
    for path in small_plots {
        props.log(format!("{path}/PlotLegend"), &PlotLegend::new().with_visible(false)).map_err(err)?;
    }
    for path in follow_global_time {
        props.log(format!("{path}/TimeAxis"), &TimeAxis::new().with_link(LinkAxis::LinkToGlobal)).map_err(err)?;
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
