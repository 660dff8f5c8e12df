//! The pipeline: one [`Simulation`] owns the scene-derived [`Setup`], the restartable
//! [`State`], the workspace (pair list, grid, scratch) and the thread pool.
//!
//! One step (velocity Verlet, kick–drift–force–kick):
//! 1. half-kick with the stored forces, drift, wrap into the box ([`forces::kick_drift`]);
//! 2. update the pair list if a sphere moved more than its margin (partial update for a few
//!    movers, full rebuild otherwise);
//! 3. per-pair contact pass, then per-particle sums with floor, gravity, rolling limiter
//!    and the closing half-kick ([`forces`]).

use crate::contact::{rayleigh_time, Features, PairTable};
use crate::domain::Domain;
use crate::error::SimError;
use crate::forces::{self, ExternalSum, ParticlePassCtx};
use crate::neighbor::{HistoryRow, PairList};
use crate::scene::{ReplaceAt, Scene, DEFAULT_STEP_FACTOR};
use crate::state::State;
use crate::strike;
use glam::DVec3;

/// Default skin of the pair list, as a fraction of the smallest full radius present: every
/// sphere's margin is at least half of it.
pub const SKIN_FACTOR: f64 = 0.5;
/// A moving sphere's margin covers this many steps of its current speed (capped at
/// [`MARGIN_CAP`] radii), so spheres in fast flight do not force a rebuild every few steps.
/// A fast sphere with a large margin moves to a coarse, sparse grid level that is scanned
/// directly, so the cap can be generous: fragments squeezed out of a crushed bed fly at up to
/// hundreds of m/s.
pub const MARGIN_STEPS: f64 = 20.0;
/// Largest margin, in radii of the sphere.
pub const MARGIN_CAP: f64 = 64.0;

/// Margin of a sphere of radius `r` moving at `v` in the pair list:
/// `s = clamp(MARGIN_STEPS·|v|·dt, s_min, MARGIN_CAP·r)`.
#[inline]
fn margin(v: DVec3, r: f64, s_min: f64, dt: f64) -> f64 {
    (MARGIN_STEPS * v.length() * dt).min(MARGIN_CAP * r).max(s_min)
}

/// Every sphere's margin.
fn margins(p: &crate::state::Particles, s_min: f64, dt: f64) -> Vec<f64> {
    use rayon::prelude::*;
    p.velocity.par_iter().zip(p.radius.par_iter()).with_min_len(4096).map(|(v, r)| margin(*v, *r, s_min, dt)).collect()
}

/// Material properties by material index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialProps {
    pub density: f64,
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub breakable: bool,
}

/// How dt is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepRule {
    /// `factor` × the smallest Rayleigh time present (follows breakage).
    Rayleigh(f64),
    /// A fixed dt (s).
    Fixed(f64),
}

/// Everything derived from the scene once: not saved, rebuilt from the scene text.
#[derive(Debug, Clone)]
pub struct Setup {
    pub scene: Scene,
    /// The scene text as given (saved in checkpoints).
    pub scene_toml: String,
    pub domain: Domain,
    pub table: PairTable,
    pub features: Features,
    pub materials: Vec<MaterialProps>,
    pub step_rule: StepRule,
    pub skin_factor: f64,
    /// Breakage law, for scenes with `[breakage]`.
    pub breakage: Option<crate::breakage::BreakageLaw>,
    /// Particle–particle contact openings are tested for breakage (`breakage.events = "all"`).
    pub contact_events: bool,
    /// When struck particles that break are replaced (`breakage.replace_at`).
    pub replace_at: ReplaceAt,
}

impl Setup {
    pub fn from_scene(scene: Scene, scene_toml: String) -> Setup {
        let table = PairTable::from_scene(&scene);
        let features = table.features();
        let domain = Domain {
            size: scene.domain.size,
            floor: scene.domain.floor.as_deref().and_then(|f| scene.material_index(f)),
            gravity: DVec3::from_array(scene.domain.gravity),
        };
        let materials = scene
            .materials
            .values()
            .map(|m| MaterialProps {
                density: m.density,
                youngs_modulus: m.youngs_modulus,
                poisson_ratio: m.poisson_ratio,
                breakable: m.breakable,
            })
            .collect();
        let step_rule = match scene.time.step {
            Some(dt) => StepRule::Fixed(dt),
            None => StepRule::Rayleigh(scene.time.step_factor.unwrap_or(DEFAULT_STEP_FACTOR)),
        };
        let feed = scene.bed.as_ref().map(|b| b.diameter).unwrap_or(0.0);
        let breakage = scene.breakage.as_ref().map(|b| crate::breakage::BreakageLaw::from_cfg(b, feed));
        let contact_events = scene.breakage.as_ref().is_some_and(|b| b.events == crate::scene::BreakageEvents::All);
        let replace_at = scene.breakage.as_ref().map_or(ReplaceAt::Opening, |b| b.replace_at);
        Setup {
            scene,
            scene_toml,
            domain,
            table,
            features,
            materials,
            step_rule,
            skin_factor: SKIN_FACTOR,
            breakage,
            contact_events,
            replace_at,
        }
    }

