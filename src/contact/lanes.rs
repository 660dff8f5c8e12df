//! The contact law four sphere pairs at a time, in AVX2's 4-lane f64 registers: the pair
//! pass stages each force-bearing pair's inputs in a [`Batch`] and evaluates the batch here,
//! on CPUs with AVX2 ([`crate::simd::avx2`]); elsewhere (or with `DEMBREAK_BASELINE=1`) it
//! calls the scalar [`super::evaluate`] per pair.
//!
//! Each lane does the scalar path's IEEE operations in the scalar path's order:
//! [`super::Geometry::touching`] for the normal and the contact velocity, then
//! [`super::evaluate`] (normal, damping, tangential, rolling). Negation is a sign flip, a
//! branch is both sides computed and one kept per lane, and no multiply and add are fused,
//! so every lane gives the scalar path's bits (`tests` below compare them on random
//! contacts that take every branch; `tests/vector_paths.rs` compares whole runs).

use super::{ContactOut, Kernel, PairParams};
use glam::DVec3;

/// Pairs staged before a batch is evaluated: a multiple of 4, small enough to stay in L1.
pub const BATCH: usize = 64;

// Inputs per staged pair, one row each: the separation d = x_j − x_i, |d|, the force-bearing
// overlap, the tangential spring (updated in place) and the pair's coefficients. The spheres'
// radii, velocities and spins are gathered from the particle arrays by index.
const DX: usize = 0;
const DIST: usize = 3;
const DELTA: usize = 4;
const XI: usize = 5;
const E_STAR: usize = 8;
const G_STAR: usize = 9;
const MU: usize = 10;
const MU_R: usize = 11;
const GAMMA: usize = 12;
const INPUTS: usize = 13;

#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Row([f64; BATCH]);

#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Index([i64; BATCH]);

/// The spheres' data the kernel gathers (the particle arrays).
#[derive(Clone, Copy)]
pub struct Spheres<'a> {
    /// Radii (m).
    pub radius: &'a [f64],
    /// Velocities (m/s).
    pub velocity: &'a [DVec3],
    /// Angular velocities (rad/s).
    pub angular_velocity: &'a [DVec3],
}

/// Force-bearing pairs staged for evaluation, as rows of lanes.
pub struct Batch {
    len: usize,
    /// The largest staged sphere index and slot (checked against the arrays at a flush).
    top: (usize, usize),
    slot: [u32; BATCH],
    a: Index,
    b: Index,
    input: [Row; INPUTS],
}

impl Default for Batch {
    fn default() -> Self {
        Batch {
            len: 0,
            top: (0, 0),
            slot: [0; BATCH],
            a: Index([0; BATCH]),
            b: Index([0; BATCH]),
            input: [Row([0.0; BATCH]); INPUTS],
        }
    }
}

