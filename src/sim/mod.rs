//! The pipeline: one [`Simulation`] owns the scene-derived [`Setup`], the restartable
//! [`State`], the workspace (pair list and grid, ball search, scratch) and the thread pool.
//! The workspace can be rebuilt from the state at any time ([`Simulation::restore`]).
//!
//! One step ([`Simulation::step`], `sim/step.rs`), velocity Verlet (kick–drift–force–kick):
//! 1. kick and drift: half-kick with the stored forces, drift, wrap into the box
//!    ([`crate::integrate`]), for the particles and the ball;
//! 2. neighbour update: nothing, a partial update of the few spheres that moved beyond their
//!    margin, or a full build ([`crate::neighbor::PairList::update_found`]);
//! 3. pair pass: every listed pair's contact, in parallel ([`crate::forces::pair_pass`]);
//! 4. ball contacts: the ball against the particles near it (found through the grid) and the
//!    floor ([`crate::strike::contacts`]); strike events are the contacts that open;
//! 5. particle sums and closing kick: each particle's contacts in slot order, its floor
//!    contact, the ball's sum, gravity, the rolling limiter, the closing half-kick and the
//!    ledger's work ([`crate::forces::particle_pass`]); then the ball's closing kick;
//! 6. events: record the strike events, replace doomed spheres whose ball overlap stopped
//!    growing, find crushed spheres, draw the new strike events' breakage (`sim/step.rs`,
//!    `sim/cycle.rs`);
//! 7. commit: the breakage commit ([`Simulation::commit`], [`crate::breakage::commit`]), which
//!    ends at a canonical reorder; then the guards (`sim/guard.rs`).
//!
//! A strike cycle (`sim/cycle.rs`, driven by [`crate::run`]): [`Simulation::start_cycle`]
//! (canonical reorder, the ball placed above the bed top) → steps until the period is over →
//! [`Simulation::end_cycle`] (doomed spheres still waiting are replaced) → the CSV rows.

mod cycle;
mod guard;
mod ledger;
mod step;

use crate::error::SimError;
use crate::forces::{ExternalSum, PassSummary};
use crate::neighbor::PairList;
use crate::scene::Scene;
use crate::setup::Setup;
use crate::state::State;
use crate::strike;
use glam::DVec3;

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

/// Reference position and margin of a sphere at `x` moving at `v` in the pair list (see
/// [`crate::neighbor::PairList::update_found`]). A sphere in contact is listed about where it is, with
/// [`margin`]. A sphere in flight (`free`: it touches no sphere and not the floor) is listed
/// about the point of its ballistic path `τ = MARGIN_STEPS·dt` ahead, with a margin that holds
/// its path for 2τ ([`crate::neighbor::flight_reference`]): the same margin lasts twice as
/// many steps of flight. Beyond [`MARGIN_CAP`] radii it is listed where it is. The margin is at
/// least `s_min`.
#[inline]
fn reference(
    x: DVec3,
    v: DVec3,
    r: f64,
    free: bool,
    domain: &crate::domain::Domain,
    s_min: f64,
    dt: f64,
) -> (DVec3, f64) {
    if free {
        let (at, reach) = crate::neighbor::flight_reference(x, v, domain.gravity, MARGIN_STEPS * dt);
        if reach <= MARGIN_CAP * r {
            return (domain.wrap(at), reach.max(s_min));
        }
    }
    (x, margin(v, r, s_min, dt))
}

/// Every sphere's margin.
fn margins(p: &crate::state::Particles, s_min: f64, dt: f64) -> Vec<f64> {
    use rayon::prelude::*;
    p.velocity.par_iter().zip(p.radius.par_iter()).with_min_len(4096).map(|(v, r)| margin(*v, *r, s_min, dt)).collect()
}

/// What the dynamics of a step ([`Simulation::advance`]) hand to its end
/// ([`Simulation::end_step`]).
#[derive(Debug, Default)]
pub struct Advanced {
    /// The ball's contacts that opened this step (strike events to be recorded).
    pub openings: Vec<strike::Opening>,
    /// Deepest force-bearing overlap over the smaller radius (crushing is looked for above 1).
    pub deepest: f64,
    /// What the particle pass found (the guards read it after the commit).
    pub summary: PassSummary,
}

