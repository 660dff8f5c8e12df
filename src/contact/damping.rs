//! The damping slot: viscous normal damping proportional to the Hertz stiffness (docs/physics.md, "The physics").

use super::PairParams;

/// The normal force magnitude with damping, `2 E* √(R* δ) ((2/3) δ + γ_n δ̇)`, clamped at zero
/// (a contact never pulls), with `two_e_sqrt_rd` from [`super::normal::stiffness`].
#[inline(always)]
pub fn normal_force(p: &PairParams, two_e_sqrt_rd: f64, delta: f64, delta_dot: f64) -> f64 {
    (two_e_sqrt_rd * ((2.0 / 3.0) * delta + p.damping * delta_dot)).max(0.0)
}
