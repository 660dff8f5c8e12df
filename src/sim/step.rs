//! One step, as its stages run: [`Simulation::advance`] (stages 1–5, the dynamics) and
//! [`Simulation::end_step`] (stages 6–7: the strike events and the breakage commit).

use super::{reference, Advanced, Simulation};
use crate::domain::Domain;
use crate::error::SimError;
use crate::forces::{self, ExternalSum, ParticlePassCtx};
use crate::integrate::KickParts;
use crate::neighbor::PairList;
use crate::scene::ReplaceAt;
use crate::setup::Setup;
use crate::state::State;
use crate::strike::{self, BallSearch};
use std::time::Instant;

impl Simulation {
    /// Advance one step: [`Simulation::advance`] (the dynamics), then
    /// [`Simulation::end_step`] (events and the breakage commit).
    pub fn step(&mut self) -> Result<(), SimError> {
        let advanced = self.advance()?;
        let t = Instant::now();
        let r = self.end_step(advanced);
        self.times.end_step += t.elapsed().as_secs_f64();
        r
    }

    /// The dynamics of one step, stage by stage (each a function below): 1. kick and drift;
    /// 2. neighbour update; 3. pair pass; 4. ball contacts; 5. particle sums (with the floor
    /// contacts) and the closing kick. What it found goes to [`Simulation::end_step`].
    pub fn advance(&mut self) -> Result<Advanced, SimError> {
        let skin = self.skin();
        let mut openings = std::mem::take(&mut self.spare_openings);
        openings.clear();
        let Simulation {
            pool, team, pairs, state, setup, external, summaries, ball_search, times, mover_chunks, ..
        } = self;
        let dt = state.dt;
        let (summary, deep_pairs, deep_ball) = on_team(pool, team, || -> Result<_, SimError> {
            let mut clock = Clock::start();
            let movers = kick_drift(state, pairs, setup, dt, mover_chunks);
            times.kick_drift += clock.lap();
            let builds = pairs.builds();
            update_neighbours(pairs, state, &setup.domain, skin, dt, movers)?;
            let t = clock.lap();
            times.neighbours += t;
            if pairs.builds() > builds {
                times.full_builds += t;
            }
            let deep_pairs = pair_pass(pairs, state, setup, dt);
            times.pair_pass += clock.lap();
            let ball = ball_contacts(state, pairs, ball_search, external, &mut openings, setup, dt);
            times.ball += clock.lap();
            let summary = particle_sums(state, pairs, external, summaries, ball, setup, dt);
            times.particle_pass += clock.lap();
            Ok((summary, deep_pairs, ball.map_or(0.0, |b| b.deepest)))
        })?;
        let ledger = &mut state.ledger;
        ledger.work_damping += summary.work.damping;
        ledger.work_tangential += summary.work.tangential;
        ledger.work_rolling += summary.work.rolling;
        let deepest = deep_pairs.max(summary.deepest).max(deep_ball);
        state.stats.max_overlap_ratio = state.stats.max_overlap_ratio.max(deepest);
        state.time += dt;
        state.step += 1;
        Ok(Advanced { openings, deepest, summary })
    }

    /// Stages 3–5 alone on the current positions and pair list: pair pass, ball contacts,
    /// particle sums with the closing kick. The force loop, for benches: it changes velocities
    /// and contact histories as a step would, but not positions or the clock.
    pub fn force_loop(&mut self) {
        let Simulation { pool, team, pairs, state, setup, external, spare_openings, summaries, ball_search, .. } = self;
        let (dt, new_contacts) = (state.dt, spare_openings);
        on_team(pool, team, || {
            pair_pass(pairs, state, setup, dt);
            let ball = ball_contacts(state, pairs, ball_search, external, new_contacts, setup, dt);
            particle_sums(state, pairs, external, summaries, ball, setup, dt);
        });
        new_contacts.clear();
    }

    /// The end of a step, stages 6 and 7: record the step's strike events; decide their breakage (doom them,
    /// in peak mode); replace doomed particles whose ball overlap stopped growing; commit.
    pub fn end_step(&mut self, advanced: Advanced) -> Result<(), SimError> {
        let r = self.end_step_of(&advanced);
        // The openings' buffer serves the next step.
        self.spare_openings = advanced.openings;
        r
    }

    fn end_step_of(&mut self, advanced: &Advanced) -> Result<(), SimError> {
        use crate::breakage::commit::{Candidate, Origin};
        let peak = self.setup.replace_at == ReplaceAt::Peak && self.setup.breakage.is_some();
        let mut candidates = Vec::with_capacity(advanced.openings.len());
        let mut strikes = Vec::new();
        self.note_bed_contacts(&advanced.openings);
        for op in &advanced.openings {
            let (k, v_n) = (op.index, op.normal_speed);
            let p = &self.state.particles;
            let w_m = 0.5 * v_n * v_n;
            let cand = Candidate { index: k, id: p.id[k], w_m, origin: Origin::Strike(self.state.events.len()) };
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
            let c = &self.state.contacts;
            for s in 0..c.len() {
                let v_n = self.pairs.opened[s];
                if v_n > 0.0 {
                    for k in [c.i[s] as usize, c.j[s] as usize] {
                        if doomed.iter().any(|d| d.id == p.id[k]) {
                            continue; // already decided
                        }
                        let w_m = 0.5 * v_n * v_n;
                        candidates.push(Candidate { index: k, id: p.id[k], w_m, origin: Origin::Contact });
                    }
                }
            }
        }
        if self.setup.breakage.is_none() {
            return self.guard(&advanced.summary);
        }
        if peak && !self.state.doomed.is_empty() {
            self.ready_doomed(false, &mut candidates);
        }
        if advanced.deepest > 1.0 {
            self.crush_scan(&mut candidates);
        }
        if peak && !strikes.is_empty() {
            self.doom(strikes);
        }
        if !candidates.is_empty() {
            self.commit(&mut candidates)?;
        }
        self.guard(&advanced.summary)
    }
}

