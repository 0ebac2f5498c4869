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

/// The angle between two vectors' directions, degrees, in `[0, 180]`; 0
/// when either is shorter than `no_direction_below` (it has no direction
/// to speak of). Callers keep their own threshold: each is part of the
/// results it gives.
#[must_use]
pub fn angle_between_deg(a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>, no_direction_below: f64) -> f64 {
    let (na, nb) = (a.norm(), b.norm());
    if na < no_direction_below || nb < no_direction_below {
        return 0.0;
    }
    (a.dot(b) / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_angle_between_directions_ignores_lengths_and_short_vectors() {
        let v = nalgebra::Vector3::new;
        assert!((angle_between_deg(&v(1.0, 0.0, 0.0), &v(0.0, 3.0, 0.0), 1e-9) - 90.0).abs() < 1e-12);
        assert!((angle_between_deg(&v(2.0, 0.0, 0.0), &v(-1.0, 0.0, 0.0), 1e-9) - 180.0).abs() < 1e-12);
        assert_eq!(angle_between_deg(&v(1e-10, 0.0, 0.0), &v(0.0, 1.0, 0.0), 1e-9), 0.0, "too short to have a direction");
        assert!(angle_between_deg(&v(1e-10, 0.0, 0.0), &v(0.0, 1.0, 0.0), 1e-12) > 89.0, "long enough at a finer threshold");
    }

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
