//! The serial commit phase of breakage (docs/physics.md, "Breakage"), run at the end of a step.
//!
//! Candidates (strike events found during the step) are taken in particle-id order. Each draws
//! u from the run's RNG when its probability S is positive and breaks if u < S. A broken
//! parent is replaced by its fragments:
//!
//! * **Placement.** Full size from the start, largest first, each centre drawn uniformly in
//!   the ball of radius `R − r` about the parent's centre (so the fragment lies inside the
//!   parent). A draw is admissible when the fragment overlaps the ball, the floor and every
//!   non-relative neighbour by at most [`MAX_START_OVERLAP`] of its radius; of the first
//!   [`CANDIDATES`] admissible draws the one with the smallest overlap with its siblings is
//!   kept. When no draw out of [`TRIES`] is admissible for some fragment (a parent crushed
//!   deep into its neighbours), the placement starts again with every particle overlapping
//!   the parent treated as a relative (see below; counted in `Stats::crushed_placements`).
//!   If even that fails (the floor or the ball crushing it), the breakage is not applied: the
//!   particle stays whole (`Stats::placement_skips`); both are reported per strike.
//! * **Offsets.** Fragments nearly fill the parent, so siblings overlap. Each sibling pair
//!   that starts overlapping gets its start overlap as a contact *offset*: the contact force
//!   follows `δ − offset`, and the offset only falls (to the current δ, where the force is
//!   zero) as the siblings move apart ([`crate::contact::history::sibling_overlap`]). Sibling overlaps
//!   therefore push with zero force at the start and inject no energy, while a sibling driven
//!   further in (by the ball) is resisted as by any contact. A fragment that breaks again
//!   passes this on: its own fragments may overlap the particles it touched through an offset
//!   (its *relatives*: a fragment lies inside its parent, so it overlaps a relative by no
//!   more than the parent did), and those pairs start with their overlap as offset too. Every
//!   other start overlap is limited to 1 % of the fragment's radius, and the commit checks
//!   that no fragment starts with a force-bearing overlap `δ − offset` above that.
//! * **Motion.** The fragments move as one rigid body with the parent's velocity v at their
//!   common centre of mass c and a spin ω' along the parent's ω, scaled so that their
//!   rotational energy about c equals the parent's: `v_f = v + ω' × (r_f − c)`,
//!   `ω' = ω √(I_P / J_ω)`, with J_ω the cluster's moment of inertia about the spin axis
//!   through c. (For a cluster with the parent's inertia this is exactly `v + ω × r` and
//!   the parent's spin; a random cluster has less inertia and spins a little faster.)
//! * **Ledgers.** Fines get the mass the fragments do not take (exactly `M − Σm_f`) and the
//!   momentum they do not carry (exactly `P − ΣP_f`, which is `m_fines v` up to rounding),
//!   so particles + fines conserve both.
//! * **Energy.** `injected_energy` of a breakage = kinetic energy after the commit
//!   (fragments + fines) − the parent's + the Hertz energy of the fragments' force-bearing
//!   start overlaps with the ball, the floor and non-relatives (offset overlaps carry none). By
//!   construction the kinetic part is zero up to rounding and the elastic part is bounded by
//!   the 1 % start-overlap limit; `tests/breakage_energy.rs` checks it independently by
//!   following fragments until they separate. `released_energy` is the elastic energy the
//!   parent's own contacts held, which the breakage drops (a crushed particle's load is
//!   relieved when it breaks); it is reported apart because it is removed, not added.

use super::BreakageLaw;
use crate::contact::geometry::bearing_overlap;
use crate::contact::{MaterialProps, PairTable};
use crate::domain::Domain;
use crate::error::SimError;
use crate::forces::ExternalSum;
use crate::neighbor::PairList;
use crate::state::Channel;
use crate::state::{ParticleRecord, State};
use glam::DVec3;

/// Placement draws per fragment before the breakage is given up as having no room.
pub const TRIES: usize = 4096;
/// Admissible draws compared per fragment (the least sibling overlap wins).
pub const CANDIDATES: usize = 16;
/// Largest start overlap with the ball, the floor or a non-sibling, as a fraction of the
/// fragment's radius.
pub const MAX_START_OVERLAP: f64 = 0.01;

/// What a commit reads and changes: the state (its contacts renamed at the end), the pair list
/// (its per-sphere index and last results; invalidated at the end), the ball's last contact sums (for
/// the stale-kick booking) and the scene's constants.
pub struct Ctx<'a> {
    /// The restartable state: particles, RNG, ledgers, events, stats.
    pub state: &'a mut State,
    /// The pair list of the current particle order.
    pub pairs: &'a mut PairList,
    /// The ball's contact sums of the last step, per particle (empty without a ball in play).
    pub external: &'a [ExternalSum],
    /// The scene's constants.
    pub setup: Env<'a>,
}

/// The scene's constants a commit needs.
#[derive(Clone, Copy)]
pub struct Env<'a> {
    /// The box and floor.
    pub domain: Domain,
    /// Contact coefficients by material pair.
    pub table: &'a PairTable,
    /// Materials by index (which are breakable).
    pub materials: &'a [MaterialProps],
}