    /// dt for the particles present (SPEC §4).
    pub fn dt_for(&self, radius: &[f64], material: &[u32]) -> f64 {
        match self.step_rule {
            StepRule::Fixed(dt) => dt,
            StepRule::Rayleigh(f) => {
                let t = radius
                    .iter()
                    .zip(material)
                    .map(|(&r, &m)| {
                        let mp = &self.materials[m as usize];
                        rayleigh_time(r, mp.density, mp.youngs_modulus, mp.poisson_ratio)
                    })
                    .fold(f64::INFINITY, f64::min);
                f * t
            }
        }
    }
}

/// Diagnostics gathered while stepping.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    /// Deepest overlap over the smaller radius since the last reset.
    pub max_overlap_ratio: f64,
    /// Breakages whose α had to be clamped positive since the last reset.
    pub alpha_clamps: u64,
    /// Breakages not applied because a fragment found no room inside its crushed parent.
    pub placement_skips: u64,
    /// Breakages whose fragments were placed by the crushed-parent fallback (every particle
    /// overlapping the parent treated as a relative).
    pub crushed_placements: u64,
    /// Breakages from particle–particle contact openings (`breakage.events = "all"`).
    pub contact_breakages: u64,
    /// Breakages whose fragments could only be placed with offsets against the ball or the
    /// floor as well (a parent pressed into them at peak compression).
    pub offset_placements: u64,
    /// The ball's kinetic energy when placed at the cycle's start (J).
    pub ball_energy_in: f64,
    /// The ball's kinetic energy when it left play (J); see `ball_left`.
    pub ball_energy_out: f64,
    /// The ball has left play in this cycle (it rose clear of every particle).
    pub ball_left: bool,
    /// Height the ball was raised at placement to clear spheres in flight (m).
    pub ball_raised: f64,
}

/// A simulation: setup, state, workspace and the thread pool.
pub struct Simulation {
    pub setup: Setup,
    pub state: State,
    pub(crate) pairs: PairList,
    pub(crate) external: Vec<ExternalSum>,
    /// Strike events of the current cycle, in the order found (step, then particle index).
    pub strike_events: Vec<crate::strike::StrikeEvent>,
    new_contacts: Vec<strike::Opening>,
    pool: rayon::ThreadPool,
    threads: usize,
    pub stats: Stats,
}

impl Simulation {
    /// A simulation on `threads` worker threads (0 = rayon's default).
    pub fn new(setup: Setup, state: State, threads: usize) -> Result<Simulation, SimError> {
        let mut sim = Simulation::restore(setup, state, &[], threads)?;
        sim.canonicalize()?;
        Ok(sim)
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The pair list (read-only), for diagnostics and tests.
    pub fn pairs(&self) -> &PairList {
        &self.pairs
    }

    /// Smallest margin of the pair list: half of `skin_factor` × the smallest full radius.
    fn skin(&self) -> f64 {
        let r_min = self.state.particles.min_radius();
        let s = 0.5 * self.setup.skin_factor * r_min;
        if s.is_finite() {
            s
        } else {
            0.0
        }
    }

    /// Rebuild the neighbour structures for the current order (no reorder).
    pub fn rebuild(&mut self) -> Result<(), SimError> {
        let skin = self.skin();
        let Simulation { pool, pairs, state, setup, .. } = self;
        let p = &state.particles;
        let dt = state.dt;
        pool.install(|| pairs.build_with_margins(&p.position, &p.radius, margins(p, skin, dt), &setup.domain))?;
        self.external.clear();
        self.external.resize(self.state.particles.len(), ExternalSum::default());
        Ok(())
    }

    /// Canonical point: reorder particles along the grid cells (ties by id) and rebuild every
    /// neighbour structure. Called at the start, at each strike-cycle start and after each
    /// breakage commit, so that a restarted run takes the same path as a straight one.
    pub fn canonicalize(&mut self) -> Result<(), SimError> {
        // Merge the current history into a list for the current positions, then reorder
        // along the cells (ties by id), rename the history and build again.
        self.rebuild()?;
        let order = self.pairs.grid().canonical_order(&self.state.particles.id);
        let mut new_index = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new as u32;
        }
        self.state.particles.permute(&order);
        self.pairs.remap(&new_index);
        self.rebuild()
    }

