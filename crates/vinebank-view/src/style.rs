//! The palettes: each arm's colour, each apple state's colour and class
//! id, the per-pick series' colours, and how a colour is handed to Rerun.

use vinebank_msg::{AppleStateKind, ArmId};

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

/// An apple state's class id in the recording's annotation context: its
/// index in [`AppleStateKind::ALL`] (0 unassigned .. 6 expired).
#[must_use]
pub(crate) fn apple_class_id(state: AppleStateKind) -> u16 {
    AppleStateKind::ALL.iter().position(|k| *k == state).unwrap_or(0) as u16
}

/// An apple state's display colour, RGBA.
#[must_use]
pub(crate) fn apple_rgba(state: AppleStateKind) -> [u8; 4] {
    match state {
        AppleStateKind::Unassigned => [200, 30, 40, 255],   // ripe red, waiting
        AppleStateKind::Assigned => [255, 200, 0, 255],     // yellow: an arm is on it
        AppleStateKind::Picked => [40, 200, 90, 255],       // green: in the catcher
        AppleStateKind::Missed => [255, 120, 20, 255],      // orange
        AppleStateKind::Failed => [120, 60, 30, 255],       // brown
        AppleStateKind::Unreachable => [150, 90, 220, 255], // violet
        AppleStateKind::Expired => [130, 130, 130, 255],    // grey
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apple_class_ids_follow_the_state_order() {
        for (i, k) in AppleStateKind::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(apple_class_id(k)), i);
        }
    }
}