/// What [`apply`] leaves for [`finish`], after the caller has renewed dt and reordered.
#[derive(Debug, Clone, Default)]
pub struct Applied {
    /// Particles broken (or crushed to fines).
    pub broken: usize,
    /// First id given to a fragment of this commit.
    pub first_fresh: u64,
    /// Momentum of particles and fines before the commit.
    pub momentum_before: DVec3,
    /// Id pairs of broken parents and the neighbours they touched through an offset.
    pub offset_pairs: Vec<(u64, u64)>,
    /// The stale elastic kicks' work as (a, b) of `W = h a + h² b` (see `stale_kick_work`).
    pub stale: (f64, f64),
}

/// Elastic energy (normal, tangential) of particle k's contacts with the particles still
/// kept in this commit (a contact with one removed before was booked with it); see
/// [`crate::energy::contact_energy_parts_except`].
fn contact_energy_parts(sim: &Ctx, k: usize, keep: &[bool]) -> (f64, f64) {
    let e = &sim.setup;
    crate::energy::contact_energy_parts_except(sim.state, sim.pairs, e.table, &e.domain, k, &|j| !keep[j])
}

/// Where a breakage candidate came from, which decides how it is drawn and booked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Origin {
    /// A strike event (a ball contact opening), with its index in the cycle's event list:
    /// breaks if a draw u < S.
    Strike(usize),
    /// A particle–particle contact opening: breaks if a draw u < S; counted in
    /// `Stats::contact_breakages`.
    Contact,
    /// Decided before (doomed at its strike event, `Some`), or forced by a caller (`None`,
    /// booked as a contact breakage): breaks without a draw.
    Doomed(Option<usize>),
    /// Crushed (docs/physics.md, "Breakage"): breaks with S = 1, or becomes fines if it is of
    /// the smallest class. With the strike event it was also a candidate of this step
    /// (`Some`) it is booked as struck; otherwise as crushed, and its contacts' energy goes to
    /// the crush energy, not the fracture sink.
    Crushed(Option<usize>),
}

/// A breakage candidate: particle index and id, its W_m (J/kg), and where it came from.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    /// Particle index.
    pub index: usize,
    /// Particle id.
    pub id: u64,
    /// W_m (J/kg): the draw's energy, which also sizes the fragments.
    pub w_m: f64,
    /// Its origin.
    pub origin: Origin,
}

impl Candidate {
    /// Its strike event in the cycle's list, if it has one.
    pub fn event(&self) -> Option<usize> {
        match self.origin {
            Origin::Strike(e) => Some(e),
            Origin::Contact => None,
            Origin::Doomed(e) | Origin::Crushed(e) => e,
        }
    }

    /// Breaks without a draw (doomed or crushed).
    pub fn decided(&self) -> bool {
        matches!(self.origin, Origin::Doomed(_) | Origin::Crushed(_))
    }

    /// Crushed, whatever its event.
    pub fn crushed(&self) -> bool {
        matches!(self.origin, Origin::Crushed(_))
    }

    /// Crushed with no strike event: booked in the crushed channel and the crush energy.
    fn crushed_only(&self) -> bool {
        self.origin == Origin::Crushed(None)
    }
}

struct Placed {
    pos: DVec3,
    radius: f64,
    material: u32,
    /// A relative: a neighbour the parent touched through a sibling offset (see the module
    /// docs); overlapping it is allowed, and the overlap becomes the new pair's offset.
    relative: bool,
    /// Id that names it in offset pairs: its own, or its parent's for a fragment of this commit.
    key: u64,
}

/// Place the fragments `classes` ((diameter, count), largest first) inside the parent sphere
/// (centre `centre`, radius `big_r`): each centre is drawn uniformly in the ball of radius
/// `R − r`; of the first [`CANDIDATES`] draws that `admissible(pos, r)` accepts, the one with
/// the least overlap with the siblings placed so far (as a fraction of the smaller radius) is
/// kept. `None` when some fragment finds no admissible draw in [`TRIES`], unless `drop`: then
/// that fragment is left out (its mass goes to the fines).
fn place(
    classes: &[(f64, u32)],
    centre: DVec3,
    big_r: f64,
    rng: &mut crate::state::RunRng,
    drop: bool,
    admissible: impl Fn(DVec3, f64) -> bool,
) -> Option<Vec<Placed>> {
    let mut siblings: Vec<Placed> = Vec::new();
    for &(x, count) in classes {
        let r = 0.5 * x;
        let reach = (big_r - r).max(0.0);
        for _ in 0..count {
            let mut best: Option<(f64, DVec3)> = None;
            let mut found = 0;
            for _ in 0..TRIES {
                let pos = centre + reach * unit_ball(rng);
                if !admissible(pos, r) {
                    continue;
                }
                let worst = siblings
                    .iter()
                    .map(|s| (s.radius + r - (s.pos - pos).length()) / s.radius.min(r))
                    .fold(f64::NEG_INFINITY, f64::max);
                if best.is_none_or(|(w, _)| worst < w) {
                    best = Some((worst, pos));
                }
                found += 1;
                if found == CANDIDATES {
                    break;
                }
            }
            match best {
                Some((_, pos)) => siblings.push(Placed { pos, radius: r, material: 0, relative: false, key: 0 }),
                // With `drop`, a fragment with no admissible place joins the fines.
                None if drop => {}
                None => return None,
            }
        }
    }
    Some(siblings)
}

