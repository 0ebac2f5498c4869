//! The vision system: reports each apple once, when it comes into view,
//! with Gaussian position noise; some apples are never seen.

use crate::orchard::Orchard;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use vinebank_msg::{DetectedApple, Detections};

/// Vision parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionParams {
    /// Per-axis position noise, m.
    pub position_noise_m: f64,
    /// Share of apples never detected.
    pub miss_rate: f64,
    /// Field of view along the row, relative to the platform origin, m.
    pub view_x_m: [f64; 2],
    /// How often a detection batch is taken, s.
    pub period_s: f64,
}

/// The detector state: which apples it has reported.
#[derive(Debug, Clone)]
pub struct Vision {
    params: VisionParams,
    reported: Vec<bool>,
    missed: Vec<bool>,
    rng: Pcg64Mcg,
    noise: Option<Normal<f64>>,
    next_s: f64,
}

impl Vision {
    /// A detector for an orchard; which apples it misses is drawn from the seed.
    #[must_use]
    pub fn new(params: VisionParams, orchard: &Orchard, seed: u64) -> Self {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5EE5_0000_0000_0002);
        let missed = orchard.apples.iter().map(|_| rng.random::<f64>() < params.miss_rate).collect();
        Self {
            params,
            reported: vec![false; orchard.apples.len()],
            missed,
            rng,
            noise: (params.position_noise_m > 0.0).then(|| Normal::new(0.0, params.position_noise_m).ok()).flatten(),
            next_s: 0.0,
        }
    }

    /// Whether the detector will never see this apple.
    #[must_use]
    pub fn misses(&self, index: usize) -> bool {
        self.missed.get(index).copied().unwrap_or(true)
    }

    /// If a batch is due at `now_s`, the apples newly in view (platform frame).
    pub fn step(&mut self, now_s: f64, platform_x_m: f64, orchard: &Orchard) -> Option<Detections> {
        if now_s < self.next_s {
            return None;
        }
        self.next_s = now_s + self.params.period_s;
        let [lo, hi] = self.params.view_x_m;
        let mut apples = Vec::new();
        for (i, a) in orchard.apples.iter().enumerate() {
            let rel_x = a.position_m[0] - platform_x_m;
            if self.reported[i] || self.missed[i] || rel_x < lo || rel_x > hi {
                continue;
            }
            self.reported[i] = true;
            let mut p = [rel_x, a.position_m[1], a.position_m[2]];
            if let Some(n) = &self.noise {
                for v in &mut p {
                    *v += n.sample(&mut self.rng);
                }
            }
            apples.push(DetectedApple { apple: a.id, position_platform_m: p, diameter_m: a.diameter_m });
        }
        Some(Detections { time_s: now_s, platform_x_m, apples })
    }
}