/// A simulation: setup, state, workspace and the thread pool.
pub struct Simulation {
    /// What the scene fixes.
    pub setup: Setup,
    /// The restartable state.
    pub state: State,
    pub(crate) pairs: PairList,
    pub(crate) external: Vec<ExternalSum>,
    /// The ball's contact search (workspace).
    ball_search: strike::BallSearch,
    /// The openings buffer, reused step after step (see [`Advanced::openings`]).
    spare_openings: Vec<strike::Opening>,
    pool: std::sync::Arc<rayon::ThreadPool>,
    /// The step's parallel loops run on this team (see [`crate::team`]); the pool serves the
    /// rest (commits, rebuilds, guards).
    team: crate::team::Team,
    threads: usize,
    /// Per-chunk results of the particle pass (reused).
    summaries: Vec<PassSummary>,
    /// The kick and drift's movers, per chunk of particles (workspace).
    mover_chunks: Vec<Vec<u32>>,
    /// Speed above which a step counts as unstable (m/s).
    speed_limit: f64,
    /// Why a guard stopped the run, if one did.
    pub guard_tripped: Option<String>,
    /// Wall time spent in each stage of the step since this simulation was made.
    pub times: StageTimes,
    /// Breakage commits that broke or crushed something, since this simulation was made.
    pub commits: u64,
}

/// Wall time (s) spent in each stage of [`Simulation::step`] (written to `run.json` as
/// `stage_seconds`): where a run's time goes, without a profiler. Not part of the state: a
/// restarted run counts from zero.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct StageTimes {
    /// Opening half-kick and drift, with the skin check.
    pub kick_drift: f64,
    /// Pair-list maintenance: full builds and partial updates.
    pub neighbours: f64,
    /// Of `neighbours`, the steps that made a full build.
    pub full_builds: f64,
    /// Per-contact pass (geometry, contact laws, history).
    pub pair_pass: f64,
    /// The ball's contacts.
    pub ball: f64,
    /// Per-particle sums, floor contacts and the closing half-kick.
    pub particle_pass: f64,
    /// Strike events, breakage decisions and commits, guards.
    pub end_step: f64,
    /// Of `end_step`, the breakage commits that broke or crushed something (each renews the
    /// order and the pair list: a full build).
    pub commits: f64,
}

/// A speed above this many times the impact speed is unstable.
pub const SPEED_LIMIT_FACTOR: f64 = 100.0;
/// The speed limit (m/s) of a scene without a ball.
pub const SPEED_LIMIT: f64 = 1000.0;
/// An energy residual above this fraction of the energy in play is unstable.
pub const RESIDUAL_LIMIT: f64 = 1e-2;
/// Steps between residual checks (it costs a pass over particles and contacts).
pub const RESIDUAL_EVERY: u64 = 128;

impl Simulation {
    /// A simulation on `threads` worker threads (0 = rayon's default).
    pub fn new(setup: Setup, state: State, threads: usize) -> Result<Simulation, SimError> {
        let mut sim = Simulation::restore(setup, state, threads)?;
        sim.canonicalize()?;
        Ok(sim)
    }

    /// Run `f` on one of the pool's own threads. A driver loop run this way steps without
    /// handing each step to the pool and waiting for it (a wake-up of a worker and of the
    /// caller per step): the stages' `install` calls then run in place, and every parallel
    /// region, including those of the serial phases (commit, guards), uses this pool.
    pub fn in_pool<R: Send>(&mut self, f: impl FnOnce(&mut Simulation) -> R + Send) -> R {
        let pool = std::sync::Arc::clone(&self.pool);
        pool.install(|| f(self))
    }

    /// Worker threads in use.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Particles the ball's contacts visited at the last step (see [`strike::BallSearch`]).
    pub fn ball_visits(&self) -> usize {
        self.ball_search.visited()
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
        let c = &mut state.contacts;
        if pairs.is_carried() {
            let m = |k: usize| margin(p.velocity[k], p.radius[k], skin, dt);
            pairs.finish_carry(c, &p.position, &p.radius, m, &setup.domain)?;
        } else {
            pool.install(|| pairs.build_with_margins(c, &p.position, &p.radius, margins(p, skin, dt), &setup.domain))?;
        }
        // The ball's sums are sized when a ball is in play (stage 4), not for every scene.
        self.external.clear();
        self.ball_search.reset(&self.state.particles);
        self.place_chunks();
        Ok(())
    }

