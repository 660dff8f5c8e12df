//! The serial commit phase of breakage (SPEC §6.4–6.5), run at the end of a step.
//!
//! Candidates (strike events found during the step) are taken in particle-id order. Each draws
//! u from the run's RNG when its probability S is positive and breaks if u < S. A broken
//! parent is replaced by its fragments:
//!
//! * **Placement.** Largest first, each at a uniformly random point inside the parent sphere,
//!   with a *start* contact radius `f·r` (f = [`START_FRACTION`], shrunk by 0.7 after every
//!   [`TRIES`] failed tries) such that it does not overlap a sibling, and overlaps the ball or
//!   a non-sibling by at most 1 % of its contact radius. When the parent is so crushed by its
//!   neighbours that a fragment finds no room even at 1 % of its size, the breakage is not
//!   applied: the particle stays whole (counted in `Stats::placement_skips`, reported per
//!   strike), so every invariant holds.
//! * **Growth.** The contact radius grows back to full over [`GROW_RAYLEIGH`] Rayleigh times
//!   of the fragment (about 9 contact times), while mass and inertia are full from the start,
//!   so the mass bookkeeping is exact and sibling overlaps build up slowly, not as a spike.
//! * **Motion.** Each fragment moves with the parent's rigid-body velocity at its centre,
//!   `v + ω × r`, and the parent's spin.
//! * **Ledgers.** Fines get the mass the fragments do not take (exactly `M − Σm_f`) and the
//!   momentum they do not carry (exactly `P − ΣP_f`), so particles + fines conserve both.
//! * **Injected energy** of a breakage = kinetic energy change at the commit (fragments + fines
//!   against the parent) + Hertz energy of the fragments' initial overlaps + the work the
//!   growing radii do on their contacts, `∫ F_n dR` (accumulated per fragment in `grow_work`
//!   and added to the breakage's record when the strike's cycle ends).

use super::BreakageLaw;
use crate::contact::{hertz, rayleigh_time};
use crate::error::SimError;
use crate::sim::Simulation;
use crate::state::ParticleRecord;
use glam::DVec3;

/// Start contact radius of a fragment, as a fraction of its full radius.
pub const START_FRACTION: f64 = 0.5;
/// Placement tries per start radius before the radius is shrunk.
pub const TRIES: usize = 64;
/// Growth time of a fragment's contact radius, in Rayleigh times of the fragment.
pub const GROW_RAYLEIGH: f64 = 20.0;
/// Smallest start fraction tried.
const MIN_FRACTION: f64 = 0.01;
/// Largest initial overlap with the ball or a non-sibling, as a fraction of the contact radius.
pub const MAX_START_OVERLAP: f64 = 0.01;

/// A breakage candidate: particle index, its W_m (J/kg), and its strike-event record.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    pub index: usize,
    pub id: u64,
    pub w_m: f64,
    pub event: Option<usize>,
}

struct Placed {
    pos: DVec3,
    radius: f64,
}

