//! The normal slot: Hertz elasticity (docs/physics.md, "The physics").

use super::PairParams;

/// `2 E* √(R* δ)` (N/m), the normal stiffness factor, from `sqrt_rd` = √(R* δ).
#[inline(always)]
pub fn stiffness(p: &PairParams, sqrt_rd: f64) -> f64 {
    2.0 * p.e_star * sqrt_rd
}

/// The elastic Hertz force `(4/3) E* √R* δ^{3/2} = (2/3) · (2 E* √(R* δ)) · δ` (N).
#[inline(always)]
pub fn elastic_force(two_e_sqrt_rd: f64, delta: f64) -> f64 {
    two_e_sqrt_rd * (2.0 / 3.0) * delta
}