impl Batch {
    /// Stage the force-bearing pair of spheres `a`, `b` in chunk slot `slot`: separation `d`
    /// (|d| = `dist`), force-bearing overlap `delta`, spring `xi`, coefficients `p`. Returns
    /// whether the batch is full (then [`Batch::flush`] it).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        slot: usize,
        a: usize,
        b: usize,
        d: DVec3,
        dist: f64,
        delta: f64,
        xi: DVec3,
        p: &PairParams,
    ) -> bool {
        let l = self.len;
        assert!(l < BATCH, "flush a full batch before pushing");
        self.slot[l] = slot as u32;
        self.top = (self.top.0.max(a.max(b)), self.top.1.max(slot));
        self.a.0[l] = a as i64;
        self.b.0[l] = b as i64;
        let row = &mut self.input;
        macro_rules! put {
            ($($r:expr => $v:expr),* $(,)?) => { $(row[$r].0[l] = $v;)* };
        }
        put!(DX => d.x, DX + 1 => d.y, DX + 2 => d.z, DIST => dist, DELTA => delta);
        put!(XI => xi.x, XI + 1 => xi.y, XI + 2 => xi.z);
        put!(E_STAR => p.e_star, G_STAR => p.g_star, MU => p.friction, MU_R => p.rolling_friction, GAMMA => p.damping);
        self.len = l + 1;
        l + 1 == BATCH
    }

    /// Evaluate the staged pairs (time step `dt`, the spheres' data in `spheres`) and store
    /// each one's result in `out[slot]` and its advanced spring in `xi[slot]`; the batch is
    /// empty afterwards. Only on CPUs with AVX2 (the pair pass stages pairs only there).
    pub fn flush<K: Kernel>(&mut self, spheres: Spheres, dt: f64, out: &mut [ContactOut], xi: &mut [DVec3]) {
        let len = self.len;
        if len == 0 {
            return;
        }
        // Lanes past the end repeat the last pair (valid indices, finite inputs); their
        // results are not stored.
        let padded = len.div_ceil(4) * 4;
        for row in self.input.iter_mut() {
            let last = row.0[len - 1];
            row.0[len..padded].fill(last);
        }
        for index in [&mut self.a, &mut self.b] {
            let last = index.0[len - 1];
            index.0[len..padded].fill(last);
        }
        let n = spheres.radius.len().min(spheres.velocity.len()).min(spheres.angular_velocity.len());
        assert!(self.top.0 < n && self.top.1 < out.len().min(xi.len()), "sphere or slot out of range");
        #[cfg(target_arch = "x86_64")]
        {
            assert!(crate::simd::avx2(), "the 4-lane kernel needs AVX2");
            // SAFETY: the CPU has AVX2; every index and slot was checked above.
            unsafe { self.evaluate_avx2::<K>(spheres, dt, out, xi) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (spheres, dt, out, xi);
            unreachable!("the 4-lane kernel needs AVX2");
        }
        self.len = 0;
        self.top = (0, 0);
    }

    /// The staged pairs four at a time (padded to a multiple of 4 by [`Batch::flush`]), the
    /// results stored straight into the pair slots.
    ///
    /// # Safety
    /// The CPU has AVX2; every staged index is below the spheres' length and every slot below
    /// `out.len()` and `xi.len()`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2<K: Kernel>(&mut self, spheres: Spheres, dt: f64, out: &mut [ContactOut], xi: &mut [DVec3]) {
        use std::arch::x86_64::*;
        const _: () = assert!(std::mem::size_of::<ContactOut>() == 13 * 8 && std::mem::size_of::<DVec3>() == 24);
        let len = self.len;
        let inp = self.input.as_ptr() as *const f64;
        let (radius, velocity) = (spheres.radius.as_ptr(), spheres.velocity.as_ptr() as *const f64);
        let spin = spheres.angular_velocity.as_ptr() as *const f64;
        let (out_p, xi_p) = (out.as_mut_ptr() as *mut f64, xi.as_mut_ptr() as *mut f64);
        let zero = _mm256_setzero_pd();
        let two_thirds = _mm256_set1_pd(2.0 / 3.0);
        let two = _mm256_set1_pd(2.0);
        let eight = _mm256_set1_pd(8.0);
        let dtv = _mm256_set1_pd(dt);
        use v4::*;
        let mut l = 0;
        while l < len {
            // SAFETY (here and below): rows are BATCH lanes aligned to 32 bytes and l + 4 ≤ BATCH;
            // the gathered indices and the stored slots are in range (the caller's contract).
            let ld = |r: usize| unsafe { _mm256_load_pd(inp.add(r * BATCH + l)) };
            let index = |ix: &Index| unsafe { _mm256_load_si256(ix.0.as_ptr().add(l) as *const __m256i) };
            let (ia, ib) = (index(&self.a), index(&self.b));
            let (ia3, ib3) =
                (_mm256_add_epi64(_mm256_add_epi64(ia, ia), ia), _mm256_add_epi64(_mm256_add_epi64(ib, ib), ib));
            let gather3 =
                |base: *const f64, i3: __m256i| [0, 1, 2].map(|k| unsafe { _mm256_i64gather_pd::<8>(base.add(k), i3) });
            // Geometry::touching: the normal, R*, the contact velocity.
            let (ra, rb) = unsafe { (_mm256_i64gather_pd::<8>(radius, ia), _mm256_i64gather_pd::<8>(radius, ib)) };
            let (va, vb) = (gather3(velocity, ia3), gather3(velocity, ib3));
            let (wa, wb) = (gather3(spin, ia3), gather3(spin, ib3));
            let dist = ld(DIST);
            let n = [div(ld(DX), dist), div(ld(DX + 1), dist), div(ld(DX + 2), dist)];
            let r_eff = div(mul(ra, rb), add(ra, rb));
            let u = [0, 1, 2].map(|k| add(mul(ra, wa[k]), mul(rb, wb[k])));
            let un = cross(u, n);
            let v_c = [0, 1, 2].map(|k| add(sub(va[k], vb[k]), un[k]));
            // evaluate: normal and damping.
            let delta = ld(DELTA);
            let gamma = ld(GAMMA);
            let sqrt_rd = _mm256_sqrt_pd(mul(r_eff, delta));
            let delta_dot = dot(v_c, n);
            let two_e = mul(mul(two, ld(E_STAR)), sqrt_rd);
            let f_n = _mm256_max_pd(mul(two_e, add(mul(two_thirds, delta), mul(gamma, delta_dot))), zero);
            let f_el = mul(mul(two_e, two_thirds), delta);
            let (nf, nd) = (neg(f_n), neg(sub(f_n, f_el)));
            let mut force = n.map(|c| mul(nf, c));
            let damp = n.map(|c| mul(nd, c));
            let (mut xi_new, mut f_t, mut nc) = ([zero; 3], [zero; 3], [zero; 3]);
            if K::TANGENTIAL {
                let k_t = mul(mul(eight, ld(G_STAR)), sqrt_rd);
                let x = [ld(XI), ld(XI + 1), ld(XI + 2)];
                (f_t, xi_new) = tangential(n, v_c, delta_dot, x, k_t, gamma, mul(ld(MU), f_n), dtv);
                for k in 0..3 {
                    force[k] = add(force[k], f_t[k]);
                }
                nc = cross(n, f_t);
            }
            let roll = if K::ROLLING { mul(ld(MU_R), f_n) } else { zero };
            // ContactOut's 13 fields in order: force, n × F_t, rolling, damping, tangential.
            let g0 = transpose([force[0], force[1], force[2], nc[0]]);
            let g1 = transpose([nc[1], nc[2], roll, damp[0]]);
            let g2 = transpose([damp[1], damp[2], f_t[0], f_t[1]]);
            // The last field beside the spring: lane k holds (ξx, ξy, ξz, F_t,z).
            let g3 = transpose([xi_new[0], xi_new[1], xi_new[2], f_t[2]]);
            let store = |k: usize| {
                let s = self.slot[l + k] as usize;
                unsafe {
                    let o = out_p.add(13 * s);
                    _mm256_storeu_pd(o, g0[k]);
                    _mm256_storeu_pd(o.add(4), g1[k]);
                    _mm256_storeu_pd(o.add(8), g2[k]);
                    let hi = _mm256_extractf128_pd::<1>(g3[k]);
                    _mm_storeh_pd(o.add(12), hi);
                    if K::TANGENTIAL {
                        let x = xi_p.add(3 * s);
                        _mm_storeu_pd(x, _mm256_castpd256_pd128(g3[k]));
                        _mm_store_sd(x.add(2), hi);
                    }
                }
            };
            if l + 4 <= len {
                store(0);
                store(1);
                store(2);
                store(3);
            } else {
                (0..len - l).for_each(store);
            }
            l += 4;
        }
    }
}

