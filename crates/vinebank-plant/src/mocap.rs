//! A motion-capture tip tracker: fixed sample rate, latency, Gaussian noise.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use std::collections::VecDeque;

/// Samples the true tip at a fixed rate and delivers each sample after a latency.
#[derive(Debug, Clone)]
pub struct Mocap {
    period_s: f64,
    latency_s: f64,
    noise: Option<Normal<f64>>,
    next_sample_s: f64,
    in_flight: VecDeque<(f64, Vector3<f64>)>,
    latest: Option<Vector3<f64>>,
    fresh: bool,
}

impl Mocap {
    /// A tracker at `rate_hz` with `latency_s` and per-axis noise `noise_m`.
    #[must_use]
    pub fn new(rate_hz: f64, latency_s: f64, noise_m: f64) -> Self {
        let noise = if noise_m > 0.0 { Normal::new(0.0, noise_m).ok() } else { None };
        Self {
            period_s: 1.0 / rate_hz,
            latency_s: latency_s.max(0.0),
            noise,
            next_sample_s: 0.0,
            in_flight: VecDeque::with_capacity(8),
            latest: None,
            fresh: false,
        }
    }

    /// Advances to time `now_s` with the true tip at `tip_m`.
    pub fn advance<R: Rng>(&mut self, now_s: f64, tip_m: &Vector3<f64>, rng: &mut R) {
        self.fresh = false;
        while self.next_sample_s <= now_s {
            let mut p = *tip_m;
            if let Some(n) = &self.noise {
                p += Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng));
            }
            self.in_flight.push_back((self.next_sample_s + self.latency_s, p));
            self.next_sample_s += self.period_s;
        }
        while let Some(&(due, p)) = self.in_flight.front() {
            if due > now_s + 1e-12 {
                break;
            }
            self.latest = Some(p);
            self.fresh = true;
            self.in_flight.pop_front();
        }
    }

    /// The newest delivered sample, and whether it arrived in the last step.
    #[must_use]
    pub fn latest(&self) -> (Option<Vector3<f64>>, bool) {
        (self.latest, self.fresh)
    }
}