    /// Advance one step: [`Simulation::advance`] (the dynamics), then
    /// [`Simulation::end_step`] (events and the breakage commit).
    pub fn step(&mut self) -> Result<(), SimError> {
        self.advance()?;
        self.end_step()
    }

    /// The dynamics of one step: half-kick and drift, neighbour update, pair pass, ball and
    /// floor contacts, particle sums and the closing half-kick. Strike events found are kept
    /// for [`Simulation::end_step`].
    pub fn advance(&mut self) -> Result<(), SimError> {
        let skin = self.skin();
        let Simulation { pool, pairs, state, setup, stats, external, new_contacts, .. } = self;
        let dt = state.dt;
        new_contacts.clear();
        pool.install(|| -> Result<(), SimError> {
            let p = &mut state.particles;
            let domain = &setup.domain;
            let ball = state.ball.as_mut().filter(|b| b.active);
            forces::kick_drift(p, domain, dt);
            let (v, r) = (&p.velocity, &p.radius);
            pairs.update(&p.position, r, |k| margin(v[k], r[k], skin, dt), domain)?;
            let deep_pairs = forces::pair_pass(
                p,
                pairs,
                &setup.table,
                domain,
                setup.features,
                dt,
                setup.contact_events,
                setup.breakage.is_some(),
            );
            let (mut deep_ball, mut on_ball) = (0.0, 0);
            let ext = match ball {
                Some(ball) => {
                    strike::kick_drift(ball, domain, dt);
                    (deep_ball, on_ball) =
                        strike::contacts(ball, p, external, &setup.table, domain, setup.features, dt, new_contacts);
                    Some(&external[..])
                }
                None => None,
            };
            let ctx = ParticlePassCtx {
                table: &setup.table,
                domain,
                features: setup.features,
                dt,
                external: ext,
                offsets: setup.breakage.is_some(),
            };
            let deep_floor = forces::particle_pass(p, pairs, &ctx);
            if let Some(ball) = state.ball.as_mut().filter(|b| b.active) {
                strike::kick_close(ball, on_ball, dt);
                if !ball.active {
                    stats.ball_left = true;
                    stats.ball_energy_out = ball.kinetic_energy();
                }
            }
            stats.max_overlap_ratio = stats.max_overlap_ratio.max(deep_pairs).max(deep_floor).max(deep_ball);
            Ok(())
        })?;
        state.time += dt;
        state.step += 1;
        Ok(())
    }

    /// The end of a step: record the step's strike events; decide their breakage (doom them,
    /// in peak mode); replace doomed particles whose ball overlap stopped growing; commit.
    pub fn end_step(&mut self) -> Result<(), SimError> {
        use crate::breakage::commit::Candidate;
        let peak = self.setup.replace_at == ReplaceAt::Peak && self.setup.breakage.is_some();
        let mut candidates = Vec::with_capacity(self.new_contacts.len());
        let mut strikes = Vec::new();
        for op in &self.new_contacts {
            let (k, v_n) = (op.index, op.normal_speed);
            let p = &self.state.particles;
            let w_m = 0.5 * v_n * v_n;
            let cand = Candidate { index: k, id: p.id[k], w_m, event: Some(self.strike_events.len()), decided: false };
            if peak {
                strikes.push((cand, op.delta));
            } else {
                candidates.push(cand);
            }
            self.strike_events.push(strike::StrikeEvent {
                impact: self.state.impact + 1,
                time: self.state.time,
                particle_id: p.id[k],
                diameter: 2.0 * p.radius[k],
                normal_speed: v_n,
                specific_energy: w_m,
                energy: w_m * p.mass[k],
                ..Default::default()
            });
        }
        if self.setup.contact_events {
            // Particle–particle openings: each side is tested with W_m = ½ V_n².
            let p = &self.state.particles;
            let doomed = &self.state.doomed;
            for s in 0..self.pairs.len() {
                let v_n = self.pairs.opened[s];
                if v_n > 0.0 {
                    for k in [self.pairs.i[s] as usize, self.pairs.j[s] as usize] {
                        if doomed.iter().any(|d| d.id == p.id[k]) {
                            continue; // already decided
                        }
                        let w_m = 0.5 * v_n * v_n;
                        candidates.push(Candidate { index: k, id: p.id[k], w_m, event: None, decided: false });
                    }
                }
            }
        }
        if self.setup.breakage.is_none() {
            return Ok(());
        }
        if peak {
            if !self.state.doomed.is_empty() {
                self.ready_doomed(false, &mut candidates);
            }
            if !strikes.is_empty() {
                self.doom(strikes);
            }
        }
        if !candidates.is_empty() {
            let law = self.setup.breakage.take().expect("checked above");
            let r = crate::breakage::commit::commit(self, &law, &mut candidates);
            self.setup.breakage = Some(law);
            r?;
        }
        Ok(())
    }