    /// Which worker keeps which particle chunks (a cache matter only: results do not depend on
    /// it). The canonical order runs layer by layer (z before y: see
    /// [`crate::neighbor::grid::Grid::canonical_order`]), so halves of the index range would
    /// be a lower and an upper half of the bed, and every contact across the plane between them
    /// would move data between the cores at every step. Instead the chunks go to the workers by
    /// the y of their middle sphere: each worker owns a slab across y, through every layer, and
    /// shares only the spheres beside the slabs' vertical boundaries.
    fn place_chunks(&mut self) {
        use crate::integrate::PARTICLE_CHUNK;
        if self.team.size() < 2 {
            return;
        }
        let y = &self.state.particles.position;
        let n = y.len();
        let chunks = n.div_ceil(PARTICLE_CHUNK);
        let mid = |c: usize| y[(c * PARTICLE_CHUNK + (PARTICLE_CHUNK / 2)).min(n - 1)].y;
        let mut placement: Vec<u32> = (0..chunks as u32).collect();
        placement.sort_by(|&a, &b| mid(a as usize).total_cmp(&mid(b as usize)).then(a.cmp(&b)));
        self.team.place(placement);
    }

    /// Give back the memory of the step's workspace (the pair list's results, buffers and
    /// grids, the ball's sums): done before the last snapshot, which needs only the state. The
    /// next step, if any, starts with a full build, as after a reorder; the results do not depend
    /// on the list's history.
    pub fn release_workspace(&mut self) {
        self.pairs.release();
        self.external = Vec::new();
        self.summaries = Vec::new();
        self.mover_chunks = Vec::new();
        self.spare_openings = Vec::new();
    }

    /// Canonical point: reorder particles along the grid cells (ties by id) and rebuild every
    /// neighbour structure (the pair list follows the renaming: [`PairList::follow`]). Called
    /// at the start, at each strike-cycle start and after each breakage commit, so that a
    /// restarted run takes the same path as a straight one.
    pub fn canonicalize(&mut self) -> Result<(), SimError> {
        // Bin the spheres as the build would (the grid's cell keys give the order), reorder
        // along the cells (ties by id), rename the history and build.
        let skin = self.skin();
        let Simulation { pool, pairs, state, setup, .. } = self;
        let (p, dt) = (&state.particles, state.dt);
        pool.install(|| pairs.bin(&p.position, &p.radius, margins(p, skin, dt), &setup.domain))?;
        let order = self.pairs.grid().canonical_order(&self.state.particles.id);
        let mut new_index = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new as u32;
        }
        self.state.particles.permute(&order);
        let n = self.state.particles.len();
        self.pairs.follow(&mut self.state.contacts, &new_index, n);
        self.rebuild()
    }

    /// The breakage commit of `candidates` (see [`crate::breakage::commit`]): apply them, renew
    /// dt for the particles now present, reorder at a canonical point, then set the fragments'
    /// offsets and check the invariants. Returns the number of particles broken.
    pub fn commit(&mut self, candidates: &mut [crate::breakage::commit::Candidate]) -> Result<usize, SimError> {
        use crate::breakage::commit::{self, Ctx, Env};
        let law = self.setup.breakage.as_ref().expect("a commit needs a breakage law");
        let env = Env { domain: self.setup.domain, table: &self.setup.table, materials: &self.setup.materials };
        let mut ctx = Ctx { state: &mut self.state, pairs: &mut self.pairs, external: &self.external, setup: env };
        let started = std::time::Instant::now();
        let applied = commit::apply(&mut ctx, law, candidates)?;
        if applied.broken == 0 {
            return Ok(0);
        }
        self.commits += 1;
        self.renew_dt(&applied);
        self.canonicalize()?;
        let env = Env { domain: self.setup.domain, table: &self.setup.table, materials: &self.setup.materials };
        let mut ctx = Ctx { state: &mut self.state, pairs: &mut self.pairs, external: &self.external, setup: env };
        let r = commit::finish(&mut ctx, &applied);
        self.times.commits += started.elapsed().as_secs_f64();
        r
    }

    /// After the particles changed (a commit, lost spheres dropped): dt for the particles now
    /// present, and the ledger's kicks rebooked to it ([`crate::breakage::commit::rebook_dt`]).
    /// With no particle left (all crushed to fines) the step stays as it was.
    pub(crate) fn renew_dt(&mut self, applied: &crate::breakage::commit::Applied) {
        let old_dt = self.state.dt;
        let p = &self.state.particles;
        self.state.dt = Some(self.setup.dt_for(&p.radius, &p.material)).filter(|dt| dt.is_finite()).unwrap_or(old_dt);
        crate::breakage::commit::rebook_dt(&mut self.state, old_dt, applied);
    }

    /// Largest surface speed |v| + R|ω| over all particles (m/s).
    pub fn max_surface_speed(&self) -> f64 {
        let p = &self.state.particles;
        (0..p.len()).map(|k| p.velocity[k].length() + p.radius[k] * p.angular_velocity[k].length()).fold(0.0, f64::max)
    }
}