/// The work (J) that the elastic forces of particle k's contacts will still do in the next
/// opening half-kick of its neighbours and the ball once k is gone: velocity Verlet kicks with
/// the stored forces, which still hold k's contacts. A neighbour j kicks from v_j to
/// v_j + h F_j/m_j (h the next half step), so the elastic force f of its contact with k does
/// `h f·v_j + h² f·F_j/(2 m_j)`; returned as the two sums (a, b) of `W = h a + h² b`. The damping and tangential parts are already booked as
/// dissipation (see the particle pass); this elastic part is energy the commit injects.
/// Neighbours removed in the same commit (not `keep`) do not kick again.
fn stale_kick_work(sim: &Ctx, k: usize, keep: &[bool]) -> (f64, f64) {
    let (p, pairs, c) = (&sim.state.particles, &*sim.pairs, &sim.state.contacts);
    let mut w = (0.0, 0.0);
    for (slot, k_is_i) in pairs.each_slot_of(k) {
        let o = &pairs.out[slot];
        // When k is side i, the force on its partner j is −o.force.
        let (j, sign) = if k_is_i { (c.j[slot] as usize, -1.0) } else { (c.i[slot] as usize, 1.0) };
        if !keep[j] || c.touch[slot] == 0 {
            continue;
        }
        let f_el = sign * (o.force - o.damping - o.tangential);
        w.0 += f_el.dot(p.velocity[j]);
        w.1 += f_el.dot(p.force[j]) / (2.0 * p.mass[j]);
    }
    if let Some(b) = sim.state.ball.filter(|b| b.active && p.ball_touch[k] != 0) {
        if let Some(x) = sim.external.get(k) {
            let f_el = -(x.force - x.damping - x.tangential);
            w.0 += f_el.dot(b.velocity);
            w.1 += f_el.dot(b.force) / (2.0 * b.mass);
        }
    }
    w
}

/// Take back the booked opening-kick work of a particle removed before its opening kick.
fn unbook(l: &mut crate::state::Ledger, open_work: DVec3) {
    l.work_damping -= open_work.x;
    l.work_tangential -= open_work.y;
    l.work_rolling -= open_work.z;
}

/// Book particle k as destroyed into the fines (a crushed sphere of the smallest class, or one
/// lost below the floor): its mass and momentum join the fines, its kinetic and potential
/// energy the ledger's fines, its contacts' elastic energy `contact` (normal, tangential) the
/// crush energy, and its booked opening kick is taken back. The caller removes it.
pub fn book_to_fines(state: &mut State, k: usize, contact: (f64, f64), gravity: DVec3) {
    let p = &state.particles;
    let (m, v) = (p.mass[k], p.velocity[k]);
    let (n, t) = contact;
    let l = &mut state.ledger;
    l.fines += 0.5 * m * v.length_squared() + 0.5 * p.inertia(k) * p.angular_velocity[k].length_squared()
        - m * gravity.dot(p.position[k]);
    l.crush += n + t;
    l.spring_released += t;
    unbook(l, p.open_work[k]);
    state.fines_mass += m;
    state.fines_momentum += m * v;
}

/// Is the unordered id pair (a, b) in the sorted list?
/// Book a breakage in the loss channels: the parent leaves its class (struck, or crushed when
/// no strike event decided it), every fragment the breakage function asked for is gained by
/// its class, and those that found no place (`siblings` holds the placed ones) leave it again
/// to the fines.
fn book_classes(
    losses: &mut crate::state::Losses,
    law: &BreakageLaw,
    parent: &ParticleRecord,
    cand: &Candidate,
    asked: &[(f64, u32)],
    siblings: &[Placed],
) {
    let channel = if cand.crushed_only() { Channel::Crushed } else { Channel::Struck };
    losses.book(law.class_of(2.0 * parent.radius), channel, parent.mass);
    let d = 2.0 * parent.radius;
    for &(x, count) in asked {
        let class = law.class_of(x);
        let mass = parent.mass * (x / d).powi(3);
        let placed = siblings.iter().filter(|s| (2.0 * s.radius - x).abs() <= 1e-12 * x).count() as u32;
        for n in 0..count {
            losses.book(class, Channel::Gained, mass);
            if n >= placed {
                losses.book(class, Channel::ToFines, mass);
            }
        }
    }
}

fn has_pair(list: &[(u64, u64)], a: u64, b: u64) -> bool {
    list.binary_search(&(a.min(b), a.max(b))).is_ok()
}

/// What the commit has done so far, candidate by candidate.
struct Books {
    /// Particles still present (not removed by this commit).
    keep: Vec<bool>,
    /// Fragments made so far, in order, with their ids.
    fresh: Vec<ParticleRecord>,
    /// Id pairs of broken parents and the neighbours they touched through an offset (sorted).
    offset_pairs: Vec<(u64, u64)>,
    /// Particles broken (or crushed to fines).
    broken: usize,
    /// The stale elastic kicks' work as (a, b) of `W = h a + h² b`.
    stale: (f64, f64),
}

/// Stage 1, decide: what becomes of one candidate.
enum Decision {
    /// It stays whole (not breakable, too small, the draw said no, or removed already).
    Stays,
    /// A crushed sphere of the smallest class: it becomes fines.
    ToFines,
    /// It breaks into these fragments.
    Breaks(super::Fragments),
}

