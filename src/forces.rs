//! The parallel force loop, deterministic for any number of threads.
//!
//! 1. **Per contact** (parallel over pair slots, in chunks of the slots of 256 particles):
//!    geometry, the contact law, history update; the result (force on i, n × F_t, μ_r F_n)
//!    is stored in the slot, and both spheres of a touching slot are flagged. With AVX2 the
//!    force-bearing pairs of a chunk are staged and evaluated four at a time
//!    ([`crate::contact::lanes`], the same bits as the scalar law). Each pair is evaluated
//!    once, so Newton's third law holds exactly: j receives the bit-for-bit negation.
//! 2. **Per particle** (parallel over particles): each flagged sphere sums its own slots in
//!    ascending slot order (the pair list's index; an unflagged one has no touching slot, so
//!    its sums are its weight and zeros without visiting them), adds wall contacts (floor,
//!    ball) and gravity, applies the rolling limiter, and does the closing half-kick of
//!    velocity Verlet.
//!
//! No per-thread partial sums: every floating-point sum has a fixed order. The only atomics
//! are the flags (set to 1 by either side's worker, read after the pass). Both passes
//! allocate nothing (the flags are resized only when the particle count changes).

use crate::contact::geometry::Body;
use crate::contact::history::{advance, History, Phase};
use crate::contact::lanes::{Batch, Spheres};
use crate::contact::{dispatch, evaluate, ContactOut, Geometry, Job, Kernel, PairParams, PairTable, Switches};
use crate::domain::Domain;
use crate::integrate::{close_kick, KickParts, Load, Work, PARTICLE_CHUNK};
use crate::neighbor::PairList;
use crate::state::{sphere_inertia, Contacts, Particles};
use crate::team::Disjoint;
use glam::DVec3;
use std::sync::atomic::{AtomicU8, Ordering};

thread_local! {
    /// Each worker's staging area for the 4-lane contact kernel ([`crate::contact::lanes`]).
    static BATCH: std::cell::Cell<Option<Box<Batch>>> = const { std::cell::Cell::new(None) };
}

#[inline(always)]
fn body(p: &Particles, k: usize) -> Body {
    Body { radius: p.radius[k], velocity: p.velocity[k], angular_velocity: p.angular_velocity[k] }
}

/// Pass 1 over all pair slots. Returns the deepest overlap over the smaller radius. With
/// `s.openings`, a contact that opens this step stores its normal speed |v_c·n| in
/// `pairs.opened[slot]` (0 otherwise), for particle–particle breakage. With `s.offsets` (scenes
/// that break particles), sibling overlap offsets are honoured: see
/// [`crate::contact::history::sibling_overlap`].
pub fn pair_pass(
    p: &Particles,
    c: &mut Contacts,
    pairs: &mut PairList,
    table: &PairTable,
    domain: &Domain,
    s: Switches,
    dt: f64,
) -> f64 {
    struct Pass<'a> {
        p: &'a Particles,
        c: &'a mut Contacts,
        pairs: &'a mut PairList,
        table: &'a PairTable,
        domain: &'a Domain,
        dt: f64,
    }
    impl Job for Pass<'_> {
        type Out = f64;
        fn run<K: Kernel>(self) -> f64 {
            pair_pass_impl::<K>(self.p, self.c, self.pairs, self.table, self.domain, self.dt)
        }
    }
    // The floor plays no part in the pair pass: one configuration serves scenes with and without.
    let s = Switches { floor: false, ..s };
    dispatch(s, Pass { p, c, pairs, table, domain, dt })
}