/// Apply the step's breakage candidates. Returns the number of particles broken.
pub fn commit(sim: &mut Simulation, law: &BreakageLaw, candidates: &mut [Candidate]) -> Result<usize, SimError> {
    candidates.sort_by_key(|c| c.id);
    let n_old = sim.state.particles.len();
    let mut keep = vec![true; n_old];
    let mut fresh: Vec<ParticleRecord> = Vec::new();
    let mut broken = 0;
    for cand in candidates.iter() {
        let k = cand.index;
        if !keep[k] {
            continue;
        }
        let p = &sim.state.particles;
        let mat = p.material[k] as usize;
        let d = 2.0 * p.radius_full[k];
        if !sim.setup.materials[mat].breakable || !law.can_break(d) {
            continue;
        }
        let s = law.probability(d, cand.w_m);
        if s <= 0.0 {
            continue;
        }
        if sim.state.rng.uniform() >= s {
            continue;
        }
        let frag = law.fragments(d, cand.w_m);
        if frag.clamped {
            sim.stats.alpha_clamps += 1;
        }
        let parent = p.get(k);
        // Non-siblings near the parent: its pair-list partners still present, and fragments
        // made earlier in this commit.
        let mut others: Vec<Placed> = Vec::new();
        for &e in &sim.pairs.entries[sim.pairs.start[k] as usize..sim.pairs.start[k + 1] as usize] {
            let slot = (e >> 1) as usize;
            let j = if e & 1 == 0 { sim.pairs.j[slot] } else { sim.pairs.i[slot] } as usize;
            if keep[j] {
                others.push(Placed { pos: p.position[j], radius: p.radius[j] });
            }
        }
        others.extend(fresh.iter().map(|f| Placed { pos: f.position, radius: f.radius }));
        let ball = sim.state.ball.filter(|b| b.active);
        let domain = sim.setup.domain;
        let overlap_ok = |pos: DVec3, r: f64, others: &[Placed]| {
            let limit = MAX_START_OVERLAP * r;
            let ball_ok = ball.is_none_or(|b| b.radius + r - domain.separation(pos, b.position).length() <= limit);
            ball_ok && others.iter().all(|o| o.radius + r - domain.separation(pos, o.pos).length() <= limit)
        };
        let mut siblings: Vec<Placed> = Vec::new();
        let big_r = parent.radius_full;
        let mut records = Vec::new();
        let mut no_room = false;
        'classes: for &(x, count) in &frag.classes {
            let r_full = 0.5 * x;
            for _ in 0..count {
                let mut f = START_FRACTION;
                let placed = loop {
                    let r = f * r_full;
                    let reach = (big_r - r).max(0.0);
                    let mut found = None;
                    for _ in 0..TRIES {
                        let u = unit_ball(&mut sim.state.rng);
                        let pos = parent.position + reach * u;
                        let free = siblings.iter().all(|s| (s.pos - pos).length() >= s.radius + r);
                        if free && overlap_ok(pos, r, &others) {
                            found = Some(pos);
                            break;
                        }
                    }
                    if let Some(pos) = found {
                        break Placed { pos, radius: r };
                    }
                    f *= 0.7;
                    if f < MIN_FRACTION {
                        no_room = true;
                        break 'classes;
                    }
                };
                let rel = placed.pos - parent.position;
                let mass = parent.mass * (x / d).powi(3);
                let mpr = &sim.setup.materials[mat];
                let t_grow = GROW_RAYLEIGH * rayleigh_time(r_full, mpr.density, mpr.youngs_modulus, mpr.poisson_ratio);
                let touches_ball = ball.is_some_and(|b| {
                    b.radius + placed.radius - domain.separation(placed.pos, b.position).length() > 0.0
                });
                records.push(ParticleRecord {
                    id: 0,
                    parent: parent.id,
                    material: parent.material,
                    radius: placed.radius,
                    radius_full: r_full,
                    mass,
                    position: domain.wrap(placed.pos),
                    velocity: parent.velocity + parent.angular_velocity.cross(rel),
                    angular_velocity: parent.angular_velocity,
                    force: mass * domain.gravity,
                    ball_touch: touches_ball as u8,
                    grow_rate: (r_full - placed.radius) / t_grow,
                    ..Default::default()
                });
                siblings.push(placed);
            }
        }
        if no_room {
            sim.stats.placement_skips += 1;
            continue;
        }
        // Ledgers: fines take exactly what the fragments do not.
        let frag_mass: f64 = records.iter().map(|r| r.mass).sum();
        let frag_momentum: DVec3 = records.iter().map(|r| r.mass * r.velocity).sum();
        let fines_mass = parent.mass - frag_mass;
        let fines_momentum = parent.mass * parent.velocity - frag_momentum;
        sim.state.fines_mass += fines_mass;
        sim.state.fines_momentum += fines_momentum;
        // Energy injected at the commit: kinetic change and initial elastic energy.
        let ke =
            |m: f64, r: f64, v: DVec3, w: DVec3| 0.5 * m * v.length_squared() + 0.2 * m * r * r * w.length_squared();
        let ke_parent = ke(parent.mass, parent.radius_full, parent.velocity, parent.angular_velocity);
        let mut ke_after: f64 = records.iter().map(|r| ke(r.mass, r.radius_full, r.velocity, r.angular_velocity)).sum();
        if fines_mass > 0.0 {
            ke_after += 0.5 * fines_momentum.length_squared() / fines_mass;
        }
        let mut elastic = 0.0;
        for rec in &records {
            let e_star = sim.setup.table.get(rec.material, rec.material).e_star;
            for o in &others {
                let delta = o.radius + rec.radius - domain.separation(rec.position, o.pos).length();
                if delta > 0.0 {
                    elastic += hertz::energy(o.radius * rec.radius / (o.radius + rec.radius), e_star, delta);
                }
            }
            if let Some(b) = ball {
                let delta = b.radius + rec.radius - domain.separation(rec.position, b.position).length();
                if delta > 0.0 {
                    let e_star = sim.setup.table.get(rec.material, b.material).e_star;
                    elastic += hertz::energy(b.radius * rec.radius / (b.radius + rec.radius), e_star, delta);
                }
            }
        }
        let count = records.len() as u32;
        for mut rec in records {
            rec.id = sim.state.next_id;
            sim.state.next_id += 1;
            fresh.push(rec);
        }
        // A parent that was itself still growing hands its growth work to its own breakage.
        let leftover = sim.state.particles.grow_work[k];
        if leftover != 0.0 {
            sim.credit_growth(parent.parent, leftover);
        }
        match cand.event {
            Some(e) => {
                let ev = &mut sim.strike_events[e];
                ev.broke = true;
                ev.fragments = count;
                ev.injected_energy = (ke_after - ke_parent) + elastic;
            }
            None => sim.stats.contact_breakages += 1,
        }
        keep[k] = false;
        broken += 1;
    }
    if broken == 0 {
        return Ok(0);
    }
    // Remove parents, append fragments, rename pair indices, rebuild at a canonical point.
    let mut new_index = vec![u32::MAX; n_old];
    let mut next = 0u32;
    for (k, &kept) in keep.iter().enumerate() {
        if kept {
            new_index[k] = next;
            next += 1;
        }
    }
    let p = &mut sim.state.particles;
    p.retain(&keep);
    p.reserve(fresh.len());
    for rec in fresh {
        p.push(rec);
    }
    sim.pairs.remap(&new_index);
    sim.state.dt = sim.setup.dt_for(&p.radius_full, &p.material);
    sim.canonicalize()?;
    check_invariants(sim)?;
    Ok(broken)
}

/// Mass of particles + fines equals the feed mass within 1e-12 relative.
fn check_invariants(sim: &Simulation) -> Result<(), SimError> {
    let total = sim.state.particles.total_mass() + sim.state.fines_mass;
    let feed = sim.state.feed_mass;
    if (total - feed).abs() > 1e-12 * feed {
        return Err(SimError(format!("mass ledger broken: particles + fines = {total:e} kg, feed = {feed:e} kg")));
    }
    Ok(())
}

/// A uniform point in the unit ball (rejection from the cube).
fn unit_ball(rng: &mut crate::state::RunRng) -> DVec3 {
    loop {
        let v = DVec3::new(2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0);
        if v.length_squared() <= 1.0 {
            return v;
        }
    }
}
