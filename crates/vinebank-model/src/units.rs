//! Unit conversions used at the edges (config, CLI, reports).

/// Pascals in one pound per square inch.
pub const PA_PER_PSI: f64 = 6_894.757_293_168;

/// Standard gravity, m/s^2.
pub const GRAVITY_MPS2: f64 = 9.806_65;

/// psi to Pa.
#[must_use]
pub fn psi_to_pa(psi: f64) -> f64 {
    psi * PA_PER_PSI
}

/// Pa to psi.
#[must_use]
pub fn pa_to_psi(pa: f64) -> f64 {
    pa / PA_PER_PSI
}