    /// Decide the breakage of this step's strike events (one draw each, in particle-id
    /// order, as the commit would) and doom those that break (peak mode).
    fn doom(&mut self, mut strikes: Vec<(crate::breakage::commit::Candidate, f64)>) {
        let law = self.setup.breakage.as_ref().expect("peak mode has a breakage law");
        strikes.sort_by_key(|(c, _)| c.id);
        for (c, delta) in strikes {
            let p = &self.state.particles;
            let d = 2.0 * p.radius[c.index];
            if !self.setup.materials[p.material[c.index] as usize].breakable || !law.can_break(d) {
                continue;
            }
            let s = law.probability(d, c.w_m);
            if s > 0.0 && self.state.rng.uniform() < s {
                let event = c.event.expect("a strike event") as u64;
                self.state.doomed.push(crate::state::Doomed { id: c.id, w_m: c.w_m, event, delta });
            }
        }
    }

    /// Doomed particles ready to be replaced become decided candidates: those whose ball
    /// contact closed (or the ball left play), or whose geometric ball overlap did not grow
    /// over this step (peak compression passed), or all of them with `all`.
    fn ready_doomed(&mut self, all: bool, candidates: &mut Vec<crate::breakage::commit::Candidate>) {
        let p = &self.state.particles;
        let ball = self.state.ball.filter(|b| b.active);
        let domain = self.setup.domain;
        let mut k_of = vec![usize::MAX; self.state.doomed.len()];
        for (k, id) in p.id.iter().enumerate() {
            if let Some(n) = self.state.doomed.iter().position(|d| d.id == *id) {
                k_of[n] = k;
            }
        }
        let mut n = 0;
        self.state.doomed.retain_mut(|d| {
            let k = k_of[n];
            n += 1;
            if k == usize::MAX {
                return false; // gone (cannot happen: only its own replacement removes it)
            }
            let ready = all
                || p.ball_touch[k] == 0
                || ball.is_none_or(|b| {
                    let delta = b.radius + p.radius[k] - domain.separation(p.position[k], b.position).length();
                    let stopped = delta <= d.delta;
                    d.delta = delta;
                    stopped
                });
            if ready {
                candidates.push(crate::breakage::commit::Candidate {
                    index: k,
                    id: d.id,
                    w_m: d.w_m,
                    event: Some(d.event as usize),
                    decided: true,
                });
            }
            !ready
        });
    }

    /// End of a strike cycle: doomed particles still waiting are replaced now (their ball
    /// contact cannot stop loading after the cycle), and the ball's energy out is taken now if
    /// it is still in play.
    pub fn end_cycle(&mut self) -> Result<(), SimError> {
        if !self.state.doomed.is_empty() {
            let mut candidates = Vec::new();
            self.ready_doomed(true, &mut candidates);
            let law = self.setup.breakage.take().expect("doomed particles need a breakage law");
            let r = crate::breakage::commit::commit(self, &law, &mut candidates);
            self.setup.breakage = Some(law);
            r?;
        }
        if !self.stats.ball_left {
            self.stats.ball_energy_out = self.state.ball.map_or(0.0, |b| b.kinetic_energy());
        }
        Ok(())
    }