/// Decide one candidate: the draw u < S (one RNG draw) for a strike or contact event, none
/// for a doomed or crushed one.
fn decide(sim: &mut Ctx, law: &BreakageLaw, cand: &Candidate, keep: &[bool]) -> Decision {
    let k = cand.index;
    let p = &sim.state.particles;
    let d = 2.0 * p.radius[k];
    if !keep[k] || !sim.setup.materials[p.material[k] as usize].breakable {
        return Decision::Stays;
    }
    if cand.crushed() && !law.can_break(d) {
        return Decision::ToFines;
    }
    if !law.can_break(d) {
        return Decision::Stays;
    }
    let u = sim.state.particles.strength[cand.index];
    if !cand.decided() && !draws_break(law, &mut sim.state.rng, d, u, cand.w_m) {
        return Decision::Stays;
    }
    Decision::Breaks(law.fragments(d, cand.w_m))
}

/// The breakage decision for a sphere of diameter `d` and strength quantile `u` struck with
/// `w_m` (J/kg). By default a draw: one uniform from the run's stream when S > 0, and it
/// breaks if that is below S. With `breakage.strength = "sphere"` no draw: it breaks when
/// S ≥ u, its own quantile drawn at birth ([`draw_strengths`]). Every decision of the engine is
/// this one: the commit's and the doom of strike events at peak compression
/// ([`crate::sim::Simulation`]'s `doom`).
pub fn draws_break(law: &BreakageLaw, rng: &mut crate::state::RunRng, d: f64, u: f64, w_m: f64) -> bool {
    let s = law.probability(d, w_m);
    if law.per_sphere {
        s > 0.0 && s >= u
    } else {
        s > 0.0 && rng.uniform() < s
    }
}

/// Strength quantiles for spheres born now, one uniform each from the run's stream in the
/// order given, when the law reads S per sphere (otherwise nothing is drawn, and the stream
/// is what it always was).
pub fn draw_strengths<'a>(
    law: Option<&BreakageLaw>,
    rng: &mut crate::state::RunRng,
    u: impl Iterator<Item = &'a mut f64>,
) {
    if law.is_some_and(|l| l.per_sphere) {
        for u in u {
            *u = rng.uniform();
        }
    }
}

/// Apply the step's breakage candidates, in particle-id order, stage by stage: decide, place
/// the fragments, set them in motion, account for mass, momentum, energy and events; then
/// apply the topology once (remove the parents, append the fragments, rename the pair list's
/// indices). The caller then renews dt ([`rebook_dt`]), brings the particles to a canonical
/// point and calls [`finish`]; with nothing broken (`broken == 0`) nothing has changed and
/// none of that is needed.
pub fn apply(sim: &mut Ctx, law: &BreakageLaw, candidates: &mut [Candidate]) -> Result<Applied, SimError> {
    candidates.sort_by_key(|c| c.id);
    let first_fresh = sim.state.next_id;
    let momentum_before = sim.state.particles.momentum() + sim.state.fines_momentum;
    let n_old = sim.state.particles.len();
    let mut books =
        Books { keep: vec![true; n_old], fresh: Vec::new(), offset_pairs: Vec::new(), broken: 0, stale: (0.0, 0.0) };
    for cand in candidates.iter() {
        match decide(sim, law, cand, &books.keep) {
            Decision::Stays => {}
            Decision::ToFines => crush_to_fines(sim, law, cand.index, &mut books),
            Decision::Breaks(frag) => {
                if frag.clamped {
                    sim.state.stats.alpha_clamps += 1;
                }
                let hood = neighbourhood(sim, cand.index, &books);
                let Some(placed) = place_with_fallbacks(sim, cand.index, &frag.classes, hood) else {
                    sim.state.stats.placement_skips += 1;
                    continue;
                };
                let mut cluster = fragment(sim, cand.index, &placed);
                // Fragments are born here: their strengths, in placement order.
                draw_strengths(Some(law), &mut sim.state.rng, cluster.records.iter_mut().map(|r| &mut r.strength));
                account(sim, law, cand, &frag.classes, placed, cluster, &mut books);
            }
        }
    }
    if books.broken == 0 {
        return Ok(Applied::default());
    }
    replace_particles(sim.state, sim.pairs, &books.keep, books.fresh);
    Ok(Applied {
        broken: books.broken,
        first_fresh,
        momentum_before,
        offset_pairs: books.offset_pairs,
        stale: books.stale,
    })
}

/// Stage 5, the topology: remove the particles `keep` leaves out, append `fresh`, and rename
/// the contacts' indices (their histories follow; the pair list is rebuilt next). Shared by the
/// breakage commit and the guards' removal of lost spheres.
pub fn replace_particles(state: &mut State, pairs: &mut PairList, keep: &[bool], fresh: Vec<ParticleRecord>) {
    let mut new_index = vec![u32::MAX; keep.len()];
    let mut next = 0u32;
    for (k, &kept) in keep.iter().enumerate() {
        if kept {
            new_index[k] = next;
            next += 1;
        }
    }
    let p = &mut state.particles;
    p.retain(keep);
    p.reserve(fresh.len());
    for rec in fresh {
        p.push(rec);
    }
    // A few spheres of thousands changed: the list is renamed, and only the fragments' pairs
    // are searched at the next rebuild.
    pairs.follow(&mut state.contacts, &new_index, p.len());
}