/// The 4-lane operations, each lane the scalar operation of the same name (glam's order).
#[cfg(target_arch = "x86_64")]
mod v4 {
    use std::arch::x86_64::*;
    pub use std::arch::x86_64::{
        _mm256_add_pd as add, _mm256_div_pd as div, _mm256_mul_pd as mul, _mm256_sub_pd as sub,
    };

    /// Four f64 lanes.
    pub type V = __m256d;

    /// −v (the sign flipped, as scalar negation).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn neg(v: V) -> V {
        _mm256_xor_pd(v, _mm256_set1_pd(-0.0))
    }

    /// a·b as `DVec3::dot`: (x x' + y y') + z z'.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn dot(a: [V; 3], b: [V; 3]) -> V {
        add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
    }

    /// a × b as `DVec3::cross`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn cross(a: [V; 3], b: [V; 3]) -> [V; 3] {
        [
            sub(mul(a[1], b[2]), mul(b[1], a[2])),
            sub(mul(a[2], b[0]), mul(b[2], a[0])),
            sub(mul(a[0], b[1]), mul(b[0], a[1])),
        ]
    }

    /// Four rows of four lanes into four lanes of four rows: `c[k]` holds lane k of `r[0..4]`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn transpose(r: [V; 4]) -> [V; 4] {
        let (t0, t1) = (_mm256_unpacklo_pd(r[0], r[1]), _mm256_unpackhi_pd(r[0], r[1]));
        let (t2, t3) = (_mm256_unpacklo_pd(r[2], r[3]), _mm256_unpackhi_pd(r[2], r[3]));
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }

    /// [`crate::contact::tangential::force`] in lanes: normal `n`, contact velocity `v_c`,
    /// normal speed `delta_dot`, spring `xi`, stiffness `k_t`, damping time `gamma`, cap
    /// μ F_n, step `dt`. Returns F_t and the advanced spring.
    #[inline]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub fn tangential(
        n: [V; 3],
        v_c: [V; 3],
        delta_dot: V,
        mut xi: [V; 3],
        k_t: V,
        gamma: V,
        cap: V,
        dt: V,
    ) -> ([V; 3], [V; 3]) {
        let zero = _mm256_setzero_pd();
        let v_t = [0, 1, 2].map(|k| sub(v_c[k], mul(delta_dot, n[k])));
        // The spring onto the tangent plane, its length kept (where it has one).
        let len2 = dot(xi, xi);
        let xn = dot(xi, n);
        let proj = [0, 1, 2].map(|k| sub(xi[k], mul(xn, n[k])));
        let plen2 = dot(proj, proj);
        let scale = _mm256_sqrt_pd(div(len2, plen2));
        let (has_len, has_proj) = (_mm256_cmp_pd::<_CMP_GT_OQ>(len2, zero), _mm256_cmp_pd::<_CMP_GT_OQ>(plen2, zero));
        for k in 0..3 {
            let rotated = _mm256_and_pd(mul(proj[k], scale), has_proj);
            xi[k] = add(_mm256_blendv_pd(xi[k], rotated, has_len), mul(v_t[k], dt));
        }
        let damp_k = mul(gamma, k_t);
        let damp_t = v_t.map(|c| mul(damp_k, c));
        let nk = neg(k_t);
        let mut f_t = [0, 1, 2].map(|k| sub(mul(nk, xi[k]), damp_t[k]));
        // Coulomb's cap, and the spring set to the capped force's elastic part.
        let ft2 = dot(f_t, f_t);
        let capped = _mm256_cmp_pd::<_CMP_GT_OQ>(ft2, mul(cap, cap));
        let s = div(cap, _mm256_sqrt_pd(ft2));
        for k in 0..3 {
            let f_c = mul(f_t[k], s);
            let x_c = div(neg(add(f_c, damp_t[k])), k_t);
            f_t[k] = _mm256_blendv_pd(f_t[k], f_c, capped);
            xi[k] = _mm256_blendv_pd(xi[k], x_c, capped);
        }
        (f_t, xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::geometry::Body;
    use crate::contact::{Config, Geometry};
    use crate::state::RunRng;

    /// Random touching pairs and springs that take every branch: new and old springs, springs
    /// along the normal (no tangent part), capped and uncapped, pulling (clamped) contacts.
    /// Staged pairs, their scalar inputs, and the spheres' fields (radius, velocity, spin).
    type Staged = (Batch, Vec<(Geometry, PairParams, DVec3)>, [Vec<f64>; 7]);

    fn staged(seed: u64, n: usize) -> Staged {
        let mut rng = RunRng::seeded(seed);
        let mut batch = Batch::default();
        let mut cases = Vec::new();
        // The spheres' radii, velocities and spins, x, y, z apart: sphere 2k and 2k + 1 make pair k.
        let mut spheres: [Vec<f64>; 7] = Default::default();
        let range = |rng: &mut RunRng, r: std::ops::Range<f64>| r.start + (r.end - r.start) * rng.uniform();
        let v3 = |rng: &mut RunRng, s: f64| DVec3::new(range(rng, -s..s), range(rng, -s..s), range(rng, -s..s));
        for slot in 0..n {
            let (ra, rb) = (range(&mut rng, 1e-3..1e-2), range(&mut rng, 1e-3..1e-2));
            let sum: f64 = ra + rb;
            let dir = v3(&mut rng, 1.0).normalize();
            let d = dir * sum * range(&mut rng, 0.95..0.9999);
            // Relative speeds from 1e-4 to 2 m/s, so that some springs stick and some slide.
            let speed = 10f64.powf(range(&mut rng, -4.0..0.3));
            let a = Body { radius: ra, velocity: v3(&mut rng, speed), angular_velocity: v3(&mut rng, 100.0 * speed) };
            let b = Body { radius: rb, velocity: v3(&mut rng, speed), angular_velocity: v3(&mut rng, 100.0 * speed) };
            for body in [&a, &b] {
                let [vx, vy, vz] = body.velocity.to_array();
                let [wx, wy, wz] = body.angular_velocity.to_array();
                for (field, v) in spheres.iter_mut().zip([body.radius, vx, vy, vz, wx, wy, wz]) {
                    field.push(v);
                }
            }
            let dist = d.length();
            let mut g = Geometry::touching(d, dist, &a, &b);
            // Sometimes a sibling offset has eaten part of the overlap.
            if rng.uniform() < 0.2 {
                g.delta *= range(&mut rng, 0.01..1.0);
            }
            let xi = match slot % 4 {
                0 => DVec3::ZERO,
                1 => g.n * range(&mut rng, -1e-4..1e-4),
                _ => {
                    let scale = 10f64.powf(range(&mut rng, -7.0..-3.0));
                    v3(&mut rng, scale)
                }
            };
            let p = PairParams {
                e_star: range(&mut rng, 1e6..1e9),
                g_star: range(&mut rng, 1e6..1e9),
                friction: range(&mut rng, 0.0..1.0),
                rolling_friction: range(&mut rng, 0.0..0.1),
                damping: range(&mut rng, 0.0..1e-4),
            };
            let full = batch.push(slot, 2 * slot, 2 * slot + 1, d, dist, g.delta, xi, &p);
            assert_eq!(full, slot + 1 == BATCH);
            cases.push((g, p, xi));
        }
        (batch, cases, spheres)
    }

    /// The batch of `n` pairs of `seed` against the scalar path, bit for bit; returns how
    /// many were capped by friction and how many clamped (no force).
    fn check<K: Kernel>(seed: u64, n: usize) -> [usize; 2] {
        let dt = 2e-6;
        let (mut batch, cases, f) = staged(seed, n);
        let vec3 =
            |k: usize| (0..f[0].len()).map(|s| DVec3::new(f[k][s], f[k + 1][s], f[k + 2][s])).collect::<Vec<_>>();
        let (velocity, angular_velocity) = (vec3(1), vec3(4));
        let spheres = Spheres { radius: &f[0], velocity: &velocity, angular_velocity: &angular_velocity };
        // Every slot starts with a marker: the slots the batch does not hold keep it.
        let marker = ContactOut { rolling: 7.0, ..Default::default() };
        let mut out = vec![marker; n + 1];
        let mut xi = vec![DVec3::splat(7.0); n + 1];
        batch.flush::<K>(spheres, dt, &mut out, &mut xi);
        assert_eq!((out[n], xi[n]), (marker, DVec3::splat(7.0)), "a slot past the batch was written");
        let (mut capped, mut clamped) = (0, 0);
        for (s, (g, p, xi0)) in cases.iter().enumerate() {
            let mut x = *xi0;
            let want = crate::contact::evaluate::<K>(p, g, &mut x, dt);
            let bits = |c: &ContactOut| {
                let v = [c.force, c.n_cross_ft, c.damping, c.tangential];
                (v.map(|v| v.to_array().map(f64::to_bits)), c.rolling.to_bits())
            };
            assert_eq!(bits(&out[s]), bits(&want), "pair {s} of seed {seed}");
            if K::TANGENTIAL {
                assert_eq!(xi[s].to_array().map(f64::to_bits), x.to_array().map(f64::to_bits), "spring {s}");
                // Capped: |F_t| = μ F_n (to rounding), with F_n from the normal part −F_n n.
                let f_n = -(want.force - want.tangential).dot(g.n);
                capped += usize::from(want.tangential.length() >= p.friction * f_n * (1.0 - 1e-12));
            } else {
                assert_eq!(xi[s], DVec3::splat(7.0), "no spring without friction");
            }
            clamped += usize::from(want.force == DVec3::ZERO);
        }
        [capped, clamped]
    }

    #[test]
    fn four_lanes_give_the_scalar_bits() {
        crate::simd::force_baseline(false);
        if !crate::simd::avx2() {
            eprintln!("this CPU has no AVX2: the lanes are not compiled in here");
            return;
        }
        let mut counts = [[0; 2]; 4];
        let mut pairs = 0;
        for seed in 0..24 {
            // Full batches and every remainder of 4.
            let n = [BATCH, BATCH - 1, 1, 2, 3, 38][seed as usize % 6];
            pairs += n;
            let add = |c: &mut [usize; 2], d: [usize; 2]| (c[0], c[1]) = (c[0] + d[0], c[1] + d[1]);
            add(&mut counts[0], check::<Config<true, true, false, true, false>>(seed, n));
            add(&mut counts[1], check::<Config<true, false, false, false, false>>(seed + 100, n));
            add(&mut counts[2], check::<Config<false, true, false, false, false>>(seed + 200, n));
            add(&mut counts[3], check::<Config<false, false, false, false, false>>(seed + 300, n));
        }
        for (k, [capped, clamped]) in counts.into_iter().enumerate() {
            // Every branch taken: capped and sticking springs, clamped and pushing contacts.
            if k < 2 {
                assert!(capped > pairs / 10 && capped < pairs * 9 / 10, "config {k}: {capped} of {pairs} capped");
            }
            assert!(clamped > 0 && clamped < pairs / 2, "config {k}: {clamped} of {pairs} clamped");
        }
    }
}