    /// Start a strike cycle: canonical reorder and rebuild, then place the ball above the bed
    /// top at the centre or at a random x, y drawn from the run's RNG.
    pub fn start_cycle(&mut self) -> Result<(), SimError> {
        self.canonicalize()?;
        let Some(cfg) = self.setup.scene.ball.clone() else {
            return Ok(());
        };
        let p = &self.state.particles;
        let touching = self.touching_particles();
        let top = strike::bed_top(p, &touching);
        let size = self.setup.domain.size.unwrap_or([0.0, 0.0]);
        let (x, y) = match cfg.position {
            crate::scene::BallPosition::Centre => (0.5 * size[0], 0.5 * size[1]),
            crate::scene::BallPosition::Random => {
                let x = self.state.rng.uniform() * size[0];
                (x, self.state.rng.uniform() * size[1])
            }
        };
        let g = -self.setup.domain.gravity.z;
        let ball = self.state.ball.as_mut().expect("a scene with [ball] has a ball");
        let raised = strike::place(ball, x, y, top, cfg.impact_speed, g, p, &self.setup.domain);
        self.state.cycle_start = self.state.time;
        self.state.in_cycle = true;
        self.strike_events.clear();
        self.stats = Stats { ball_energy_in: ball.kinetic_energy(), ball_raised: raised, ..Stats::default() };
        Ok(())
    }

    /// Per particle: does it touch another particle (a touching pair)?
    pub fn touching_particles(&self) -> Vec<bool> {
        let mut touching = vec![false; self.state.particles.len()];
        for s in 0..self.pairs.len() {
            if self.pairs.touch[s] != 0 {
                touching[self.pairs.i[s] as usize] = true;
                touching[self.pairs.j[s] as usize] = true;
            }
        }
        touching
    }

    /// Particles in flight: touching nothing (no particle, the floor or the ball) and with
    /// their lowest point above the bed top (the highest top of the spheres touching the bed
    /// or floor).
    pub fn airborne(&self) -> usize {
        let p = &self.state.particles;
        let touching = self.touching_particles();
        let top = strike::bed_top(p, &touching);
        (0..p.len())
            .filter(|&k| {
                !touching[k] && p.floor_touch[k] == 0 && p.ball_touch[k] == 0 && p.position[k].z - p.radius[k] > top
            })
            .count()
    }

    /// Largest particle speed |v| (m/s), ball excluded.
    pub fn max_speed(&self) -> f64 {
        self.state.particles.velocity.iter().map(|v| v.length()).fold(0.0, f64::max)
    }

    /// Total mechanical energy of the particles and the ball in play (J): kinetic
    /// (translation + rotation), gravitational potential `−m g·x` (z unwrapped), and the
    /// elastic energy of every touching contact (Hertz normal of the force-bearing overlap
    /// δ − offset plus the tangential spring `½ k_t |ξ|²`; see
    /// [`crate::breakage::commit::spring_energy`]): particle pairs, the floor and the ball.
    pub fn total_energy(&self) -> f64 {
        use crate::breakage::commit::spring_energy;
        let p = &self.state.particles;
        let (domain, table) = (&self.setup.domain, &self.setup.table);
        let mut e = p.kinetic_energy();
        let ball = self.state.ball.filter(|b| b.active);
        if let Some(b) = ball {
            e += b.kinetic_energy() - b.mass * domain.gravity.dot(b.position);
            if let (Some(fm), 1) = (domain.floor, b.floor_touch) {
                e += spring_energy(table.get(b.material, fm), b.radius, b.radius - b.position.z, b.floor_xi);
            }
        }
        for k in 0..p.len() {
            e -= p.mass[k] * domain.gravity.dot(p.position[k]);
            if let Some(fm) = domain.floor.filter(|_| p.floor_touch[k] != 0) {
                let delta = p.radius[k] - p.position[k].z - p.floor_offset[k];
                e += spring_energy(table.get(p.material[k], fm), p.radius[k], delta, p.floor_xi[k]);
            }
            if let Some(b) = ball.filter(|_| p.ball_touch[k] != 0) {
                let sum = p.radius[k] + b.radius;
                let delta = sum - domain.separation(p.position[k], b.position).length() - p.ball_offset[k];
                e += spring_energy(
                    table.get(p.material[k], b.material),
                    p.radius[k] * b.radius / sum,
                    delta,
                    p.ball_xi[k],
                );
            }
        }
        for s in 0..self.pairs.len() {
            if self.pairs.touch[s] == 0 {
                continue;
            }
            let (a, b) = (self.pairs.i[s] as usize, self.pairs.j[s] as usize);
            let sum = p.radius[a] + p.radius[b];
            let delta = sum - domain.separation(p.position[a], p.position[b]).length() - self.pairs.offset[s];
            let params = table.get(p.material[a], p.material[b]);
            e += spring_energy(params, p.radius[a] * p.radius[b] / sum, delta, self.pairs.xi[s]);
        }
        e
    }