fn pair_pass_impl<K: Kernel>(
    p: &Particles,
    c: &mut Contacts,
    pairs: &mut PairList,
    table: &PairTable,
    domain: &Domain,
    dt: f64,
) -> f64 {
    let Contacts { i, j, xi, offset, touch } = c;
    let (i, j) = (&*i, &*j);
    let n = p.len();
    // Chunk c holds the slots whose i is in particle chunk c (the particle pass's and the kick's
    // chunk c), so the worker that owns those particles from step to step also evaluates their
    // pairs: with the particles in cell order, the other worker reads and writes only the spheres
    // near the boundary of the two blocks. The chunking changes no bits: each slot's result is
    // its own, and the deepest overlap is a maximum. (Every update and build leaves the index
    // current.)
    assert!(pairs.indexed(n), "the pair pass needs the pair list's index");
    let PairList { out, opened, chunk_deepest: deepest_of, i_start, touched, .. } = pairs;
    if touched.0.len() != n {
        touched.0 = (0..n).map(|_| AtomicU8::new(0)).collect();
    }
    let touched = &touched.0[..];
    let total = out.len();
    let chunks = n.div_ceil(PARTICLE_CHUNK);
    let i_start = &i_start[..];
    let range = |c: usize| i_start[c * PARTICLE_CHUNK] as usize..i_start[((c + 1) * PARTICLE_CHUNK).min(n)] as usize;
    if K::OPENINGS {
        opened.resize(total, 0.0);
    }
    let opened = Disjoint::new(opened);
    let (outs, xis, offsets, touches) =
        (Disjoint::new(out), Disjoint::new(xi), Disjoint::new(offset), Disjoint::new(touch));
    // Force-bearing pairs go through the 4-lane kernel where the CPU has AVX2.
    let lanes = crate::simd::avx2();
    let spheres = Spheres { radius: &p.radius, velocity: &p.velocity, angular_velocity: &p.angular_velocity };
    crate::team::map_chunks(chunks, deepest_of, |c| {
        let r = range(c);
        let (base, len) = (r.start, r.len());
        // SAFETY: chunk c owns slots base..base + len of every per-slot array.
        let (out, xi, offset, touch) = unsafe {
            (outs.slice(base, len), xis.slice(base, len), offsets.slice(base, len), touches.slice(base, len))
        };
        let mut batch = BATCH.take().unwrap_or_default();
        let mut deepest = 0.0f64;
        for s in 0..len {
            let (a, b) = (i[base + s] as usize, j[base + s] as usize);
            let d = domain.separation(p.position[a], p.position[b]);
            // Apart (the common case among listed pairs): decided from the positions and
            // radii alone, before the velocities are read.
            let sum = p.radius[a] + p.radius[b];
            let dist2 = d.length_squared();
            let touching = Geometry::overlap(dist2, sum);
            if !touching && touch[s] == 0 {
                // Apart and not touching before: no force, and the slot's result is not read
                // (readers test `touch`; after a list update it may hold another pair's).
                if K::OPENINGS {
                    // SAFETY: slot base + s belongs to this chunk only.
                    unsafe { *opened.at(base + s) = 0.0 };
                }
                continue;
            }
            let dist = dist2.sqrt();
            let full = || Geometry::touching(d, dist, &body(p, a), &body(p, b));
            // The lanes need only the overlap here (the force-bearing one after `advance`).
            let mut geometry = match (touching, lanes) {
                (false, _) => None,
                (true, false) => Some(full()),
                (true, true) => Some(Geometry { n: DVec3::ZERO, delta: sum - dist, r_eff: 0.0, v_c: DVec3::ZERO }),
            };
            let history = History { xi: &mut xi[s], offset: &mut offset[s], touch: &mut touch[s] };
            let (new, phase) = advance(history, geometry.as_mut(), K::OFFSETS);
            if touch[s] != 0 {
                // The particle pass reads this slot for both spheres.
                touched[a].store(1, Ordering::Relaxed);
                touched[b].store(1, Ordering::Relaxed);
            }
            if K::OPENINGS {
                let v_n = match (new, lanes) {
                    (false, _) => 0.0,
                    (true, false) => geometry.map_or(0.0, |g| g.v_c.dot(g.n).abs()),
                    (true, true) => {
                        let g = full();
                        g.v_c.dot(g.n).abs()
                    }
                };
                // SAFETY: as above.
                unsafe { *opened.at(base + s) = v_n };
            }
            match (phase, &geometry) {
                (Phase::Bearing, Some(g)) => {
                    let params = table.get(p.material[a], p.material[b]);
                    if lanes {
                        if batch.push(s, a, b, d, dist, g.delta, xi[s], params) {
                            batch.flush::<K>(spheres, dt, out, xi);
                        }
                    } else {
                        out[s] = evaluate::<K>(params, g, &mut xi[s], dt);
                    }
                    deepest = deepest.max(g.delta / p.radius[a].min(p.radius[b]));
                }
                // At or inside the rest overlap, or just closed: no force.
                _ => out[s] = ContactOut::default(),
            }
        }
        batch.flush::<K>(spheres, dt, out, xi);
        BATCH.set(Some(batch));
        deepest
    });
    deepest_of.iter().fold(0.0, |a, &b| a.max(b))
}

