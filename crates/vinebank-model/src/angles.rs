//! Angle helpers: wrapping and the short way round.

/// Wraps an angle in degrees into `[0, 360)`.
#[must_use]
pub fn wrap_360(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    // rem_euclid can return 360.0 for tiny negative inputs.
    if w >= 360.0 { 0.0 } else { w }
}

/// Signed difference `to - from` in degrees, taken the short way round,
/// in `[-180, 180)`. Rotation errors use this so that 359 deg -> 1 deg is +2.
#[must_use]
pub fn short_way_deg(from: f64, to: f64) -> f64 {
    let d = (to - from).rem_euclid(360.0);
    if d >= 180.0 { d - 360.0 } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_into_half_open_range() {
        assert_eq!(wrap_360(360.0), 0.0);
        assert_eq!(wrap_360(-30.0), 330.0);
        assert_eq!(wrap_360(725.0), 5.0);
        assert!(wrap_360(-1e-18) < 360.0);
    }

    #[test]
    fn short_way_crosses_zero() {
        assert!((short_way_deg(359.0, 1.0) - 2.0).abs() < 1e-12);
        assert!((short_way_deg(1.0, 359.0) + 2.0).abs() < 1e-12);
        assert!((short_way_deg(10.0, 100.0) - 90.0).abs() < 1e-12);
    }
}
