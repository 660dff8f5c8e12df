//! Velocity Verlet, in one place: the opening half-kick and drift, and the closing half-kick
//! with the work it books for the energy ledger, for particles and the ball alike.
//!
//! The particles' closing kick runs inside the particle pass ([`crate::forces::particle_pass`]),
//! fused with the force sums so the particles are visited once; it calls [`close_kick`].
//!
//! Energy ledger: the work of a force F over a half-kick from v to v' is exactly
//! `(dt/2) F·(v + v')/2` (the kinetic-energy change it causes), and the next step's opening
//! kick uses the same F, from v' to v'' = v' + (dt/2) F/m. [`close_kick`] returns both halves
//! of the work of the damping, tangential and rolling parts; the opening half is kept per body
//! (`open_work`), so that a body removed before its opening kick can take it back.

use crate::domain::Domain;
use crate::state::{sphere_inertia, Particles};
use crate::team::Disjoint;
use glam::DVec3;

/// Particles per rayon task in per-particle loops (the kicks here and the particle pass).
pub const PARTICLE_CHUNK: usize = 256;

/// The non-conservative parts of a body's force and torque, whose work the ledger books:
/// normal damping and tangential forces, tangential and rolling torques.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KickParts {
    /// Normal damping force (N).
    pub damping: DVec3,
    /// Tangential force (N).
    pub tangential: DVec3,
    /// Torque of the tangential forces (N·m).
    pub t_tang: DVec3,
    /// Rolling torque after the limiter (N·m).
    pub t_roll: DVec3,
}

/// What a kick applies to one body: force and torque, and the inertia they act on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load {
    /// Force (N).
    pub force: DVec3,
    /// Torque (N·m).
    pub torque: DVec3,
    /// Mass (kg).
    pub mass: f64,
    /// Moment of inertia (kg·m²).
    pub inertia: f64,
}

/// Opening half-kick and drift of one body: `v += dt/2 · F/m`, `ω += dt/2 · T/I`,
/// `x += dt · v`, wrapped into the box.
#[inline(always)]
pub fn open_kick_drift(x: &mut DVec3, v: &mut DVec3, w: &mut DVec3, load: &Load, domain: &Domain, dt: f64) {
    let half = 0.5 * dt;
    *v += (half / load.mass) * load.force;
    *w += (half / load.inertia) * load.torque;
    *x = domain.wrap(*x + dt * *v);
}

/// Closing half-kick of one body with force `f` and torque `t`: `v += dt/2 · F/m`,
/// `ω += dt/2 · T/I`. Returns the work of `parts` over this kick (v_a → v_b) and over the next
/// step's opening kick (v_b → v_c), which uses the same force.
#[inline(always)]
pub fn close_kick(v: &mut DVec3, w: &mut DVec3, load: &Load, parts: &KickParts, dt: f64) -> (Work, Work) {
    let (f, t, m, inertia) = (load.force, load.torque, load.mass, load.inertia);
    let half = 0.5 * dt;
    let (v_a, w_a) = (*v, *w);
    *v += (half / m) * f;
    *w += (half / inertia) * t;
    let (v_b, w_b) = (*v, *w);
    let (v_c, w_c) = (v_b + (half / m) * f, w_b + (half / inertia) * t);
    let work = |dv: DVec3, dw: DVec3| Work {
        damping: parts.damping.dot(dv),
        tangential: parts.tangential.dot(dv) + parts.t_tang.dot(dw),
        rolling: parts.t_roll.dot(dw),
    };
    let close = work(0.25 * dt * (v_a + v_b), 0.25 * dt * (w_a + w_b));
    let open = work(0.25 * dt * (v_b + v_c), 0.25 * dt * (w_b + w_c));
    (close, open)
}

/// [`close_kick`] of a body in free flight: force `f`, no torque, every part zero. The same
/// arithmetic to the bit, without the division by the inertia (`(dt/2)/I · 0` is +0 for any
/// body with I > 0) and without the closing half's work (zero, which adds nothing to a sum
/// that starts at +0). Returns the opening half's work, whose zeros keep the signs
/// [`close_kick`] gives them.
#[inline(always)]
pub fn close_kick_free(v: &mut DVec3, w: &mut DVec3, f: DVec3, m: f64, dt: f64) -> Work {
    let half = 0.5 * dt;
    *v += (half / m) * f;
    *w += DVec3::ZERO;
    let (v_b, w_b) = (*v, *w);
    let (v_c, w_c) = (v_b + (half / m) * f, w_b + DVec3::ZERO);
    let (dv, dw) = (0.25 * dt * (v_b + v_c), 0.25 * dt * (w_b + w_c));
    Work {
        damping: DVec3::ZERO.dot(dv),
        tangential: DVec3::ZERO.dot(dv) + DVec3::ZERO.dot(dw),
        rolling: DVec3::ZERO.dot(dw),
    }
}