/// Wall and body inputs of pass 2.
pub struct ParticlePassCtx<'a> {
    /// Contact coefficients.
    pub table: &'a PairTable,
    /// The pair contacts (their touching flags; the results are in the pair list's slots).
    pub contacts: &'a Contacts,
    /// The box and floor.
    pub domain: &'a Domain,
    /// The kernel's switches (slots in use, offsets, floor); see [`crate::contact::kernel`].
    pub switches: Switches,
    /// Time step (s).
    pub dt: f64,
    /// Extra per-particle contact sums (the ball's contacts), when a ball is in play.
    pub external: Option<&'a [ExternalSum]>,
}

/// A contact sum computed outside the pair list for one particle (e.g. the ball's).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExternalSum {
    /// Total force (N).
    pub force: DVec3,
    /// Torque from the tangential forces (N·m).
    pub torque: DVec3,
    /// Rolling torque magnitude from these contacts before limiting (N·m).
    pub rolling: f64,
    /// Normal damping and tangential parts of `force` (N), for the energy ledger.
    pub damping: DVec3,
    /// Tangential part of `force` (N).
    pub tangential: DVec3,
}

/// What the particle pass found, per chunk and combined in chunk order (so sums do not
/// depend on the thread count).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PassSummary {
    /// Deepest force-bearing floor overlap over the radius.
    pub deepest: f64,
    /// Largest |v|² after the closing kick (m²/s²).
    pub max_v2: f64,
    /// First particle (index) with a non-finite position, velocity or spin, or entirely below
    /// the floor (its top under z = 0).
    pub bad: Option<usize>,
    /// Work of this step's forces over their two half-kicks (this closing kick and the next
    /// step's opening kick, booked now; see [`particle_pass`]).
    pub work: Work,
}

impl PassSummary {
    /// Note particle k after its closing kick (new velocity `v`, spin `w`, position `x`): the
    /// largest |v|² so far, and the first that is non-finite or (`below()`, asked only then) entirely
    /// under the floor.
    #[inline(always)]
    fn watch(&mut self, k: usize, v: DVec3, w: DVec3, x: &DVec3, below: impl FnOnce() -> bool) {
        let v2 = v.length_squared();
        self.max_v2 = self.max_v2.max(v2);
        if self.bad.is_none() && (!(v2.is_finite() && x.is_finite() && w.is_finite()) || below()) {
            self.bad = Some(k);
        }
    }

    fn combine(mut self, o: &PassSummary) -> PassSummary {
        self.deepest = self.deepest.max(o.deepest);
        self.max_v2 = self.max_v2.max(o.max_v2);
        self.bad = self.bad.or(o.bad);
        self.work += o.work;
        self
    }
}

/// Pass 2 over all particles: sums, floor, gravity, rolling limiter, closing half-kick.
///
/// Energy ledger: the work of a force F over a half-kick from v to v' is exactly
/// `(dt/2) F·(v + v')/2` (the kinetic-energy change it causes), and the next step's opening
/// kick uses the same F, from v' to v'' = v' + (dt/2) F/m. Both halves of the work of the
/// damping, tangential and rolling parts are booked here (their sum is `dt F·v'`, and
/// `dt T·ω'` for torques); the opening half is also kept per particle in `open_work`, so that a
/// particle removed by a breakage commit before its opening kick can take it back.
pub fn particle_pass(
    p: &mut Particles,
    pairs: &PairList,
    ctx: &ParticlePassCtx,
    scratch: &mut Vec<PassSummary>,
) -> PassSummary {
    struct Pass<'a, 'b> {
        p: &'a mut Particles,
        pairs: &'a PairList,
        ctx: &'a ParticlePassCtx<'b>,
        scratch: &'a mut Vec<PassSummary>,
    }
    impl Job for Pass<'_, '_> {
        type Out = PassSummary;
        fn run<K: Kernel>(self) -> PassSummary {
            particle_pass_impl::<K>(self.p, self.pairs, self.ctx, self.scratch)
        }
    }
    // Openings are the pair pass's business.
    let s = Switches { openings: false, ..ctx.switches };
    dispatch(s, Pass { p, pairs, ctx, scratch })
}

