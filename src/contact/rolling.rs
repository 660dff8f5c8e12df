//! The rolling slot: rolling resistance (docs/physics.md, "The physics"), a torque of up to μ_r R F_n per contact.

use super::PairParams;
use glam::DVec3;

/// The rolling resistance magnitude of a contact over the lever arm, `μ_r F_n` (N): the torque
/// on a side of radius R is at most R times this.
#[inline(always)]
pub fn resistance(p: &PairParams, f_n: f64) -> f64 {
    p.rolling_friction * f_n
}

/// Rolling resistance on a sphere: a torque of magnitude up to `M = Σ μ_r R F_n` over its
/// contacts, opposing the spin. The direction is that of the spin the other torques would give
/// over one step, `ω* = ω + dt·T_other/I` (= ω̂ up to O(dt) while rolling), and the magnitude is
/// limited to `I|ω*|/dt`, so within one step the torque can bring the spin to rest but never
/// reverse it. At rest it is static rolling resistance: it balances other torques up to M.
#[inline(always)]
pub fn torque(m_roll: f64, omega: DVec3, t_other: DVec3, inertia: f64, dt: f64) -> DVec3 {
    let trial = omega + (dt / inertia) * t_other;
    let w = trial.length();
    if w == 0.0 {
        return DVec3::ZERO;
    }
    let mag = m_roll.min(inertia * w / dt);
    -(mag / w) * trial
}
