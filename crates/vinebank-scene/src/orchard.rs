//! A fruiting-wall orchard row.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use vinebank_msg::AppleId;

/// How to grow a row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrchardParams {
    /// Row length, m.
    pub row_length_m: f64,
    /// Trunk spacing along the row, m (SPEC: about 0.9).
    pub tree_spacing_m: f64,
    /// Row-frame y of the canopy face nearest the platform, m.
    pub canopy_near_y_m: f64,
    /// Canopy depth, m (SPEC: 0.5 to 1).
    pub canopy_depth_m: f64,
    /// Canopy height, m (SPEC: 3 to 3.5).
    pub canopy_height_m: f64,
    /// Height band that bears fruit, m.
    pub fruit_zone_z_m: [f64; 2],
    /// Mean apples per tree; each tree draws within +-25 %.
    pub apples_per_tree: f64,
    /// Apple diameter range, m (SPEC: 0.07 to 0.09).
    pub apple_diameter_m: [f64; 2],
    /// Apple mass range, kg (SPEC: 0.15 to 0.3).
    pub apple_mass_kg: [f64; 2],
    /// Share of grasps that fail even at the right place.
    pub grasp_failure_rate: f64,
}

impl OrchardParams {
    /// Where the trunks stand along the row, m: one per spacing, centred in it.
    #[must_use]
    pub fn trunks_x_m(&self) -> Vec<f64> {
        let trees = (self.row_length_m / self.tree_spacing_m).floor().max(0.0) as usize;
        (0..trees).map(|k| self.tree_spacing_m * (k as f64 + 0.5)).collect()
    }
}

/// One apple as it really is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Apple {
    /// Its id (the vision system reports the same id).
    pub id: AppleId,
    /// Row-frame position, m.
    pub position_m: [f64; 3],
    /// Diameter, m.
    pub diameter_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Whether a grasp of it holds (drawn once, from the seed).
    pub graspable: bool,
}

/// A row: trunks and apples, the same for the same seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Orchard {
    /// The parameters it was grown from.
    pub params: OrchardParams,
    /// Trunk x positions, m.
    pub trunks_x_m: Vec<f64>,
    /// Every apple, ordered by id.
    pub apples: Vec<Apple>,
}

impl Orchard {
    /// Grows a row from a seed.
    #[must_use]
    pub fn generate(params: &OrchardParams, seed: u64) -> Self {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x0A11_E5EE_D000_0001);
        let trunks_x_m = params.trunks_x_m();
        let mut apples = Vec::new();
        let span = |rng: &mut Pcg64Mcg, [lo, hi]: [f64; 2]| if hi > lo { rng.random_range(lo..hi) } else { lo };
        for &x in &trunks_x_m {
            let count = (params.apples_per_tree * rng.random_range(0.75..1.25)).round() as usize;
            for _ in 0..count {
                let id = AppleId(u32::try_from(apples.len()).unwrap_or(u32::MAX));
                let ax = x + rng.random_range(-0.5..0.5) * params.tree_spacing_m;
                // Fruit sits mostly on the canopy's outer half.
                let depth = rng.random::<f64>().powf(1.5) * params.canopy_depth_m;
                let ay = params.canopy_near_y_m + depth;
                let az = span(&mut rng, params.fruit_zone_z_m);
                apples.push(Apple {
                    id,
                    position_m: [ax.clamp(0.0, params.row_length_m), ay, az],
                    diameter_m: span(&mut rng, params.apple_diameter_m),
                    mass_kg: span(&mut rng, params.apple_mass_kg),
                    graspable: rng.random::<f64>() >= params.grasp_failure_rate,
                });
            }
        }
        Self { params: params.clone(), trunks_x_m, apples }
    }

    /// The apple with an id.
    #[must_use]
    pub fn apple(&self, id: AppleId) -> Option<&Apple> {
        self.apples.get(id.0 as usize).filter(|a| a.id == id)
    }
}

#[cfg(test)]
pub(crate) fn test_params() -> OrchardParams {
    OrchardParams {
        row_length_m: 5.0,
        tree_spacing_m: 0.9,
        canopy_near_y_m: 1.0,
        canopy_depth_m: 0.6,
        canopy_height_m: 3.3,
        fruit_zone_z_m: [0.6, 3.1],
        apples_per_tree: 30.0,
        apple_diameter_m: [0.07, 0.09],
        apple_mass_kg: [0.15, 0.3],
        grasp_failure_rate: 0.05,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_row_other_seed_other_row() {
        let p = test_params();
        assert_eq!(Orchard::generate(&p, 1), Orchard::generate(&p, 1));
        assert_ne!(Orchard::generate(&p, 1).apples, Orchard::generate(&p, 2).apples);
    }

    #[test]
    fn apples_follow_the_fruiting_wall_figures() {
        let p = test_params();
        let o = Orchard::generate(&p, 3);
        assert_eq!(o.trunks_x_m.len(), 5);
        assert!(o.apples.len() > 100);
        for a in &o.apples {
            let [x, y, z] = a.position_m;
            assert!((0.0..=p.row_length_m).contains(&x));
            assert!(y >= p.canopy_near_y_m && y <= p.canopy_near_y_m + p.canopy_depth_m);
            assert!(z >= p.fruit_zone_z_m[0] && z <= p.fruit_zone_z_m[1]);
            assert!((0.07..=0.09).contains(&a.diameter_m) && (0.15..=0.3).contains(&a.mass_kg));
            assert_eq!(o.apple(a.id), Some(a));
        }
    }
}
