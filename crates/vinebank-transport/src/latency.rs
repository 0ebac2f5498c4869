//! Latency figures of a benchmark path: the one summary every transport's
//! benchmark reports (medians beside the tail, as docs/results/ quotes them).

/// Latency figures of one path, us.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyStats {
    /// Samples.
    pub samples: usize,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl LatencyStats {
    /// The figures of these samples, us (NaN when there are none).
    #[must_use]
    pub fn from_us(mut us: Vec<f64>) -> Self {
        us.sort_by(f64::total_cmp);
        let at = |q: f64| us.get(((us.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
        Self { samples: us.len(), p50_us: at(0.5), p99_us: at(0.99), max_us: us.last().copied().unwrap_or(f64::NAN) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_sorted_samples() {
        let s = LatencyStats::from_us((1..=100).rev().map(f64::from).collect());
        assert_eq!((s.samples, s.p50_us, s.p99_us, s.max_us), (100, 51.0, 99.0, 100.0));
        assert!(LatencyStats::from_us(Vec::new()).p50_us.is_nan());
    }
}