/// A crushed sphere of the smallest class becomes fines: booked in the crushed channel, its
/// contacts' energy to the crush energy, its stale kicks noted.
fn crush_to_fines(sim: &mut Ctx, law: &BreakageLaw, k: usize, books: &mut Books) {
    let (a, b) = stale_kick_work(sim, k, &books.keep);
    books.stale.0 += a;
    books.stale.1 += b;
    let (n, t) = contact_energy_parts(sim, k, &books.keep);
    let (d, m) = (2.0 * sim.state.particles.radius[k], sim.state.particles.mass[k]);
    sim.state.losses.book(law.class_of(d), Channel::Crushed, m);
    book_to_fines(sim.state, k, (n, t), sim.setup.domain.gravity);
    sim.state.stats.crushed += 1;
    sim.state.stats.crush_energy += n + t;
    books.keep[k] = false;
    books.broken += 1;
}

/// What the fragments of one parent must fit among: its non-sibling neighbours (pair-list
/// partners still present and fragments made earlier in this commit), and the id pairs of
/// the relatives among them.
struct Neighbourhood {
    others: Vec<Placed>,
    relatives: Vec<(u64, u64)>,
}

fn neighbourhood(sim: &Ctx, k: usize, books: &Books) -> Neighbourhood {
    let (p, pairs, c) = (&sim.state.particles, &*sim.pairs, &sim.state.contacts);
    let mut others: Vec<Placed> = Vec::new();
    let mut relatives: Vec<(u64, u64)> = Vec::new();
    for (slot, k_is_i) in pairs.each_slot_of(k) {
        let j = if k_is_i { c.j[slot] } else { c.i[slot] } as usize;
        let relative = c.offset[slot] > 0.0;
        if relative {
            relatives.push((p.id[k].min(p.id[j]), p.id[k].max(p.id[j])));
        }
        if books.keep[j] {
            others.push(Placed {
                pos: p.position[j],
                radius: p.radius[j],
                material: p.material[j],
                relative,
                key: p.id[j],
            });
        }
    }
    let parent_id = p.id[k];
    others.extend(books.fresh.iter().map(|f| Placed {
        pos: f.position,
        radius: f.radius,
        material: f.material,
        relative: has_pair(&books.offset_pairs, f.parent, parent_id),
        key: f.parent,
    }));
    Neighbourhood { others, relatives }
}

/// The placement strategies, tried in turn until one places the fragments (see the module
/// docs, "Placement").
#[derive(Clone, Copy, PartialEq)]
enum Strategy {
    /// Non-relatives overlapped by at most [`MAX_START_OVERLAP`].
    AsIs,
    /// A parent crushed into its neighbours: every particle overlapping it becomes a relative
    /// (`Stats::crushed_placements`).
    NeighboursRelative,
    /// A parent pressed into the ball or the floor (at peak compression): they become
    /// relatives too, so the fragments' overlaps with them start as offsets. Every draw is
    /// then admissible (a fragment lies inside its parent, so it overlaps only what the parent
    /// overlaps, and no deeper) (`Stats::offset_placements`).
    WallsRelative,
    /// Fewer fragments: those with no place outside the ball and above the floor within the
    /// parent join the fines (a parent engulfed at peak compression;
    /// `Stats::fines_placements`).
    Fewer,
}

const STRATEGIES: [Strategy; 4] =
    [Strategy::AsIs, Strategy::NeighboursRelative, Strategy::WallsRelative, Strategy::Fewer];

/// Stage 2's result: the placed fragments, the neighbourhood they were placed in, and whether
/// the ball and the floor are relatives.
struct Placement {
    siblings: Vec<Placed>,
    hood: Neighbourhood,
    ball_rel: bool,
    floor_rel: bool,
}

/// Stage 2, place: the strategies in turn (see [`Strategy`]); `None` when none places them.
fn place_with_fallbacks(sim: &mut Ctx, k: usize, classes: &[(f64, u32)], hood: Neighbourhood) -> Option<Placement> {
    let mut hood = hood;
    let parent = sim.state.particles.get(k);
    let ball = sim.state.ball.filter(|b| b.active);
    let domain = sim.setup.domain;
    // The ball and the floor are relatives of a parent that touches them through an
    // offset (it was itself born overlapping them); see the module docs.
    let (mut ball_rel, mut floor_rel) = (parent.ball_offset > 0.0, parent.floor_offset > 0.0);
    // With the ball or floor as relatives, a fragment may overlap them (the overlap starts as
    // an offset) but not be born engulfed: its centre stays outside the ball and above the floor.
    let admissible = |pos: DVec3, r: f64, others: &[Placed], ball_rel: bool, floor_rel: bool| {
        let limit = MAX_START_OVERLAP * r;
        let floor_ok = domain.floor.is_none() || if floor_rel { pos.z >= 0.0 } else { r - pos.z <= limit };
        let ball_ok = ball.is_none_or(|b| {
            let gap = domain.separation(pos, b.position).length() - b.radius;
            if ball_rel {
                gap >= 0.0
            } else {
                r - gap <= limit
            }
        });
        floor_ok
            && ball_ok
            && others.iter().all(|o| o.relative || o.radius + r - domain.separation(pos, o.pos).length() <= limit)
    };
    let big_r = parent.radius;
    let stats = &mut sim.state.stats;
    for strategy in STRATEGIES {
        match strategy {
            Strategy::AsIs | Strategy::Fewer => {}
            Strategy::NeighboursRelative => {
                for o in hood.others.iter_mut().filter(|o| !o.relative) {
                    if o.radius + big_r - domain.separation(parent.position, o.pos).length() > 0.0 {
                        o.relative = true;
                        hood.relatives.push((parent.id.min(o.key), parent.id.max(o.key)));
                    }
                }
            }
            Strategy::WallsRelative => {
                ball_rel |= ball.is_some();
                floor_rel |= domain.floor.is_some();
            }
        }
        let drop = strategy == Strategy::Fewer;
        let others = &hood.others;
        let placed = place(classes, parent.position, big_r, &mut sim.state.rng, drop, |pos, r| {
            admissible(pos, r, others, ball_rel, floor_rel)
        });
        match strategy {
            Strategy::AsIs => {}
            Strategy::NeighboursRelative => stats.crushed_placements += placed.is_some() as u64,
            Strategy::WallsRelative => stats.offset_placements += placed.is_some() as u64,
            Strategy::Fewer => stats.fines_placements += 1,
        }
        if let Some(siblings) = placed {
            return Some(Placement { siblings, hood, ball_rel, floor_rel });
        }
    }
    None
}