    /// Largest surface speed |v| + R|ω| over all particles (m/s).
    pub fn max_surface_speed(&self) -> f64 {
        let p = &self.state.particles;
        (0..p.len()).map(|k| p.velocity[k].length() + p.radius[k] * p.angular_velocity[k].length()).fold(0.0, f64::max)
    }
}

impl Simulation {
    /// Touching contacts' histories, keyed by the ids of sides i and j.
    pub fn contact_history(&self) -> Vec<crate::io::checkpoint::HistoryEntry> {
        let ids = &self.state.particles.id;
        (0..self.pairs.len())
            .filter(|&s| self.pairs.touch[s] != 0)
            .map(|s| crate::io::checkpoint::HistoryEntry {
                id_i: ids[self.pairs.i[s] as usize],
                id_j: ids[self.pairs.j[s] as usize],
                xi: self.pairs.xi[s],
                offset: self.pairs.offset[s],
            })
            .collect()
    }

    /// The checkpoint of this simulation; `size_class` is the per-particle view for ParaView.
    pub fn checkpoint(&self, size_class: Vec<u8>) -> crate::io::checkpoint::Checkpoint {
        crate::io::checkpoint::Checkpoint {
            scene_toml: self.setup.scene_toml.clone(),
            state: self.state.clone(),
            history: self.contact_history(),
            events: self.strike_events.clone(),
            stats: self.stats,
            size_class,
        }
    }

    /// A simulation continuing exactly from a checkpoint read from `path` (named in errors).
    pub fn from_checkpoint(
        ck: crate::io::checkpoint::Checkpoint,
        path: &std::path::Path,
        threads: usize,
    ) -> anyhow::Result<Simulation> {
        let scene = Scene::from_toml(&ck.scene_toml, path).map_err(|e| {
            crate::error::InputError::new(path, "/scene toml", format!("the stored scene is invalid: {}", e.reason))
        })?;
        let setup = Setup::from_scene(scene, ck.scene_toml.clone());
        let n_mat = setup.materials.len() as u32;
        if ck.state.particles.material.iter().any(|&m| m >= n_mat) {
            return Err(crate::error::InputError::new(
                path,
                "/particles/material",
                "index beyond the scene's materials",
            )
            .into());
        }
        let mut sim = Simulation::restore(setup, ck.state, &ck.history, threads)?;
        sim.strike_events = ck.events;
        sim.stats = ck.stats;
        Ok(sim)
    }

    /// A simulation from a state and contact histories, with the particles in their stored
    /// order (no reorder: a restart mid-cycle must take the same path as the straight run; the
    /// rebuilt pair list differs from the straight run's only in non-touching pairs, whose
    /// contributions are exact zeros).
    pub fn restore(
        setup: Setup,
        state: State,
        history: &[crate::io::checkpoint::HistoryEntry],
        threads: usize,
    ) -> Result<Simulation, SimError> {
        let index: std::collections::HashMap<u64, u32> =
            state.particles.id.iter().enumerate().map(|(k, &id)| (id, k as u32)).collect();
        let mut entries = Vec::with_capacity(history.len());
        for h in history {
            let (Some(&a), Some(&b)) = (index.get(&h.id_i), index.get(&h.id_j)) else {
                return Err(SimError(format!("contact history names unknown particles {} and {}", h.id_i, h.id_j)));
            };
            let (lo, hi, xi) = if a < b { (a, b, h.xi) } else { (b, a, -h.xi) };
            entries.push(HistoryRow { i: lo, j: hi, xi, offset: h.offset });
        }
        entries.sort_unstable_by_key(|h| (h.i, h.j));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| SimError(format!("cannot start the thread pool: {e}")))?;
        let threads = pool.current_num_threads();
        let mut pairs = PairList::default();
        pairs.set_history(entries.into_iter());
        let mut sim = Simulation {
            setup,
            state,
            pairs,
            external: Vec::new(),
            strike_events: Vec::new(),
            new_contacts: Vec::new(),
            pool,
            threads,
            stats: Stats::default(),
        };
        sim.rebuild()?;
        Ok(sim)
    }
}