/// Work (J) of the non-conservative contact forces, by kind: normal damping, tangential
/// (spring, friction and damping together) and rolling resistance. Negative when they take
/// energy out.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Work {
    /// Normal damping (J).
    pub damping: f64,
    /// Tangential (J).
    pub tangential: f64,
    /// Rolling resistance (J).
    pub rolling: f64,
}

impl std::ops::AddAssign for Work {
    fn add_assign(&mut self, o: Work) {
        self.damping += o.damping;
        self.tangential += o.tangential;
        self.rolling += o.rolling;
    }
}

impl Work {
    /// As a vector (x damping, y tangential, z rolling), the layout of `open_work`.
    pub fn to_vec3(self) -> DVec3 {
        DVec3::new(self.damping, self.tangential, self.rolling)
    }
}

/// Opening half-kick and drift of velocity Verlet: `v += dt/2 · F/m`, `ω += dt/2 · T/I`,
/// `x += dt · v`, wrapped into the box. Fused with the pair list's skin check: the indices k
/// whose new position x has `moved(k, x)` are appended to `movers`, in ascending order (one
/// pass over the particles and one parallel region for both). Parallel over chunks of
/// [`PARTICLE_CHUNK`] particles, each with a plain loop over its slices; each chunk notes its
/// movers in its own buffer of `scratch` (kept between steps, so a step allocates nothing),
/// appended in chunk order.
pub fn kick_drift(
    p: &mut Particles,
    domain: &Domain,
    dt: f64,
    moved: impl Fn(usize, DVec3) -> bool + Sync,
    movers: &mut Vec<u32>,
    scratch: &mut Vec<Vec<u32>>,
) {
    let Particles { position, velocity, angular_velocity, force, torque, mass, radius, .. } = p;
    let n = position.len();
    let chunks = n.div_ceil(PARTICLE_CHUNK);
    if scratch.len() < chunks {
        scratch.resize_with(chunks, Vec::new);
    }
    let (force, torque, mass, radius) = (&force[..], &torque[..], &mass[..], &radius[..]);
    let (xs, vs, ws) = (Disjoint::new(position), Disjoint::new(velocity), Disjoint::new(angular_velocity));
    let found = Disjoint::new(scratch);
    crate::team::for_chunks_simd(chunks, |c| {
        // SAFETY: chunk c owns particles c·PARTICLE_CHUNK.. and its movers' buffer.
        let found = unsafe { found.at(c) };
        found.clear();
        for k in c * PARTICLE_CHUNK..((c + 1) * PARTICLE_CHUNK).min(n) {
            let m = mass[k];
            let load = Load { force: force[k], torque: torque[k], mass: m, inertia: sphere_inertia(m, radius[k]) };
            // SAFETY: as above.
            let (x, v, w) = unsafe { (xs.at(k), vs.at(k), ws.at(k)) };
            open_kick_drift(x, v, w, &load, domain, dt);
            if moved(k, *x) {
                found.push(k as u32);
            }
        }
    });
    for found in &scratch[..chunks] {
        movers.extend_from_slice(found);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `close_kick_free` must be `close_kick` with zero torque and zero parts, bit for bit,
    /// signed zeros included (they are stored in `open_work` and checkpointed).
    #[test]
    fn free_kick_is_the_general_kick_to_the_bit() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            match s % 5 {
                0 => 0.0,
                1 => -0.0,
                _ => ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 10f64.powi((s % 7) as i32 - 3),
            }
        };
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        for _ in 0..10_000 {
            let (v0, w0) = (DVec3::new(next(), next(), next()), DVec3::new(next(), next(), next()));
            let f = DVec3::new(next(), next(), -9.81 * next().abs());
            let (m, r, dt) = (1e-3 + next().abs(), 1e-3 + next().abs(), 1e-5);
            let load = Load { force: f, torque: DVec3::ZERO, mass: m, inertia: sphere_inertia(m, r) };
            let (mut v1, mut w1) = (v0, w0);
            let (close, open) = close_kick(&mut v1, &mut w1, &load, &KickParts::default(), dt);
            let (mut v2, mut w2) = (v0, w0);
            let open2 = close_kick_free(&mut v2, &mut w2, f, m, dt);
            assert_eq!((bits(v1), bits(w1)), (bits(v2), bits(w2)));
            assert_eq!(bits(open.to_vec3()), bits(open2.to_vec3()));
            // The closing half's work is a zero and adds nothing to a sum started at +0.
            assert_eq!(bits(close.to_vec3() + DVec3::ZERO), bits(DVec3::ZERO));
        }
    }
}
