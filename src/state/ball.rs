//! The striking ball: a rigid sphere with its own contact with the floor; its particle
//! contacts' history lives in the particle store (`ball_xi`, `ball_touch`, `ball_offset`).

use super::particles::{sphere_inertia, Particles};
use crate::domain::Domain;
use glam::DVec3;

/// The striking sphere.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ball {
    /// Material index.
    pub material: u32,
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Centre (m).
    pub position: DVec3,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub angular_velocity: DVec3,
    /// Total force and torque at the last evaluation (for the next half-kick).
    pub force: DVec3,
    /// Total torque at the last evaluation (N·m).
    pub torque: DVec3,
    /// In play this cycle.
    pub active: bool,
    /// Still descending (its vertical velocity has not turned upward this cycle).
    pub descending: bool,
    /// Floor contact history of the ball.
    pub floor_xi: DVec3,
    /// 1 while the ball touches the floor.
    pub floor_touch: u8,
    /// Energy ledger: work of its next opening half-kick, already booked (see
    /// [`crate::strike::kick_close`]); x damping, y tangential, z rolling (J).
    pub open_work: DVec3,
    /// While positive, the ball is held: it moves at its current velocity, unaffected by the
    /// fliers it meets, until its centre comes down to this height (m), where it is released
    /// into free fall ([`crate::strike::place`]). Zero when free.
    pub hold_z: f64,
}

impl Ball {
    /// Moment of inertia (kg·m²).
    pub fn inertia(&self) -> f64 {
        sphere_inertia(self.mass, self.radius)
    }

    /// Geometric overlap δ = R_ball + r_k − |x_k − x_ball| with particle k (m; negative apart).
    #[inline]
    pub fn overlap_with(&self, p: &Particles, k: usize, domain: &Domain) -> f64 {
        self.radius + p.radius[k] - domain.separation(p.position[k], self.position).length()
    }

    /// Kinetic energy, translation + rotation (J).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.velocity.length_squared() + 0.5 * self.inertia() * self.angular_velocity.length_squared()
    }
}
