//! Latency and jitter statistics over a sliding window of samples.

use crate::tuning::HISTOGRAM_BUCKETS;
use vinebank_msg::LoopTiming;

/// The last `capacity` samples (us), for medians and tails.
#[derive(Debug, Clone)]
pub struct Samples {
    values: Vec<f64>,
    next: usize,
    capacity: usize,
    max: f64,
    count: u64,
}

impl Samples {
    /// Keeps the last `capacity` samples (the largest ever is kept apart).
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Self { values: Vec::with_capacity(capacity), next: 0, capacity: capacity.max(1), max: 0.0, count: 0 }
    }

    /// Adds one sample.
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        self.max = self.max.max(v);
        if self.values.len() < self.capacity {
            self.values.push(v);
        } else {
            self.values[self.next] = v;
            self.next = (self.next + 1) % self.capacity;
        }
    }

    /// Samples ever added.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The sample added last; 0 when empty.
    #[must_use]
    pub fn last(&self) -> f64 {
        if self.values.len() < self.capacity {
            self.values.last().copied().unwrap_or(0.0)
        } else {
            self.values[(self.next + self.capacity - 1) % self.capacity]
        }
    }

    /// The `q` quantile (0..1) of the window; 0 when empty.
    #[must_use]
    pub fn quantile(&self, q: f64) -> f64 {
        if self.values.is_empty() {
            return 0.0;
        }
        let mut v = self.values.clone();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
    }

    /// The largest sample ever added.
    #[must_use]
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Every sample in the window (unordered).
    #[must_use]
    pub fn window(&self) -> &[f64] {
        &self.values
    }
}

/// A histogram of 1 us buckets up to 20 ms (and one overflow bucket): cheap
/// to add to and to read quantiles from inside a 1 kHz loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    buckets: Vec<u32>,
    overflow: u64,
    count: u64,
    max: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self { buckets: vec![0; HISTOGRAM_BUCKETS], overflow: 0, count: 0, max: 0.0 }
    }
}

impl Histogram {
    /// Adds one sample, us.
    pub fn push(&mut self, us: f64) {
        self.count += 1;
        self.max = self.max.max(us);
        let i = us.max(0.0).floor() as usize;
        match self.buckets.get_mut(i) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// Adds every sample of another histogram.
    pub fn merge(&mut self, other: &Self) {
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a = a.saturating_add(*b);
        }
        self.overflow += other.overflow;
        self.count += other.count;
        self.max = self.max.max(other.max);
    }

    /// Samples added.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q` quantile, us (bucket resolution; the largest sample past the last bucket).
    #[must_use]
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((self.count - 1) as f64 * q.clamp(0.0, 1.0)).round() as u64;
        let mut seen = 0u64;
        for (i, b) in self.buckets.iter().enumerate() {
            seen += u64::from(*b);
            if seen > rank {
                return i as f64;
            }
        }
        self.max
    }

    /// The largest sample, us.
    #[must_use]
    pub fn max(&self) -> f64 {
        self.max
    }
}

/// Control-period statistics: jitter |actual period - nominal| and overruns.
#[derive(Debug, Clone)]
pub struct PeriodStats {
    nominal_us: f64,
    jitter: Histogram,
    overruns: u64,
    last_tick: Option<std::time::Instant>,
}

impl PeriodStats {
    /// Statistics for a loop of `nominal_s`.
    #[must_use]
    pub fn new(nominal_s: f64) -> Self {
        Self { nominal_us: nominal_s * 1e6, jitter: Histogram::default(), overruns: 0, last_tick: None }
    }

    /// A period started at `at`.
    pub fn tick(&mut self, at: std::time::Instant) {
        if let Some(last) = self.last_tick {
            let period_us = at.duration_since(last).as_secs_f64() * 1e6;
            self.jitter.push((period_us - self.nominal_us).abs());
        }
        self.last_tick = Some(at);
    }

    /// A period started more than one period late (and was skipped ahead).
    pub fn overrun(&mut self) {
        self.overruns += 1;
    }

    /// The figures so far.
    #[must_use]
    pub fn snapshot(&self) -> LoopTiming {
        LoopTiming {
            ticks: self.jitter.count() + u64::from(self.last_tick.is_some()),
            overruns: self.overruns,
            jitter_p50_us: self.jitter.quantile(0.5),
            jitter_p99_us: self.jitter.quantile(0.99),
            jitter_max_us: self.jitter.max(),
        }
    }

    /// The jitter histogram.
    #[must_use]
    pub fn jitter(&self) -> &Histogram {
        &self.jitter
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn quantiles_of_a_known_window() {
        let mut s = Samples::new(100);
        for v in 1..=100 {
            s.push(f64::from(v));
        }
        assert_eq!(s.quantile(0.5), 51.0);
        assert_eq!(s.quantile(0.99), 99.0);
        assert_eq!(s.max(), 100.0);
        for _ in 0..100 {
            s.push(1.0);
        }
        assert_eq!(s.quantile(0.99), 1.0, "the window slid");
        assert_eq!(s.max(), 100.0, "the largest is kept");
        assert_eq!(s.count(), 200);
        s.push(7.0);
        assert_eq!(s.last(), 7.0, "the last sample, after the window wrapped");
        assert_eq!(Samples::new(4).last(), 0.0);
    }

    #[test]
    fn jitter_is_the_distance_from_the_nominal_period() {
        let mut p = PeriodStats::new(0.001);
        let t0 = Instant::now();
        for off_us in [0u64, 1000, 2100, 2900, 4000] {
            p.tick(t0 + Duration::from_micros(off_us));
        }
        let s = p.snapshot();
        assert_eq!(s.ticks, 5);
        assert!((s.jitter_max_us - 200.0).abs() < 1e-6, "{s:?}");
        assert!((s.jitter_p50_us - 100.0).abs() < 1.0, "{s:?}");
    }

    #[test]
    fn histograms_merge_and_keep_the_tail() {
        let mut a = Histogram::default();
        let mut b = Histogram::default();
        for v in 0..100 {
            a.push(f64::from(v));
        }
        b.push(50_000.0);
        a.merge(&b);
        assert_eq!(a.count(), 101);
        assert_eq!(a.quantile(0.5), 50.0);
        assert_eq!(a.quantile(1.0), 50_000.0, "past the last bucket: the largest sample");
        assert_eq!(a.max(), 50_000.0);
    }
}