/// Run a step's stages `f` on one of the pool's threads (in place when already on one) with
/// the simulation's team installed for their chunked loops.
fn on_team<R: Send>(pool: &rayon::ThreadPool, team: &crate::team::Team, f: impl FnOnce() -> R + Send) -> R {
    pool.install(|| crate::team::install(team, f))
}

/// Wall time between laps.
struct Clock(Instant);

impl Clock {
    fn start() -> Clock {
        Clock(Instant::now())
    }

    /// Seconds since the last lap (or the start).
    fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let t = (now - self.0).as_secs_f64();
        self.0 = now;
        t
    }
}

/// Stage 1: opening half-kick and drift of the particles and of the ball in play. Returns the
/// spheres that left their pair-list margin (found as they drift).
fn kick_drift(
    state: &mut State,
    pairs: &mut PairList,
    setup: &Setup,
    dt: f64,
    scratch: &mut Vec<Vec<u32>>,
) -> Vec<u32> {
    let mut movers = pairs.take_movers();
    let (n, domain) = (state.particles.len(), &setup.domain);
    let pairs = &*pairs;
    let moved = |k, x| pairs.moved(k, x, n, domain);
    crate::integrate::kick_drift(&mut state.particles, domain, dt, moved, &mut movers, scratch);
    if let Some(ball) = state.ball.as_mut().filter(|b| b.active) {
        state.ledger.ball_added += strike::kick_drift(ball, &setup.domain, dt);
    }
    movers
}

/// Stage 2: bring the pair list up to date (nothing, a partial update or a full build); each
/// sphere's margin covers [`super::MARGIN_STEPS`] steps of its speed, at least `skin`, and a
/// sphere in flight is listed about a point ahead on its path ([`reference`]).
fn update_neighbours(
    pairs: &mut PairList,
    state: &mut State,
    domain: &Domain,
    skin: f64,
    dt: f64,
    movers: Vec<u32>,
) -> Result<(), SimError> {
    let p = &state.particles;
    let (x, v, r, on_floor) = (&p.position, &p.velocity, &p.radius, &p.floor_touch);
    let refer = |k: usize, touching: bool| {
        let free = !touching && on_floor[k] == 0;
        reference(x[k], v[k], r[k], free, domain, skin, dt)
    };
    pairs.update_found(&mut state.contacts, x, r, refer, domain, movers)
}

/// Stage 3: every listed pair's contact, in parallel. Returns the deepest overlap ratio.
fn pair_pass(pairs: &mut PairList, state: &mut State, setup: &Setup, dt: f64) -> f64 {
    let (p, c) = (&state.particles, &mut state.contacts);
    forces::pair_pass(p, c, pairs, &setup.table, &setup.domain, setup.switches(), dt)
}

/// What the ball's contacts gave this step.
#[derive(Clone, Copy)]
struct BallStep {
    /// Deepest ball–particle overlap over the particle's radius.
    deepest: f64,
    /// Particles touching the ball.
    touching: usize,
    /// The non-conservative parts of its force and torque.
    parts: KickParts,
}

/// Stage 4: the ball's contacts with the particles near it and with the floor, when it is in
/// play: its force and torque, the particles' `external` sums, and the strike events.
fn ball_contacts(
    state: &mut State,
    pairs: &PairList,
    search: &mut BallSearch,
    external: &mut Vec<ExternalSum>,
    events: &mut Vec<strike::Opening>,
    setup: &Setup,
    dt: f64,
) -> Option<BallStep> {
    let ball = state.ball.as_mut().filter(|b| b.active)?;
    let p = &mut state.particles;
    if external.len() != p.len() {
        // Cleared at every rebuild; sized here, so scenes without a ball never hold it.
        external.resize(p.len(), ExternalSum::default());
    }
    let (table, domain, features) = (&setup.table, &setup.domain, setup.features);
    let (deepest, touching, parts) =
        strike::contacts(ball, p, pairs, search, external, table, domain, features, dt, events);
    Some(BallStep { deepest, touching, parts })
}

/// Stage 5: per particle, the sums of its contacts, the floor, the ball's sum and gravity, the
/// rolling limiter and the closing half-kick; then the ball's closing kick. Books the kicks'
/// work, and the ball's energy when it leaves play.
fn particle_sums(
    state: &mut State,
    pairs: &PairList,
    external: &[ExternalSum],
    summaries: &mut Vec<forces::PassSummary>,
    ball: Option<BallStep>,
    setup: &Setup,
    dt: f64,
) -> forces::PassSummary {
    let domain = &setup.domain;
    let ctx = ParticlePassCtx {
        table: &setup.table,
        contacts: &state.contacts,
        domain,
        switches: setup.switches(),
        dt,
        external: ball.map(|_| external),
    };
    let mut summary = forces::particle_pass(&mut state.particles, pairs, &ctx, summaries);
    if let (Some(b), Some(ball)) = (ball, state.ball.as_mut().filter(|b| b.active)) {
        state.ledger.ball_added += strike::hold_work_close(ball, dt);
        summary.work += strike::kick_close(ball, b.touching, dt, &b.parts);
        if !ball.active {
            // It leaves play with its energy, including a floor contact's (a ball that struck
            // the floor through a gap in the bed may leave while pressed in).
            state.stats.ball_left = true;
            state.stats.ball_energy_out = ball.kinetic_energy();
            let floor = crate::energy::ball_floor_parts(ball, &setup.table, domain);
            state.ledger.ball_leaves(ball, domain.gravity, &[floor]);
        }
    }
    summary
}
