//! The contact law of docs/physics.md, "The physics", as slots evaluated in a fixed order on shared geometry:
//! normal (Hertz with viscoelastic damping), tangential (Mindlin spring with Coulomb cap),
//! rolling (constant torque, summed per sphere and limited there; see `forces`).
//!
//! Pair coefficients are mixed once per material pair into a [`PairTable`]. Which slots a
//! scene needs is decided once per run ([`Features`]); the kernel is monomorphised over them
//! so a frictionless or rolling-free scene pays nothing for those terms.

pub mod damping;
pub mod geometry;
pub mod history;
pub mod kernel;
pub mod lanes;
pub mod normal;
pub mod rolling;
pub mod tangential;

pub use geometry::Geometry;
pub use kernel::{dispatch, Config, Job, Kernel, Switches};

use glam::DVec3;

/// Coefficients of one material pair, mixed once.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairParams {
    /// E* (Pa): 1/E* = (1−ν_i²)/Y_i + (1−ν_j²)/Y_j.
    pub e_star: f64,
    /// G* (Pa): 1/G* = 2(2−ν_i)(1+ν_i)/Y_i + 2(2−ν_j)(1+ν_j)/Y_j.
    pub g_star: f64,
    /// μ, sliding friction.
    pub friction: f64,
    /// μ_r, rolling friction.
    pub rolling_friction: f64,
    /// γ_n (s), normal damping time.
    pub damping: f64,
}

impl PairParams {
    /// Mix two materials (Y in Pa, ν) with the pair's μ, μ_r, γ_n.
    pub fn mix(y: [f64; 2], nu: [f64; 2], friction: f64, rolling_friction: f64, damping: f64) -> Self {
        let inv_e = (1.0 - nu[0] * nu[0]) / y[0] + (1.0 - nu[1] * nu[1]) / y[1];
        let inv_g = 2.0 * (2.0 - nu[0]) * (1.0 + nu[0]) / y[0] + 2.0 * (2.0 - nu[1]) * (1.0 + nu[1]) / y[1];
        PairParams { e_star: 1.0 / inv_e, g_star: 1.0 / inv_g, friction, rolling_friction, damping }
    }
}

/// Material properties by material index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialProps {
    /// ρ (kg/m³).
    pub density: f64,
    /// Y (Pa).
    pub youngs_modulus: f64,
    /// ν (−).
    pub poisson_ratio: f64,
    /// Particles of this material may break.
    pub breakable: bool,
}

/// Per-material-pair coefficients, a dense symmetric table indexed by material index.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTable {
    n: usize,
    table: Vec<PairParams>,
}

impl PairTable {
    /// A table from explicit entries (tests, benches): `entries[a*n+b]`.
    pub fn from_entries(n: usize, table: Vec<PairParams>) -> Self {
        assert_eq!(table.len(), n * n);
        PairTable { n, table }
    }

    /// Coefficients of the material pair (a, b).
    #[inline(always)]
    pub fn get(&self, a: u32, b: u32) -> &PairParams {
        &self.table[a as usize * self.n + b as usize]
    }

    /// Which slots any pair of the table needs.
    pub fn features(&self) -> Features {
        Features {
            tangential: self.table.iter().any(|p| p.friction > 0.0),
            rolling: self.table.iter().any(|p| p.rolling_friction > 0.0),
        }
    }
}

/// The contact slots a scene uses, decided once per run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Features {
    /// Some pair has friction: tangential springs are evaluated.
    pub tangential: bool,
    /// Some pair has rolling friction: rolling torques are evaluated.
    pub rolling: bool,
}

/// What one contact evaluation gives.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct ContactOut {
    /// Force on i (N); j gets exactly its negation.
    pub force: DVec3,
    /// n × F_t (N); the torque on a side of radius R is R·(n × F_t), for both sides.
    pub n_cross_ft: DVec3,
    /// μ_r·F_n (N); the rolling torque magnitude on a side of radius R is R times this.
    pub rolling: f64,
    /// The normal damping part of `force` (N): the clamped normal force minus its elastic
    /// part, along −n. The energy ledger books its work as dissipation.
    pub damping: DVec3,
    /// The tangential part of `force` (N): F_t, spring and damping together.
    pub tangential: DVec3,
}

/// Evaluate the contact law on shared geometry; `xi` is the contact's tangential spring,
/// advanced in place. The configuration `K` switches the tangential and rolling slots at compile
/// time ([`kernel`]), so a scene without friction or rolling resistance pays nothing for them. The slots:
///
/// - [`normal`]: Hertz, `(4/3) E* √R* δ^{3/2}`;
/// - [`damping`]: viscous normal damping, `F_n = 2 E* √(R* δ) ((2/3) δ + γ_n δ̇)`, clamped ≥ 0,
///   on i along −n;
/// - [`tangential`]: the Mindlin spring with history, capped at μ F_n;
/// - [`rolling`]: rolling resistance μ_r F_n (its torque limiter is [`rolling::torque`]).
#[inline(always)]
pub fn evaluate<K: Kernel>(p: &PairParams, g: &Geometry, xi: &mut DVec3, dt: f64) -> ContactOut {
    let sqrt_rd = (g.r_eff * g.delta).sqrt();
    let delta_dot = g.v_c.dot(g.n);
    let two_e_sqrt_rd = normal::stiffness(p, sqrt_rd);
    let f_n = damping::normal_force(p, two_e_sqrt_rd, g.delta, delta_dot);
    let f_el = normal::elastic_force(two_e_sqrt_rd, g.delta);
    let mut out = ContactOut { force: -f_n * g.n, damping: -(f_n - f_el) * g.n, ..Default::default() };
    if K::TANGENTIAL {
        let f_t = tangential::force(p, g, xi, dt, sqrt_rd, delta_dot, f_n);
        out.force += f_t;
        out.tangential = f_t;
        out.n_cross_ft = g.n.cross(f_t);
    }
    if K::ROLLING {
        out.rolling = rolling::resistance(p, f_n);
    }
    out
}

