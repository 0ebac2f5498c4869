//! The palettes: each arm's colour and the per-pick series' colours, and
//! how a colour is handed to Rerun.

use vinebank_msg::ArmId;

/// Per-arm colours (the body and its `actual` series).
const ARM_COLOURS: [[u8; 4]; 8] = [
    [31, 119, 180, 255],
    [214, 39, 40, 255],
    [44, 160, 44, 255],
    [148, 103, 189, 255],
    [255, 127, 14, 255],
    [23, 190, 207, 255],
    [227, 119, 194, 255],
    [188, 189, 34, 255],
];

/// An arm's display colour.
#[must_use]
pub fn arm_colour(id: ArmId) -> [u8; 4] {
    ARM_COLOURS[usize::from(id.0) % ARM_COLOURS.len()]
}

pub(crate) fn rgba(c: [u8; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// Colours of the per-pick series, in [`crate::paths::PICK_SERIES`] order.
pub(crate) const PICK_SERIES_COLOURS: [[u8; 4]; 8] = [
    [255, 200, 0, 255],
    [44, 160, 44, 255],
    [214, 39, 40, 255],
    [148, 103, 189, 255],
    [23, 190, 207, 255],
    [255, 127, 14, 255],
    [240, 240, 240, 255],
    [120, 120, 120, 255],
];