/// Particle k's sums over its touching pair slots, in slot order (a slot that does not touch
/// is skipped: after a list update its result may be another pair's): force, torque, rolling resistance,
/// the damping and tangential parts, and whether any slot touches. The force starts from
/// `gravity` (the particle's weight), as the sum always has.
struct Sums {
    f: DVec3,
    t: DVec3,
    roll: f64,
    f_damp: DVec3,
    f_tang: DVec3,
    touched: bool,
}

impl Sums {
    /// The sums over no touching slot, as [`slot_sums`] gives them then: bit for bit.
    #[inline(always)]
    fn untouched(gravity: DVec3) -> Sums {
        Sums { f: gravity, t: DVec3::ZERO, roll: 0.0, f_damp: DVec3::ZERO, f_tang: DVec3::ZERO, touched: false }
    }
}

#[inline(always)]
fn slot_sums<K: Kernel>(pairs: &PairList, touch: &[u8], k: usize, r: f64, gravity: DVec3) -> Sums {
    let mut u = Sums::untouched(gravity);
    // Ascending slot order: k's slots as the pair's j (force −F), then its run as i (+F).
    let (j_side, i_side) = pairs.slots_of(k);
    let mut add = |slot: usize, as_i: bool| {
        if touch[slot] == 0 {
            return;
        }
        u.touched = true;
        let o = &pairs.out[slot];
        if as_i {
            u.f += o.force;
            u.f_damp += o.damping;
            if K::TANGENTIAL {
                u.f_tang += o.tangential;
            }
        } else {
            u.f -= o.force;
            u.f_damp -= o.damping;
            if K::TANGENTIAL {
                u.f_tang -= o.tangential;
            }
        }
        if K::TANGENTIAL {
            u.t += r * o.n_cross_ft;
        }
        if K::ROLLING {
            u.roll += r * o.rolling;
        }
    };
    for &s in j_side {
        add(s as usize, false);
    }
    for s in i_side {
        add(s, true);
    }
    u
}

