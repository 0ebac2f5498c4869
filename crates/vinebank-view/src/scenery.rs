//! The static scenery, logged once per recording: axes, canopy, trunks,
//! path, platform, each arm's base frame, cone and gravity band, and every
//! series' name, colour and line style.

use crate::error::{ViewError, log_err};
use crate::geometry;
use crate::paths;
use crate::style::{PICK_SERIES_COLOURS, apple_class_id, apple_rgba, arm_colour, rgba};
use rerun::RecordingStream;
use vinebank_config::BankConfig;
use vinebank_coordinator::ArmReach;
use vinebank_msg::AppleStateKind;

/// Logs `bank`'s scenery into `rec`, static, each entity at `at(path)` (the
/// path under the view's prefix); `reaches` are the bank's arms.
pub(crate) fn draw(rec: &RecordingStream, bank: &BankConfig, reaches: &[ArmReach], at: impl Fn(&str) -> String) -> Result<(), ViewError> {
    rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(log_err)?;
    rec.log_static(at(paths::APPLES), &rerun::AnnotationContext::new(apple_classes())).map_err(log_err)?;
    let (centre, half) = geometry::canopy_wall(&bank.orchard);
    rec.log_static(
        at(paths::CANOPY),
        &rerun::Boxes3D::from_centers_and_half_sizes([centre], [half])
            .with_colors([rgba([60, 140, 60, 60])])
            .with_fill_mode(rerun::FillMode::Solid)
            .with_labels(["fruiting wall"])
            .with_show_labels(false),
    )
    .map_err(log_err)?;
    rec.log_static(
        at(paths::TRUNKS),
        &rerun::LineStrips3D::new(geometry::trunks(&bank.orchard)).with_radii([0.05]).with_colors([rgba([110, 75, 40, 255])]),
    )
    .map_err(log_err)?;
    let (line, stops) = geometry::path(&bank.platform);
    rec.log_static(at(paths::PATH), &rerun::LineStrips3D::new([line]).with_radii([0.01]).with_colors([rgba([90, 90, 90, 255])]))
        .map_err(log_err)?;
    if !stops.is_empty() {
        rec.log_static(at(paths::PATH), &rerun::Points3D::new(stops).with_radii([0.03]).with_colors([rgba([90, 90, 90, 255])]))
            .map_err(log_err)?;
    }
    let (deck_c, deck_h) = geometry::deck(reaches);
    rec.log_static(
        at(paths::PLATFORM),
        &rerun::Boxes3D::from_centers_and_half_sizes([deck_c], [deck_h])
            .with_colors([rgba([120, 120, 130, 255])])
            .with_fill_mode(rerun::FillMode::Solid),
    )
    .map_err(log_err)?;
    rec.log_static(
        at(paths::PLATFORM),
        &rerun::LineStrips3D::new(geometry::masts(reaches)).with_radii([0.03]).with_colors([rgba([150, 150, 160, 255])]),
    )
    .map_err(log_err)?;
    if let Some(belts) = bank.catcher() {
        let (centres, halves): (Vec<[f32; 3]>, Vec<[f32; 3]>) = belts.surfaces().iter().map(geometry::belt).unzip();
        rec.log_static(
            at(paths::CATCHER),
            &rerun::Boxes3D::from_centers_and_half_sizes(centres, halves)
                .with_colors([rgba([200, 170, 90, 160])])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_labels(["catching belt"])
                .with_show_labels(false),
        )
        .map_err(log_err)?;
    }
    for reach in reaches {
        let id = reach.arm;
        let colour = arm_colour(id);
        let (origin, axes) = geometry::base_axes(reach);
        rec.log_static(
            at(&paths::arm_part(id, "base")),
            &rerun::Arrows3D::from_vectors(axes).with_origins([origin; 3]).with_colors([
                rgba([230, 50, 50, 255]),
                rgba([50, 200, 50, 255]),
                rgba([60, 90, 240, 255]),
            ]),
        )
        .map_err(log_err)?;
        rec.log_static(
            at(&paths::arm_part(id, "body")),
            &rerun::LineStrips3D::update_fields()
                .with_radii([0.025, 0.003])
                .with_colors([rgba(colour), rgba([160, 160, 160, 180])])
                .with_labels([format!("arm {}", id.0), format!("arm {} collar direction", id.0)])
                .with_show_labels(false),
        )
        .map_err(log_err)?;
        let [r, g, b, _] = colour;
        rec.log_static(
            at(&paths::arm_part(id, "cone")),
            &rerun::LineStrips3D::new(geometry::cone_wireframe(reach)).with_radii([0.002]).with_colors([rgba([r, g, b, 110])]),
        )
        .map_err(log_err)?;
        rec.log_static(
            at(&paths::arm_part(id, "cone/gravity_band")),
            &rerun::LineStrips3D::new(geometry::gravity_band_arcs(reach)).with_radii([0.008]).with_colors([rgba([230, 30, 30, 220])]),
        )
        .map_err(log_err)?;
        for (part, what) in paths::ARM_SERIES {
            let light = [colour[0] / 2 + 128, colour[1] / 2 + 128, colour[2] / 2 + 128, 255];
            let c = match part {
                "rotation_deg/setpoint" => [210, 210, 210, 255],
                p if p.ends_with("setpoint") => [140, 140, 140, 255],
                "rotation_deg/actual" => light,
                "motor_deg/m1" => [230, 60, 60, 255],
                "motor_deg/m2" => [60, 200, 60, 255],
                "motor_deg/m3" => [70, 110, 250, 255],
                _ => colour,
            };
            let line = rerun::SeriesLines::new().with_names([format!("arm {} {what}", id.0)]).with_colors([rgba(c)]).with_widths([1.5]);
            // A set point jumps: drawn as steps, never averaged into a slope.
            let line = if part.ends_with("setpoint") { stepped(line) } else { line };
            rec.log_static(at(&paths::arm_part(id, part)), &line).map_err(log_err)?;
        }
        rec.log_static(
            at(&paths::arm_part(id, paths::PICK_S)),
            &rerun::SeriesPoints::new()
                .with_names(paths::PICK_SERIES.iter().map(|n| format!("arm {} {n} s", id.0)))
                .with_colors(PICK_SERIES_COLOURS.map(rgba))
                .with_marker_sizes([2.5; 8]),
        )
        .map_err(log_err)?;
        rec.log_static(
            at(&paths::arm_part(id, "utilisation_pct")),
            &rerun::SeriesLines::new().with_names([format!("arm {} utilisation %", id.0)]).with_colors([rgba(colour)]).with_widths([1.5]),
        )
        .map_err(log_err)?;
    }
    for look in AppleStateKind::ALL {
        rec.log_static(
            at(&paths::apples_in_state(look.name())),
            &stepped(rerun::SeriesLines::new().with_names([look.name()]).with_colors([rgba(apple_rgba(look))]).with_widths([2.0])),
        )
        .map_err(log_err)?;
    }
    rec.log_static(at(paths::APPLE_STORIES), &rerun::AnnotationContext::new(apple_classes())).map_err(log_err)?;
    rec.log_static(at(paths::REPLAN_US), &rerun::SeriesPoints::new().with_names(["re-plan latency, us"]).with_marker_sizes([2.0]))
        .map_err(log_err)?;
    Ok(())
}

/// A line series drawn as steps and never averaged (a value that jumps:
/// set points, counts), so a jump is not drawn as a slope when zoomed out.
fn stepped(line: rerun::SeriesLines) -> rerun::SeriesLines {
    line.with_interpolation_mode(rerun::components::InterpolationMode::StepAfter)
        .with_aggregation_policy(rerun::components::AggregationPolicy::Off)
}

/// The apple looks as annotation classes (id, name, colour).
fn apple_classes() -> Vec<(u16, &'static str, rerun::Rgba32)> {
    AppleStateKind::ALL
        .iter()
        .map(|&l| {
            let [r, g, b, a] = apple_rgba(l);
            (apple_class_id(l), l.name(), rerun::Rgba32::from_unmultiplied_rgba(r, g, b, a))
        })
        .collect()
}