impl Simulation {
    /// Touching contacts' histories, keyed by the ids of sides i and j.
    pub fn contact_history(&self) -> Vec<crate::state::HistoryEntry> {
        self.state.contacts.by_id(&self.state.particles.id)
    }

    /// This simulation as a checkpoint writes it, borrowed (nothing is copied); `size_class`
    /// is the per-particle view for ParaView.
    pub fn snapshot<'a>(&'a self, size_class: &'a [u8]) -> crate::io::checkpoint::View<'a> {
        crate::io::checkpoint::View { scene_toml: &self.setup.scene_toml, state: &self.state, size_class }
    }

    /// The checkpoint of this simulation, owned (a copy of the state); `size_class` is the
    /// per-particle view for ParaView.
    pub fn checkpoint(&self, size_class: Vec<u8>) -> crate::io::checkpoint::Checkpoint {
        crate::io::checkpoint::Checkpoint {
            scene_toml: self.setup.scene_toml.clone(),
            state: self.state.clone(),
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
        let crate::io::checkpoint::Checkpoint { scene_toml, state, .. } = ck;
        let setup = Setup::from_scene(scene, scene_toml);
        let n_mat = setup.materials.len() as u32;
        if state.particles.material.iter().any(|&m| m >= n_mat) {
            return Err(crate::error::InputError::new(
                path,
                "/particles/material",
                "index beyond the scene's materials",
            )
            .into());
        }
        let sim = Simulation::restore(setup, state, threads)?;
        Ok(sim)
    }

    /// A simulation from a state, with the particles in their stored order (no reorder: a
    /// restart mid-cycle must take the same path as the straight run; the rebuilt pair list
    /// differs from the straight run's only in non-touching pairs, whose contributions are
    /// exact zeros).
    pub fn restore(mut setup: Setup, state: State, threads: usize) -> Result<Simulation, SimError> {
        // The state holds the particles now: the scene's parsed list is not read again.
        setup.forget_particles();
        // The driver loop runs on a worker (`in_pool`): give the workers the main thread's
        // usual 8 MiB of stack rather than the 2 MiB of a spawned thread.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .stack_size(8 << 20)
            .build()
            .map_err(|e| SimError(format!("cannot start the thread pool: {e}")))?;
        let threads = pool.current_num_threads();
        let team =
            crate::team::Team::new(threads).map_err(|e| SimError(format!("cannot start the worker team: {e}")))?;
        let pairs = PairList::default();
        let mut sim = Simulation {
            setup,
            state,
            pairs,
            external: Vec::new(),
            ball_search: strike::BallSearch::default(),
            spare_openings: Vec::new(),
            pool: std::sync::Arc::new(pool),
            team,
            threads,
            summaries: Vec::new(),
            mover_chunks: Vec::new(),
            speed_limit: 0.0,
            guard_tripped: None,
            times: StageTimes::default(),
            commits: 0,
        };
        sim.speed_limit =
            sim.setup.scene.ball.as_ref().map_or(SPEED_LIMIT, |b| SPEED_LIMIT_FACTOR * b.impact_speed.max(1e-3));
        sim.rebuild()?;
        Ok(sim)
    }
}