fn particle_pass_impl<K: Kernel>(
    p: &mut Particles,
    pairs: &PairList,
    ctx: &ParticlePassCtx,
    scratch: &mut Vec<PassSummary>,
) -> PassSummary {
    let n = p.len();
    let gravity = ctx.domain.gravity;
    let floor_mat = ctx.domain.floor.unwrap_or(0);
    let (force, torque, vel, omega) = (
        Disjoint::new(&mut p.force),
        Disjoint::new(&mut p.torque),
        Disjoint::new(&mut p.velocity),
        Disjoint::new(&mut p.angular_velocity),
    );
    let (floor_xi, floor_touch) = (Disjoint::new(&mut p.floor_xi), Disjoint::new(&mut p.floor_touch));
    let floor_offset = Disjoint::new(&mut p.floor_offset);
    let open_work = Disjoint::new(&mut p.open_work);
    let offsets = K::OFFSETS;
    let (radius, mass, material, position) = (&p.radius, &p.mass, &p.material, &p.position);
    let touch = &ctx.contacts.touch[..];
    // Set by this step's pair pass for every sphere with a touching slot (without a pair pass
    // for these spheres, every sphere's slots are visited).
    let flags = (pairs.touched.0.len() == n).then_some(&pairs.touched.0[..]);
    crate::team::map_chunks(n.div_ceil(PARTICLE_CHUNK), scratch, |c| {
        let mut sum = PassSummary::default();
        for k in c * PARTICLE_CHUNK..((c + 1) * PARTICLE_CHUNK).min(n) {
            // SAFETY: particle k is handled by this task only.
            let (fk, tk, vk, wk) = unsafe { (force.at(k), torque.at(k), vel.at(k), omega.at(k)) };
            let r = radius[k];
            let m = mass[k];
            // The sums of the touching slots, in slot order; a sphere none of whose slots
            // touches (the pair pass says so) has the sums of none: its weight, and zeros.
            let flag = flags.map(|f| &f[k]);
            let any = flag.is_none_or(|f| f.load(Ordering::Relaxed) != 0);
            let Sums { mut f, mut t, mut roll, mut f_damp, mut f_tang, touched } = if any {
                if let Some(f) = flag {
                    f.store(0, Ordering::Relaxed);
                }
                slot_sums::<K>(pairs, touch, k, r, m * gravity)
            } else {
                Sums::untouched(m * gravity)
            };
            // In flight (touching no sphere, off the floor, no ball sum): gravity alone, on a
            // path of its own that gives the same bits as the general one below with every
            // contact term zero (see `close_kick_free`).
            let free = !touched
                && (!K::FLOOR || position[k].z > r)
                && ctx.external.is_none_or(|ext| ext[k] == ExternalSum::default());
            if free {
                // Gravity alone: the closing kick with zero torque and zero parts, to the bit.
                if K::FLOOR {
                    // Off the floor: its contact state is cleared, as the general path does.
                    // SAFETY: as above.
                    let h =
                        unsafe { History { xi: floor_xi.at(k), offset: floor_offset.at(k), touch: floor_touch.at(k) } };
                    advance(h, None, offsets);
                }
                *fk = f;
                *tk = DVec3::ZERO;
                let (mut v_b, mut w_b) = (*vk, *wk);
                let open = crate::integrate::close_kick_free(&mut v_b, &mut w_b, f, m, ctx.dt);
                (*vk, *wk) = (v_b, w_b);
                // SAFETY: as above.
                unsafe { *open_work.at(k) = open.to_vec3() };
                // Off the floor (z > r), so not below it.
                sum.watch(k, v_b, w_b, &position[k], || false);
                continue;
            }
            if K::FLOOR {
                let b = Body { radius: r, velocity: *vk, angular_velocity: *wk };
                // SAFETY: as above.
                let (xi, off, touch) = unsafe { (floor_xi.at(k), floor_offset.at(k), floor_touch.at(k)) };
                let h = History { xi: &mut *xi, offset: off, touch };
                let mut geometry = Geometry::floor(position[k].z, &b);
                if let ((_, Phase::Bearing), Some(g)) = (advance(h, geometry.as_mut(), offsets), &geometry) {
                    let params: &PairParams = ctx.table.get(material[k], floor_mat);
                    let o = evaluate::<K>(params, g, xi, ctx.dt);
                    f += o.force;
                    f_damp += o.damping;
                    if K::TANGENTIAL {
                        f_tang += o.tangential;
                        t += r * o.n_cross_ft;
                    }
                    if K::ROLLING {
                        roll += r * o.rolling;
                    }
                    sum.deepest = sum.deepest.max(g.delta / r);
                }
            }
            if let Some(ext) = ctx.external {
                let e = &ext[k];
                f += e.force;
                t += e.torque;
                roll += e.rolling;
                f_damp += e.damping;
                f_tang += e.tangential;
            }
            let t_tang = t;
            let inertia = sphere_inertia(m, r);
            let mut t_roll = DVec3::ZERO;
            if K::ROLLING && roll > 0.0 {
                t_roll = crate::contact::rolling::torque(roll, *wk, t, inertia, ctx.dt);
                t += t_roll;
            }
            *fk = f;
            *tk = t;
            let load = Load { force: f, torque: t, mass: m, inertia };
            let parts = KickParts { damping: f_damp, tangential: f_tang, t_tang, t_roll };
            // Kicked in registers and stored once: reading the new velocity back through
            // the pointer would stall on the store (the 16 + 8 byte halves of a DVec3).
            let (mut v_b, mut w_b) = (*vk, *wk);
            let (close, open) = close_kick(&mut v_b, &mut w_b, &load, &parts, ctx.dt);
            (*vk, *wk) = (v_b, w_b);
            sum.work += close;
            sum.work += open;
            // SAFETY: as above.
            unsafe { *open_work.at(k) = open.to_vec3() };
            sum.watch(k, v_b, w_b, &position[k], || K::FLOOR && position[k].z + r < 0.0);
        }
        sum
    });
    scratch.iter().fold(PassSummary::default(), |a, b| a.combine(b))
}