/// Stage 3's result: the fragments as particle records (ids not yet given), moving as one
/// rigid body with the parent.
struct Cluster {
    records: Vec<ParticleRecord>,
    /// Their total mass (kg).
    mass: f64,
}

/// Stage 3, fragment: the placed fragments as records moving rigidly with the parent's velocity
/// at their centre of mass c and a spin ω' along its ω with the parent's rotational energy
/// (see the module docs, "Motion").
fn fragment(sim: &Ctx, k: usize, placed: &Placement) -> Cluster {
    let parent = sim.state.particles.get(k);
    let (d, big_r) = (2.0 * parent.radius, parent.radius);
    let ball = sim.state.ball.filter(|b| b.active);
    let domain = sim.setup.domain;
    let siblings = &placed.siblings;
    let mass_of = |r: f64| parent.mass * (2.0 * r / d).powi(3);
    let frag_mass: f64 = siblings.iter().map(|s| mass_of(s.radius)).sum();
    let c = siblings.iter().map(|s| mass_of(s.radius) * (s.pos - parent.position)).sum::<DVec3>() / frag_mass;
    let w = parent.angular_velocity;
    let spin = if w == DVec3::ZERO {
        DVec3::ZERO
    } else {
        let axis = w.normalize();
        let j_axis: f64 = siblings
            .iter()
            .map(|s| {
                let m = mass_of(s.radius);
                let arm = s.pos - parent.position - c;
                m * (arm.length_squared() - arm.dot(axis).powi(2)) + 0.4 * m * s.radius * s.radius
            })
            .sum();
        w * (0.4 * parent.mass * big_r * big_r / j_axis).sqrt()
    };
    let (ball_rel, floor_rel) = (placed.ball_rel, placed.floor_rel);
    let records = siblings
        .iter()
        .map(|s| {
            let mass = mass_of(s.radius);
            let on_ball = ball_overlap(ball, &domain, s);
            ParticleRecord {
                id: 0,
                parent: parent.id,
                material: parent.material,
                radius: s.radius,
                mass,
                position: domain.wrap(s.pos),
                velocity: parent.velocity + spin.cross(s.pos - parent.position - c),
                angular_velocity: spin,
                force: mass * domain.gravity,
                ball_touch: (on_ball > 0.0) as u8,
                ball_offset: if ball_rel { on_ball.max(0.0) } else { 0.0 },
                floor_touch: (domain.floor.is_some() && s.pos.z < s.radius) as u8,
                floor_offset: if floor_rel && domain.floor.is_some() { (s.radius - s.pos.z).max(0.0) } else { 0.0 },
                ..Default::default()
            }
        })
        .collect();
    Cluster { records, mass: frag_mass }
}

/// A placed fragment's geometric overlap with the ball in play (m; 0 without one).
fn ball_overlap(ball: Option<crate::state::Ball>, domain: &Domain, s: &Placed) -> f64 {
    ball.map_or(0.0, |b| b.radius + s.radius - domain.separation(s.pos, b.position).length())
}

/// Kinetic energy of a sphere, translation + rotation (J).
fn sphere_ke(m: f64, r: f64, v: DVec3, w: DVec3) -> f64 {
    0.5 * m * v.length_squared() + 0.2 * m * r * r * w.length_squared()
}

/// The elastic energy (J) of the fragments' force-bearing start overlaps with non-relatives,
/// the ball and the floor (offset overlaps, with relatives, bear no force and hold none).
fn start_elastic(sim: &Ctx, placed: &Placement, records: &[ParticleRecord]) -> f64 {
    let ball = sim.state.ball.filter(|b| b.active);
    let (domain, table) = (sim.setup.domain, sim.setup.table);
    let normal = |a: u32, b: u32, r_eff: f64, delta: f64| {
        crate::contact::spring_parts(table.get(a, b), r_eff, delta, DVec3::ZERO).0
    };
    let mut elastic = 0.0;
    for (rec, s) in records.iter().zip(&placed.siblings) {
        for o in placed.hood.others.iter().filter(|o| !o.relative) {
            let delta = o.radius + rec.radius - domain.separation(s.pos, o.pos).length();
            elastic += normal(rec.material, o.material, o.radius * rec.radius / (o.radius + rec.radius), delta);
        }
        if let Some(b) = ball.filter(|_| !placed.ball_rel) {
            let delta = ball_overlap(ball, &domain, s);
            elastic += normal(rec.material, b.material, b.radius * rec.radius / (b.radius + rec.radius), delta);
        }
        if let Some(fm) = domain.floor.filter(|_| !placed.floor_rel) {
            elastic += normal(rec.material, fm, rec.radius, rec.radius - s.pos.z);
        }
    }
    elastic
}