/// The elastic energy the contact law stores at force-bearing overlap `delta` with tangential
/// spring `xi` (J), as (normal, tangential) parts: the normal slot's Hertz energy
/// `(8/15) E* √R* δ^{5/2}` ([`hertz::energy`]) and the tangential slot's `½ k_t |ξ|²`
/// ([`tangential::energy`]); 0 when δ ≤ 0. The ledger, the energy of contacts and the
/// breakage commit all take it from here, as the force takes [`evaluate`].
pub fn spring_parts(params: &PairParams, r_eff: f64, delta: f64, xi: DVec3) -> (f64, f64) {
    if delta <= 0.0 {
        return (0.0, 0.0);
    }
    let k_t = tangential::stiffness(params, (r_eff * delta).sqrt());
    (hertz::energy(r_eff, params.e_star, delta), tangential::energy(k_t, xi))
}

/// [`evaluate`] with the slots chosen at run time (for the few wall-like contacts of the ball).
#[inline]
pub fn evaluate_with(f: Features, p: &PairParams, g: &Geometry, xi: &mut DVec3, dt: f64) -> ContactOut {
    struct Eval<'a> {
        p: &'a PairParams,
        g: &'a Geometry,
        xi: &'a mut DVec3,
        dt: f64,
    }
    impl Job for Eval<'_> {
        type Out = ContactOut;
        fn run<K: Kernel>(self) -> ContactOut {
            evaluate::<K>(self.p, self.g, self.xi, self.dt)
        }
    }
    dispatch(Switches { features: f, ..Default::default() }, Eval { p, g, xi, dt })
}

/// Rayleigh time of a sphere (s): `π R √(ρ/G) / (0.1631 ν + 0.8766)`, G = Y/(2(1+ν)).
pub fn rayleigh_time(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let g = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * radius * (density / g).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

/// Closed forms of the elastic Hertz impact (Johnson, *Contact Mechanics*, §11.4).
pub mod hertz {
    /// Contact duration (s): `2.8689 (m*²/(R* E*² v))^{1/5}`.
    pub fn contact_time(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
        2.868_9 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
    }
    /// Maximum overlap (m): `(15 m* v²/(16 E* √R*))^{2/5}`.
    pub fn max_overlap(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
        (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
    }
    /// Elastic energy stored at overlap δ (J): `(8/15) E* √R* δ^{5/2}`.
    pub fn energy(r_eff: f64, e_star: f64, delta: f64) -> f64 {
        8.0 / 15.0 * e_star * r_eff.sqrt() * delta.powf(2.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixing_equal_materials() {
        let p = PairParams::mix([1e7, 1e7], [0.4, 0.4], 0.5, 0.0, 0.0);
        // With equal materials 2E* = Y/(1−ν²).
        assert!((2.0 * p.e_star - 1e7 / (1.0 - 0.16)).abs() < 1e-6);
        assert!((p.g_star - 1e7 / (4.0 * 1.6 * 1.4)).abs() < 1e-6);
    }

    #[test]
    fn hertz_force_and_finite_difference_of_energy() {
        // The elastic force is the derivative of the stored energy: F = dU/dδ.
        let p = PairParams::mix([1e7, 2e7], [0.3, 0.25], 0.0, 0.0, 0.0);
        let (r_eff, delta, h) = (0.004, 1e-4, 1e-9);
        let g = Geometry { n: DVec3::Z, delta, r_eff, v_c: DVec3::ZERO };
        let mut xi = DVec3::ZERO;
        let f = evaluate::<Config<false, false, false, false, false>>(&p, &g, &mut xi, 1e-6).force;
        let du = (hertz::energy(r_eff, p.e_star, delta + h) - hertz::energy(r_eff, p.e_star, delta - h)) / (2.0 * h);
        assert!((f.z + du).abs() < 1e-7 * du, "{} vs {}", f.z, du);
        let closed = 4.0 / 3.0 * p.e_star * r_eff.sqrt() * delta.powf(1.5);
        assert!((f.z + closed).abs() < 1e-12 * closed);
    }

    #[test]
    fn tension_is_clamped() {
        let p = PairParams::mix([1e7, 1e7], [0.4, 0.4], 0.5, 0.0, 1e-3);
        // Separating fast: damping would pull; the normal force clamps at zero, so does F_t.
        let g = Geometry { n: DVec3::X, delta: 1e-6, r_eff: 0.01, v_c: DVec3::new(-10.0, 1.0, 0.0) };
        let mut xi = DVec3::ZERO;
        let out = evaluate::<Config<true, true, false, false, false>>(&p, &g, &mut xi, 1e-6);
        assert_eq!(out.force, DVec3::ZERO);
        assert_eq!(out.rolling, 0.0);
    }
}
