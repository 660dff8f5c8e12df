//! Shared contact geometry (docs/physics.md, "The physics"), computed once per contact and read by every slot.

use glam::DVec3;

/// Geometry of one contact seen from side i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Unit normal from i towards j.
    pub n: DVec3,
    /// Overlap δ = R_i + R_j − |x_j − x_i| (m), > 0 in contact.
    pub delta: f64,
    /// R* = R_i R_j / (R_i + R_j) (m); R_i against a wall.
    pub r_eff: f64,
    /// Relative velocity of i against j at the contact point,
    /// `v_c = v_i − v_j + (R_i ω_i + R_j ω_j) × n` (m/s).
    pub v_c: DVec3,
}

/// Kinematic state of one sphere, as the geometry needs it.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    /// Radius (m).
    pub radius: f64,
    /// Velocity (m/s).
    pub velocity: DVec3,
    /// Angular velocity (rad/s).
    pub angular_velocity: DVec3,
}

impl Geometry {
    /// Two spheres with minimum-image separation `d = x_j − x_i`. `None` when not touching.
    #[inline(always)]
    pub fn spheres(d: DVec3, i: &Body, j: &Body) -> Option<Geometry> {
        let dist2 = d.length_squared();
        if !Geometry::overlap(dist2, i.radius + j.radius) {
            return None;
        }
        Some(Geometry::touching(d, dist2.sqrt(), i, j))
    }

    /// Do two spheres of radius sum `sum` at squared distance `dist2` touch (0 < dist2 <
    /// sum²; coincident centres have no normal, and a NaN distance touches nothing)? The one
    /// test of [`Geometry::spheres`] and of the pair pass, which decides it before reading
    /// the velocities.
    #[inline(always)]
    pub fn overlap(dist2: f64, sum: f64) -> bool {
        dist2 < sum * sum && dist2 != 0.0
    }

    /// [`Geometry::spheres`] for spheres known to touch, at distance `dist` = √(|d|²)
    /// (0 < dist < R_i + R_j). [`crate::contact::lanes`] computes the same formulas four pairs
    /// at a time.
    #[inline(always)]
    pub fn touching(d: DVec3, dist: f64, i: &Body, j: &Body) -> Geometry {
        let sum = i.radius + j.radius;
        let n = d / dist;
        let v_c = i.velocity - j.velocity + (i.radius * i.angular_velocity + j.radius * j.angular_velocity).cross(n);
        Geometry { n, delta: sum - dist, r_eff: i.radius * j.radius / sum, v_c }
    }

    /// A sphere of centre height `z` against the floor plane z = 0 (infinite mass and radius,
    /// at rest). `None` when not touching.
    #[inline(always)]
    pub fn floor(z: f64, i: &Body) -> Option<Geometry> {
        let delta = i.radius - z;
        if delta <= 0.0 {
            return None;
        }
        let n = DVec3::NEG_Z;
        let v_c = i.velocity + (i.radius * i.angular_velocity).cross(n);
        Some(Geometry { n, delta, r_eff: i.radius, v_c })
    }
}

/// The force-bearing overlap of two spheres of radii `ra`, `rb` at minimum-image separation `d`
/// whose contact carries the sibling offset `offset`: `(R_a + R_b − |d|) − offset` (m), the
/// pair pass's `δ − offset` (negative when the spheres are apart or inside their rest overlap).
/// Every reader of a contact's overlap outside the force loop (ledger, crush scan, bed, commit)
/// uses this one formula, so all agree with the force path to the bit.
#[inline]
pub fn bearing_overlap(ra: f64, rb: f64, d: DVec3, offset: f64) -> f64 {
    ra + rb - d.length() - offset
}