/// Stage 4, account: mass and momentum to the fines, the energy ledger (injected, fines,
/// released, sink or crush), the loss channels, the strike event and its sieve counts; the
/// fragments get their ids and join `books.fresh`.
fn account(
    sim: &mut Ctx,
    law: &BreakageLaw,
    cand: &Candidate,
    asked: &[(f64, u32)],
    placed: Placement,
    cluster: Cluster,
    books: &mut Books,
) {
    let k = cand.index;
    let parent = sim.state.particles.get(k);
    let domain = sim.setup.domain;
    books.offset_pairs.extend(placed.hood.relatives.iter().copied());
    books.offset_pairs.sort_unstable();
    book_classes(&mut sim.state.losses, law, &parent, cand, asked, &placed.siblings);
    let (parent_normal, parent_spring) = contact_energy_parts(sim, k, &books.keep);
    let parent_elastic = parent_normal + parent_spring;
    let records = cluster.records;
    // Ledgers: fines take exactly what the fragments do not.
    let frag_momentum: DVec3 = records.iter().map(|r| r.mass * r.velocity).sum();
    let fines_mass = parent.mass - cluster.mass;
    let fines_momentum = parent.mass * parent.velocity - frag_momentum;
    sim.state.fines_mass += fines_mass;
    sim.state.fines_momentum += fines_momentum;
    // Energy injected at the commit: kinetic change and initial elastic energy.
    let ke_parent = sphere_ke(parent.mass, parent.radius, parent.velocity, parent.angular_velocity);
    let mut ke_after: f64 = records.iter().map(|r| sphere_ke(r.mass, r.radius, r.velocity, r.angular_velocity)).sum();
    // The fines' kinetic energy: their momentum's, and, when no fragment found a place (the
    // whole parent to fines), the parent's spin energy too, which no fragment carries on
    // (placed fragments keep it by their cluster's spin). Booked with the fines, it is not
    // energy the commit removes.
    let w2 = parent.angular_velocity.length_squared();
    let fines_spin = if records.is_empty() { 0.2 * parent.mass * parent.radius * parent.radius * w2 } else { 0.0 };
    let fines_ke = if fines_mass > 0.0 { 0.5 * fines_momentum.length_squared() / fines_mass + fines_spin } else { 0.0 };
    ke_after += fines_ke;
    let elastic = start_elastic(sim, &placed, &records);
    let frag_moment: DVec3 = records.iter().zip(&placed.siblings).map(|(r, s)| r.mass * s.pos).sum();
    let count = records.len() as u32;
    for mut rec in records {
        rec.id = sim.state.next_id;
        sim.state.next_id += 1;
        books.fresh.push(rec);
    }
    // The energy ledger: what the commit added, what left with the parent's contacts, the
    // fines' kinetic and potential energy (their mass sits where it balances the fragments'
    // centre of mass against the parent's), and the parent's booked opening kick.
    let injected = (ke_after - ke_parent) + elastic;
    let (a, b) = stale_kick_work(sim, k, &books.keep);
    books.stale.0 += a;
    books.stale.1 += b;
    let fines_pe = -domain.gravity.dot(parent.mass * parent.position - frag_moment);
    let l = &mut sim.state.ledger;
    l.injected += injected;
    l.fines += fines_ke + fines_pe;
    l.spring_released += parent_spring;
    unbook(l, parent.open_work);
    if cand.crushed_only() {
        l.crush += parent_elastic;
        sim.state.stats.crushed += 1;
        sim.state.stats.crush_energy += parent_elastic;
    } else {
        l.sink += parent_elastic;
    }
    match cand.event() {
        Some(e) => {
            let ev = &mut sim.state.events[e];
            ev.broke = true;
            ev.fragments = count;
            ev.injected_energy = injected;
            ev.released_energy = parent_elastic;
            // Count the placed fragments per sieve (a fragment has a sieve's diameter).
            for s in &placed.siblings {
                let size = 2.0 * s.radius / law.feed_diameter;
                if let Some(k) = law.sieves.iter().position(|&x| (x - size).abs() <= 1e-9 * x) {
                    ev.fragments_by_sieve[k] += 1;
                }
            }
        }
        None if cand.crushed() => {}
        None => sim.state.stats.contact_breakages += 1,
    }
    books.keep[k] = false;
    books.broken += 1;
}

