//! The tangential slot: a Mindlin spring with history and Coulomb's cap (docs/physics.md, "The physics").

use super::{Geometry, PairParams};
use glam::DVec3;

/// The spring's stiffness `k_t = 8 G* √(R* δ)` (N/m), from `sqrt_rd` = √(R* δ).
#[inline(always)]
pub fn stiffness(p: &PairParams, sqrt_rd: f64) -> f64 {
    8.0 * p.g_star * sqrt_rd
}

/// The energy the spring stores, `½ k_t |ξ|²` (J).
#[inline]
pub fn energy(k_t: f64, xi: DVec3) -> f64 {
    0.5 * k_t * xi.length_squared()
}

/// The tangential force `F_t` on side i (N). The spring ξ is projected onto the tangent plane
/// (length kept) and advanced by `v_t dt`; `F_t = −k_t ξ − γ_n k_t v_t`, `k_t = 8 G* √(R* δ)`;
/// capped at μ F_n with ξ reset to the elastic part of the capped force.
#[inline(always)]
pub fn force(p: &PairParams, g: &Geometry, xi: &mut DVec3, dt: f64, sqrt_rd: f64, delta_dot: f64, f_n: f64) -> DVec3 {
    let v_t = g.v_c - delta_dot * g.n;
    let len2 = xi.length_squared();
    if len2 > 0.0 {
        let proj = *xi - xi.dot(g.n) * g.n;
        let plen2 = proj.length_squared();
        *xi = if plen2 > 0.0 { proj * (len2 / plen2).sqrt() } else { DVec3::ZERO };
    }
    *xi += v_t * dt;
    let k_t = stiffness(p, sqrt_rd);
    let damp_t = p.damping * k_t * v_t;
    let mut f_t = -k_t * *xi - damp_t;
    let cap = p.friction * f_n;
    let ft2 = f_t.length_squared();
    if ft2 > cap * cap {
        f_t *= cap / ft2.sqrt();
        *xi = -(f_t + damp_t) / k_t;
    }
    f_t
}
