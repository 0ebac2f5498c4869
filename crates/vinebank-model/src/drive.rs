//! The length drive's speed laws and the arm's buckling payload: one
//! definition for the plant that obeys them, the sequencer's pressure
//! schedule and the pick-time bound that plan with them.

use crate::units::{pa_to_psi, psi_to_pa};
use serde::{Deserialize, Serialize};

/// How fast the arm can grow and be reeled in at a pressure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LengthDriveLaws {
    /// Eversion speed gained per psi above the threshold, m/s/psi.
    pub extension_speed_per_psi_mps: f64,
    /// Pressure below which the arm does not grow, psi.
    pub eversion_threshold_psi: f64,
    /// Supply-limited top extension speed, m/s.
    pub extension_speed_cap_mps: f64,
    /// Central motor rope speed with no load, m/s.
    pub rope_free_speed_mps: f64,
    /// Pressure at which the central motor stalls when retracting, psi.
    pub rope_stall_pressure_psi: f64,
}

impl LengthDriveLaws {
    /// Extension speed limit: eversion speed grows linearly with the pressure
    /// above the eversion threshold, capped by the supply, m/s.
    #[must_use]
    pub fn extension_speed_limit_mps(&self, pressure_pa: f64) -> f64 {
        let over = pa_to_psi(pressure_pa) - self.eversion_threshold_psi;
        (self.extension_speed_per_psi_mps * over).clamp(0.0, self.extension_speed_cap_mps)
    }

    /// Retraction speed limit: the central motor's linear torque-speed line,
    /// with rope tension proportional to pressure, m/s.
    #[must_use]
    pub fn retraction_speed_limit_mps(&self, pressure_pa: f64) -> f64 {
        let load = (pa_to_psi(pressure_pa) / self.rope_stall_pressure_psi).clamp(0.0, 1.0);
        self.rope_free_speed_mps * (1.0 - load)
    }
}

/// The largest tip payload before the arm buckles: linear in pressure,
/// inverse in length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PayloadLimit {
    /// Payload per psi at the reference length, kg/psi.
    pub kg_per_psi: f64,
    /// Length at which it was measured, m.
    pub reference_length_m: f64,
}

impl PayloadLimit {
    /// Lengths below a tenth of the reference count as that (no infinite limit).
    fn length(&self, length_m: f64) -> f64 {
        length_m.max(0.1 * self.reference_length_m)
    }

    /// Largest payload before buckling, kg.
    #[must_use]
    pub fn limit_kg(&self, pressure_pa: f64, length_m: f64) -> f64 {
        self.kg_per_psi * pa_to_psi(pressure_pa).max(0.0) * self.reference_length_m / self.length(length_m)
    }

    /// The pressure at which `payload_kg` would buckle the arm at `length_m`, Pa.
    #[must_use]
    pub fn buckling_pa(&self, payload_kg: f64, length_m: f64) -> f64 {
        psi_to_pa(payload_kg.max(0.0) * self.length(length_m) / (self.kg_per_psi.max(1e-12) * self.reference_length_m))
    }
}

/// The pressure schedule while the arm carries a fruit: never below the
/// pressure at which the heaviest expected payload would buckle the arm at
/// its current length (times a margin), never above the operating limit;
/// as low as that allows, since a lower pressure reels in faster.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoadedPressure {
    /// The buckling payload law (the plant's).
    pub limit: PayloadLimit,
    /// Gripper plus the heaviest fruit expected, kg.
    pub payload_kg: f64,
    /// Factor on the buckling pressure (at least 1).
    pub margin: f64,
    /// Never below this, Pa.
    pub floor_pa: f64,
    /// Never above this (the operating limit), Pa.
    pub ceiling_pa: f64,
}

impl LoadedPressure {
    /// The pressure to carry the payload at `length_m`, Pa.
    #[must_use]
    pub fn at_length_pa(&self, length_m: f64) -> f64 {
        let buckle = self.limit.buckling_pa(self.payload_kg, length_m);
        (buckle * self.margin.max(1.0)).max(self.floor_pa).min(self.ceiling_pa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_buckling_pressure_is_where_the_limit_meets_the_payload() {
        let l = PayloadLimit { kg_per_psi: 0.14, reference_length_m: 1.2 };
        assert!((l.limit_kg(psi_to_pa(10.0), 1.2) - 1.4).abs() < 1e-9);
        for (kg, len) in [(0.75, 1.2), (0.45, 0.4), (1.0, 0.05)] {
            let p = l.buckling_pa(kg, len);
            assert!((l.limit_kg(p, len) - kg).abs() < 1e-9, "{kg} kg at {len} m");
        }
    }

    #[test]
    fn speeds_rise_and_fall_with_pressure() {
        let d = LengthDriveLaws {
            extension_speed_per_psi_mps: 0.27 / 7.0,
            eversion_threshold_psi: 1.0,
            extension_speed_cap_mps: 0.4,
            rope_free_speed_mps: 0.3,
            rope_stall_pressure_psi: 18.0,
        };
        assert_eq!(d.extension_speed_limit_mps(psi_to_pa(0.5)), 0.0);
        assert!(d.extension_speed_limit_mps(psi_to_pa(10.0)) > d.extension_speed_limit_mps(psi_to_pa(8.0)));
        assert_eq!(d.extension_speed_limit_mps(psi_to_pa(19.0)), 0.4, "the supply caps it");
        assert!(d.retraction_speed_limit_mps(psi_to_pa(3.0)) > d.retraction_speed_limit_mps(psi_to_pa(9.0)));
        assert_eq!(d.retraction_speed_limit_mps(psi_to_pa(20.0)), 0.0, "stalled");
    }
}