/// The ledger after a commit changed dt from `old_dt` to `state.dt`: the neighbours' stale
/// elastic kicks (see `stale_kick_work`) happen with the new half step h, `W = h a + h² b`,
/// and the booked opening kicks are rescaled to it.
pub fn rebook_dt(state: &mut State, old_dt: f64, applied: &Applied) {
    let h = 0.5 * state.dt;
    state.ledger.injected += h * applied.stale.0 + h * h * applied.stale.1;
    if state.dt != old_dt {
        // The booked opening kicks happen with the new step too: rescale them (the kick's
        // work is h F·v̄ with v̄ = v + (h/2) F/m; the h² part is not rescaled exactly, an
        // O(h²) error once per change of dt).
        let ratio = state.dt / old_dt;
        let mut extra = DVec3::ZERO;
        for w in state.particles.open_work.iter_mut() {
            extra += (ratio - 1.0) * *w;
            *w *= ratio;
        }
        if let Some(b) = state.ball.as_mut().filter(|b| b.active) {
            extra += (ratio - 1.0) * b.open_work;
            b.open_work *= ratio;
        }
        let l = &mut state.ledger;
        l.work_damping += extra.x;
        l.work_tangential += extra.y;
        l.work_rolling += extra.z;
    }
}

/// After the canonical reorder: give related pairs their start overlaps as offsets and check
/// the commit's invariants. Returns the number of particles broken.
pub fn finish(sim: &mut Ctx, applied: &Applied) -> Result<usize, SimError> {
    set_offsets(sim, applied.first_fresh, &applied.offset_pairs);
    check_invariants(sim, applied.first_fresh, applied.momentum_before)?;
    Ok(applied.broken)
}

/// Is the pair (a, b) related through this commit: two fragments of one parent (siblings), or
/// a fragment and a particle (or a fragment of a particle) that its parent touched through an
/// offset? Particles are named by id; a fragment of this commit by its parent's id.
fn related(p: &crate::state::Particles, a: usize, b: usize, first_fresh: u64, offset_pairs: &[(u64, u64)]) -> bool {
    let (fa, fb) = (p.id[a] >= first_fresh, p.id[b] >= first_fresh);
    if !(fa || fb) {
        return false;
    }
    if fa && fb && p.parent[a] == p.parent[b] {
        return true;
    }
    let key = |k: usize, fresh: bool| if fresh { p.parent[k] } else { p.id[k] };
    has_pair(offset_pairs, key(a, fa), key(b, fb))
}

/// Give every overlapping related pair of this commit (see [`related`]) its start overlap as
/// offset, and open its contact history.
fn set_offsets(sim: &mut Ctx, first_fresh: u64, offset_pairs: &[(u64, u64)]) {
    let (p, c) = (&sim.state.particles, &mut sim.state.contacts);
    for s in 0..c.len() {
        let (a, b) = (c.i[s] as usize, c.j[s] as usize);
        if related(p, a, b, first_fresh, offset_pairs) {
            let delta = p.radius[a] + p.radius[b] - sim.setup.domain.separation(p.position[a], p.position[b]).length();
            if delta > 0.0 {
                c.offset[s] = delta;
                c.touch[s] = 1;
                c.xi[s] = DVec3::ZERO;
            }
        }
    }
}

/// The commit's invariants: particles + fines hold the feed mass within 1e-12 relative and the
/// momentum they held before to rounding; no fresh fragment starts with a force-bearing overlap
/// (δ − offset) above [`MAX_START_OVERLAP`] of its radius with a particle, the ball or the floor.
fn check_invariants(sim: &Ctx, first_fresh: u64, momentum_before: DVec3) -> Result<(), SimError> {
    let p = &sim.state.particles;
    let total = p.total_mass() + sim.state.fines_mass;
    let feed = sim.state.feed_mass;
    if (total - feed).abs() > 1e-12 * feed {
        return Err(SimError(format!("mass ledger broken: particles + fines = {total:e} kg, feed = {feed:e} kg")));
    }
    let momentum = p.momentum() + sim.state.fines_momentum;
    let scale: f64 =
        p.mass.iter().zip(&p.velocity).map(|(m, v)| m * v.length()).sum::<f64>() + sim.state.fines_momentum.length();
    if (momentum - momentum_before).length() > 1e-12 * scale.max(f64::MIN_POSITIVE) {
        return Err(SimError(format!("momentum ledger broken: {momentum} kg·m/s after, {momentum_before} before")));
    }
    let fresh = |k: usize| p.id[k] >= first_fresh;
    let too_deep = |k: usize, delta: f64| delta > MAX_START_OVERLAP * p.radius[k] * (1.0 + 1e-9);
    let c = &sim.state.contacts;
    for s in 0..c.len() {
        let (a, b) = (c.i[s] as usize, c.j[s] as usize);
        if fresh(a) || fresh(b) {
            let d = sim.setup.domain.separation(p.position[a], p.position[b]);
            let delta = bearing_overlap(p.radius[a], p.radius[b], d, c.offset[s]);
            if (fresh(a) && too_deep(a, delta)) || (fresh(b) && too_deep(b, delta)) {
                return Err(SimError(format!(
                    "fragment placement: particles {} and {} start {delta:e} m deep",
                    p.id[a], p.id[b]
                )));
            }
        }
    }
    let ball = sim.state.ball.filter(|b| b.active);
    for k in (0..p.len()).filter(|&k| fresh(k)) {
        let floor =
            if sim.setup.domain.floor.is_some() { p.radius[k] - p.position[k].z - p.floor_offset[k] } else { 0.0 };
        let on_ball = ball.map_or(0.0, |b| b.overlap_with(p, k, &sim.setup.domain) - p.ball_offset[k]);
        if too_deep(k, floor) || too_deep(k, on_ball) {
            return Err(SimError(format!("fragment placement: particle {} starts deep in the floor or ball", p.id[k])));
        }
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
