//! The pipeline: one [`Simulation`] owns the scene-derived [`Setup`], the restartable
//! [`State`], the workspace (pair list, grid, scratch) and the thread pool.
//!
//! One step (velocity Verlet, kick–drift–force–kick):
//! 1. half-kick with the stored forces, drift, wrap into the box ([`forces::kick_drift`]);
//! 2. update the pair list if a sphere moved more than its margin (partial update for a few
//!    movers, full rebuild otherwise);
//! 3. per-pair contact pass, then per-particle sums with floor, gravity, rolling limiter
//!    and the closing half-kick ([`forces`]).

use crate::error::SimError;
use crate::forces::{self, ExternalSum, ParticlePassCtx};
use crate::neighbor::{HistoryRow, PairList};
use crate::scene::{ReplaceAt, Scene};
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

/// Every sphere's margin.
fn margins(p: &crate::state::Particles, s_min: f64, dt: f64) -> Vec<f64> {
    use rayon::prelude::*;
    p.velocity.par_iter().zip(p.radius.par_iter()).with_min_len(4096).map(|(v, r)| margin(*v, *r, s_min, dt)).collect()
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
    new_contacts: Vec<strike::Opening>,
    pool: rayon::ThreadPool,
    threads: usize,
    /// Per-chunk results of the particle pass (reused).
    summaries: Vec<forces::PassSummary>,
    /// Deepest force-bearing overlap ratio of the last step (crushing is looked for above 1).
    step_deepest: f64,
    /// Speed above which a step counts as unstable (m/s).
    speed_limit: f64,
    /// Why a guard stopped the run, if one did.
    pub guard_tripped: Option<String>,
    /// What the last particle pass found (for the guards after the commit).
    last_summary: forces::PassSummary,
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
        let mut sim = Simulation::restore(setup, state, &[], threads)?;
        sim.canonicalize()?;
        Ok(sim)
    }

    /// Worker threads in use.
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
        self.ball_search.reset(&self.state.particles);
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
        let Simulation { pool, pairs, state, setup, external, new_contacts, summaries, ball_search, .. } = self;
        let dt = state.dt;
        new_contacts.clear();
        let (summary, deep_pairs, deep_ball) = pool.install(|| -> Result<_, SimError> {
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
            let (mut deep_ball, mut on_ball, mut parts) = (0.0, 0, strike::BallParts::default());
            let ext = match ball {
                Some(ball) => {
                    strike::kick_drift(ball, domain, dt);
                    (deep_ball, on_ball, parts) = strike::contacts(
                        ball,
                        p,
                        pairs,
                        ball_search,
                        external,
                        &setup.table,
                        domain,
                        setup.features,
                        dt,
                        new_contacts,
                    );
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
            let mut summary = forces::particle_pass(p, pairs, &ctx, summaries);
            if let Some(ball) = state.ball.as_mut().filter(|b| b.active) {
                summary.work += strike::kick_close(ball, on_ball, dt, &parts);
                if !ball.active {
                    // It leaves play with its energy, including a floor contact's (a ball
                    // that struck the floor through a gap in the bed may leave while pressed in).
                    state.stats.ball_left = true;
                    state.stats.ball_energy_out = ball.kinetic_energy();
                    let (n, t) = crate::energy::ball_floor_parts(ball, &setup.table, domain);
                    let l = &mut state.ledger;
                    l.ball_removed += ball.kinetic_energy() - ball.mass * domain.gravity.dot(ball.position) + n + t;
                    l.spring_released += t;
                }
            }
            Ok((summary, deep_pairs, deep_ball))
        })?;
        let ledger = &mut state.ledger;
        ledger.work_damping += summary.work.damping;
        ledger.work_tangential += summary.work.tangential;
        ledger.work_rolling += summary.work.rolling;
        self.step_deepest = deep_pairs.max(summary.deepest).max(deep_ball);
        state.stats.max_overlap_ratio = state.stats.max_overlap_ratio.max(self.step_deepest);
        state.time += dt;
        state.step += 1;
        self.last_summary = summary;
        Ok(())
    }

    /// Stop the run when the step went wrong (SPEC's guards): a non-finite value, a sphere
    /// entirely below the floor, a speed above [`SPEED_LIMIT_FACTOR`] × the impact speed (or
    /// [`SPEED_LIMIT`] without a ball), or an energy residual above [`RESIDUAL_LIMIT`] of the
    /// energy in play (checked every [`RESIDUAL_EVERY`] steps). The reason is kept in
    /// `guard_tripped` so the driver can write `diagnostic.h5`.
    fn guard(&mut self) -> Result<(), SimError> {
        let summary = self.last_summary;
        let p = &self.state.particles;
        let step = self.state.step;
        // The commit may have crushed the sphere the pass found below the floor (indices have
        // changed since): look again.
        let bad = summary.bad.and_then(|_| {
            (0..p.len()).find(|&k| {
                !(p.position[k].is_finite() && p.velocity[k].is_finite() && p.angular_velocity[k].is_finite())
                    || (self.setup.domain.floor.is_some() && p.position[k].z + p.radius[k] < 0.0)
            })
        });
        let reason = if let Some(k) = bad {
            let what = if p.position[k].is_finite() && p.velocity[k].is_finite() && p.angular_velocity[k].is_finite() {
                format!("lies entirely below the floor (top at z = {:.3e} m)", p.position[k].z + p.radius[k])
            } else {
                format!(
                    "has a non-finite value (position {}, velocity {}, angular velocity {})",
                    p.position[k], p.velocity[k], p.angular_velocity[k]
                )
            };
            Some(format!("particle {} {what} at step {step}", p.id[k]))
        } else if summary.max_v2 > self.speed_limit * self.speed_limit && self.max_speed() > self.speed_limit {
            let k =
                (0..p.len()).max_by(|&a, &b| p.velocity[a].length().total_cmp(&p.velocity[b].length())).unwrap_or(0);
            Some(format!(
                "particle {} moves at {:.4e} m/s at step {step}, above the stability limit {:.4e} m/s: the step is \
                 unstable (try a smaller time.step_factor)",
                p.id[k],
                p.velocity[k].length(),
                self.speed_limit
            ))
        } else if self.state.ledger.started && step.is_multiple_of(RESIDUAL_EVERY) {
            self.residual_guard()
        } else {
            None
        };
        match reason {
            Some(r) => {
                self.guard_tripped = Some(r.clone());
                Err(SimError(r))
            }
            None => Ok(()),
        }
    }

    /// The residual guard's reason, if the residual is too large.
    fn residual_guard(&self) -> Option<String> {
        let residual = self.energy_residual();
        let in_play = self.energy_in_play();
        (residual.abs() > RESIDUAL_LIMIT * in_play).then(|| {
            let k = self.state.particles.velocity.iter().enumerate().max_by(|a, b| a.1.length().total_cmp(&b.1.length()));
            let fastest = k.map_or(String::new(), |(k, v)| {
                format!(" (fastest: particle {} at {:.3e} m/s)", self.state.particles.id[k], v.length())
            });
            format!(
                "energy residual {residual:.4e} J at step {}, above {RESIDUAL_LIMIT} of the {in_play:.4e} J in play{fastest}: \
                 the step is unstable (try a smaller time step: time.step_factor or time.step)",
                self.state.step
            )
        })
    }

    /// The energy the residual guard compares with (J): the ball's energy fed in so far plus
    /// the total energy at the ledger's start (the bed's, before any strike; without a ball,
    /// that alone).
    pub fn energy_in_play(&self) -> f64 {
        let l = &self.state.ledger;
        (l.ball_added + l.e0.abs()).max(f64::MIN_POSITIVE)
    }

    /// Check the residual guard now (at a cycle's end, say).
    pub fn check_residual(&mut self) -> Result<(), SimError> {
        if !self.state.ledger.started {
            return Ok(());
        }
        match self.residual_guard() {
            Some(r) => {
                self.guard_tripped = Some(r.clone());
                Err(SimError(r))
            }
            None => Ok(()),
        }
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
            let cand = Candidate {
                index: k,
                id: p.id[k],
                w_m,
                event: Some(self.state.events.len()),
                decided: false,
                crush: false,
            };
            if peak {
                strikes.push((cand, op.delta));
            } else {
                candidates.push(cand);
            }
            self.state.events.push(crate::state::StrikeEvent {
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
                        candidates.push(Candidate {
                            index: k,
                            id: p.id[k],
                            w_m,
                            event: None,
                            decided: false,
                            crush: false,
                        });
                    }
                }
            }
        }
        if self.setup.breakage.is_none() {
            return self.guard();
        }
        if peak && !self.state.doomed.is_empty() {
            self.ready_doomed(false, &mut candidates);
        }
        if self.step_deepest > 1.0 {
            self.crush_scan(&mut candidates);
        }
        if peak && !strikes.is_empty() {
            self.doom(strikes);
        }
        if !candidates.is_empty() {
            self.commit(&mut candidates)?;
        }
        self.guard()
    }

    /// Spheres pressed deeper than their own radius this step (SPEC §6.7), found by a serial
    /// scan of the contacts (only in steps whose deepest overlap ratio exceeds 1). Counts the
    /// engulfed spheres; with `breakage.crush`, makes the breakable ones crush candidates: a
    /// doomed one is replaced as its strike event decided, a larger one breaks with S = 1 and
    /// W_m = its contacts' elastic energy per kg, one of the smallest class becomes fines.
    fn crush_scan(&mut self, candidates: &mut Vec<crate::breakage::commit::Candidate>) {
        let p = &self.state.particles;
        let domain = &self.setup.domain;
        let mut deep = vec![false; p.len()];
        for s in 0..self.pairs.len() {
            if self.pairs.touch[s] == 0 {
                continue;
            }
            let (a, b) = (self.pairs.i[s] as usize, self.pairs.j[s] as usize);
            let delta = p.radius[a] + p.radius[b]
                - domain.separation(p.position[a], p.position[b]).length()
                - self.pairs.offset[s];
            deep[a] |= delta > p.radius[a];
            deep[b] |= delta > p.radius[b];
        }
        let ball = self.state.ball.filter(|b| b.active);
        for (k, deep_k) in deep.iter_mut().enumerate() {
            if domain.floor.is_some() && p.floor_touch[k] != 0 && p.position[k].z + p.floor_offset[k] < 0.0 {
                *deep_k = true;
            }
            if let Some(b) = ball.filter(|_| p.ball_touch[k] != 0) {
                *deep_k |= b.overlap_with(p, k, domain) - p.ball_offset[k] > p.radius[k];
            }
        }
        let engulfed = deep.iter().filter(|&&d| d).count() as u64;
        self.state.stats.engulfed = self.state.stats.engulfed.max(engulfed);
        if !self.setup.crush || engulfed == 0 {
            return;
        }
        let law = self.setup.breakage.as_ref().expect("crush needs a breakage law");
        for k in (0..p.len()).filter(|&k| deep[k] && self.setup.materials[p.material[k] as usize].breakable) {
            let id = p.id[k];
            if let Some(c) = candidates.iter_mut().find(|c| c.id == id) {
                // Already to be replaced this step (doomed and at peak, or a contact event):
                // an undecided one breaks for sure now.
                if !c.decided {
                    c.decided = true;
                    c.crush = true;
                    c.w_m = self.contact_energy(k) / p.mass[k];
                }
                continue;
            }
            use crate::breakage::commit::Candidate;
            if let Some(n) = self.state.doomed.iter().position(|d| d.id == id) {
                let d = self.state.doomed.remove(n);
                let event = Some(d.event as usize);
                candidates.push(Candidate { index: k, id, w_m: d.w_m, event, decided: true, crush: false });
                continue;
            }
            let w_m = if law.can_break(2.0 * p.radius[k]) { self.contact_energy(k) / p.mass[k] } else { 0.0 };
            candidates.push(Candidate { index: k, id, w_m, event: None, decided: true, crush: true });
        }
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
                    let delta = b.overlap_with(p, k, &domain);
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
                    crush: false,
                });
            }
            !ready
        });
    }

    /// The breakage commit of `candidates` (see [`crate::breakage::commit`]): apply them, renew
    /// dt for the particles now present, reorder at a canonical point, then set the fragments'
    /// offsets and check the invariants. Returns the number of particles broken.
    pub fn commit(&mut self, candidates: &mut [crate::breakage::commit::Candidate]) -> Result<usize, SimError> {
        use crate::breakage::commit::{self, Ctx, Env};
        let law = self.setup.breakage.as_ref().expect("a commit needs a breakage law");
        let env = Env { domain: self.setup.domain, table: &self.setup.table, materials: &self.setup.materials };
        let mut ctx = Ctx { state: &mut self.state, pairs: &mut self.pairs, external: &self.external, setup: env };
        let applied = commit::apply(&mut ctx, law, candidates)?;
        if applied.broken == 0 {
            return Ok(0);
        }
        let old_dt = self.state.dt;
        let p = &self.state.particles;
        // With no particle left (all crushed to fines) the step stays as it was.
        self.state.dt = Some(self.setup.dt_for(&p.radius, &p.material)).filter(|dt| dt.is_finite()).unwrap_or(old_dt);
        commit::rebook_dt(&mut self.state, old_dt, &applied);
        self.canonicalize()?;
        let env = Env { domain: self.setup.domain, table: &self.setup.table, materials: &self.setup.materials };
        let mut ctx = Ctx { state: &mut self.state, pairs: &mut self.pairs, external: &self.external, setup: env };
        commit::finish(&mut ctx, &applied)
    }

    /// End of a strike cycle: doomed particles still waiting are replaced now (their ball
    /// contact cannot stop loading after the cycle), and the ball's energy out is taken now if
    /// it is still in play.
    pub fn end_cycle(&mut self) -> Result<(), SimError> {
        if !self.state.doomed.is_empty() {
            let mut candidates = Vec::new();
            self.ready_doomed(true, &mut candidates);
            self.commit(&mut candidates)?;
        }
        if !self.state.stats.ball_left {
            self.state.stats.ball_energy_out = self.state.ball.map_or(0.0, |b| b.kinetic_energy());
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
        // A ball still in play (resting on the bed at the cycle's end) leaves it now, with the
        // elastic energy of its contacts; its booked opening kick will not happen.
        let old = self.state.ball.expect("a scene with [ball] has a ball");
        if old.active {
            let (n, t) = self.ball_contact_energy(&old);
            let floor = crate::energy::ball_floor_parts(&old, &self.setup.table, &self.setup.domain);
            let l = &mut self.state.ledger;
            l.ball_removed += old.kinetic_energy() - old.mass * self.setup.domain.gravity.dot(old.position)
                + n
                + t
                + floor.0
                + floor.1;
            l.spring_released += t + floor.1;
            l.work_damping -= old.open_work.x;
            l.work_tangential -= old.open_work.y;
            l.work_rolling -= old.open_work.z;
        }
        let p = &self.state.particles;
        let ball = self.state.ball.as_mut().expect("a scene with [ball] has a ball");
        let raised = strike::place(ball, x, y, top, cfg.impact_speed, g, p, &self.setup.domain);
        self.state.cycle_start = self.state.time;
        self.state.in_cycle = true;
        self.state.events.clear();
        ball.open_work = DVec3::ZERO;
        self.state.ledger.ball_added +=
            ball.kinetic_energy() - ball.mass * self.setup.domain.gravity.dot(ball.position);
        self.state.stats =
            crate::state::Stats { ball_energy_in: ball.kinetic_energy(), ball_raised: raised, ..Default::default() };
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
    /// (translation + rotation), gravitational potential `−m g·x` (z above the floor), and the
    /// elastic energy of every touching contact (Hertz normal of the force-bearing overlap
    /// δ − offset plus the tangential spring `½ k_t |ξ|²`; see
    /// [`crate::energy::spring_energy`]): particle pairs, the floor and the ball.
    pub fn total_energy(&self) -> f64 {
        self.energy_parts().total()
    }

    /// The parts of [`Simulation::total_energy`].
    pub fn energy_parts(&self) -> crate::energy::EnergyParts {
        use crate::energy::spring_parts;
        let p = &self.state.particles;
        let (domain, table) = (&self.setup.domain, &self.setup.table);
        let mut e = crate::energy::EnergyParts { kinetic: p.kinetic_energy(), ..Default::default() };
        let mut add = |(n, t): (f64, f64)| {
            e.normal += n;
            e.tangential += t;
        };
        let ball = self.state.ball.filter(|b| b.active);
        if let Some(b) = ball {
            add(crate::energy::ball_floor_parts(&b, table, domain));
        }
        // Geometric overlaps count whether or not a contact has been evaluated yet (spheres
        // that start overlapping hold energy before their first step).
        for k in 0..p.len() {
            add(crate::energy::floor_spring_parts(p, k, table, domain));
        }
        if let Some(b) = ball {
            add(self.ball_contact_energy(&b));
        }
        for s in 0..self.pairs.len() {
            let (a, b) = (self.pairs.i[s] as usize, self.pairs.j[s] as usize);
            let sum = p.radius[a] + p.radius[b];
            let delta = sum - domain.separation(p.position[a], p.position[b]).length() - self.pairs.offset[s];
            let params = table.get(p.material[a], p.material[b]);
            add(spring_parts(params, p.radius[a] * p.radius[b] / sum, delta, self.pairs.xi[s]));
        }
        e.potential = -(0..p.len()).map(|k| p.mass[k] * domain.gravity.dot(p.position[k])).sum::<f64>();
        if let Some(b) = ball {
            e.kinetic += b.kinetic_energy();
            e.potential -= b.mass * domain.gravity.dot(b.position);
        }
        e
    }

    /// Elastic energy of particle k's contacts (J); see [`crate::energy::contact_energy`].
    pub fn contact_energy(&self, k: usize) -> f64 {
        let (p, setup) = (&self.state.particles, &self.setup);
        crate::energy::contact_energy(p, &self.pairs, self.state.ball, &setup.table, &setup.domain, k)
    }

    /// Elastic energy (normal, tangential) of the ball's contacts with particles (J).
    fn ball_contact_energy(&self, b: &crate::state::Ball) -> (f64, f64) {
        let p = &self.state.particles;
        (0..p.len()).filter(|&k| p.ball_touch[k] != 0).fold((0.0, 0.0), |e, k| {
            let (n, t) = crate::energy::ball_spring_parts(b, p, k, &self.setup.table, &self.setup.domain);
            (e.0 + n, e.1 + t)
        })
    }

    /// Start the energy ledger now (when the bed has settled).
    pub fn start_ledger(&mut self) {
        let e = self.energy_parts();
        self.state.ledger =
            crate::state::Ledger { started: true, e0: e.total(), spring0: e.tangential, ..Default::default() };
    }

    /// The ledger's dissipated energies (J): normal damping, tangential (friction and
    /// damping, the springs' stored energy taken out), rolling.
    pub fn dissipated(&self, now: &crate::energy::EnergyParts) -> (f64, f64, f64) {
        let l = &self.state.ledger;
        (-l.work_damping, -l.work_tangential - now.tangential + l.spring0 - l.spring_released, -l.work_rolling)
    }

    /// The ledger's residual (J); see [`crate::state::Ledger`].
    pub fn energy_residual(&self) -> f64 {
        self.residual_of(&self.energy_parts())
    }

    /// The ledger's residual for the current energy `now` (J).
    pub fn residual_of(&self, now: &crate::energy::EnergyParts) -> f64 {
        let l = &self.state.ledger;
        let (d_n, d_t, d_r) = self.dissipated(now);
        now.total() + d_n + d_t + d_r + l.fines + l.sink + l.crush - l.injected - l.ball_added + l.ball_removed - l.e0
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
        let sim = Simulation::restore(setup, ck.state, &ck.history, threads)?;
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
            ball_search: strike::BallSearch::default(),
            new_contacts: Vec::new(),
            pool,
            threads,
            summaries: Vec::new(),
            step_deepest: 0.0,
            speed_limit: 0.0,
            guard_tripped: None,
            last_summary: forces::PassSummary::default(),
        };
        sim.speed_limit =
            sim.setup.scene.ball.as_ref().map_or(SPEED_LIMIT, |b| SPEED_LIMIT_FACTOR * b.impact_speed.max(1e-3));
        sim.rebuild()?;
        Ok(sim)
    }
}
