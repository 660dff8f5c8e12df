//! The strike cycle: placing the ball, doomed spheres waiting for peak compression, crushed
//! spheres, the cycle's end; and what the cycle reports (spheres in flight, speeds).

use super::Simulation;
use crate::breakage::commit::{Candidate, Origin};
use crate::contact::geometry::bearing_overlap;
use crate::error::SimError;
use crate::strike;
use glam::DVec3;

impl Simulation {
    /// Spheres pressed deeper than their own radius this step (docs/physics.md, "Breakage"), found by a serial
    /// scan of the contacts (only in steps whose deepest overlap ratio exceeds 1). Counts the
    /// engulfed spheres; with `breakage.crush`, makes the breakable ones crush candidates: a
    /// doomed one is replaced as its strike event decided, a larger one breaks with S = 1 and
    /// W_m = its contacts' elastic energy per kg, one of the smallest class becomes fines.
    pub(super) fn crush_scan(&mut self, candidates: &mut Vec<Candidate>) {
        let p = &self.state.particles;
        let domain = &self.setup.domain;
        let mut deep = vec![false; p.len()];
        let c = &self.state.contacts;
        for s in 0..c.len() {
            if c.touch[s] == 0 {
                continue;
            }
            let (a, b) = (c.i[s] as usize, c.j[s] as usize);
            let d = domain.separation(p.position[a], p.position[b]);
            let delta = bearing_overlap(p.radius[a], p.radius[b], d, c.offset[s]);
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
                if !c.decided() {
                    c.origin = Origin::Crushed(c.event());
                    c.w_m = self.contact_energy(k) / p.mass[k];
                }
                continue;
            }
            if let Some(n) = self.state.doomed.iter().position(|d| d.id == id) {
                let d = self.state.doomed.remove(n);
                let origin = Origin::Doomed(Some(d.event as usize));
                candidates.push(Candidate { index: k, id, w_m: d.w_m, origin });
                continue;
            }
            let w_m = if law.can_break(2.0 * p.radius[k]) { self.contact_energy(k) / p.mass[k] } else { 0.0 };
            candidates.push(Candidate { index: k, id, w_m, origin: Origin::Crushed(None) });
        }
    }

    /// Decide the breakage of this step's strike events (one draw each, in particle-id
    /// order, as the commit would) and doom those that break (peak mode).
    pub(super) fn doom(&mut self, mut strikes: Vec<(Candidate, f64)>) {
        let law = self.setup.breakage.as_ref().expect("peak mode has a breakage law");
        strikes.sort_by_key(|(c, _)| c.id);
        for (c, delta) in strikes {
            let p = &self.state.particles;
            let d = 2.0 * p.radius[c.index];
            if !self.setup.materials[p.material[c.index] as usize].breakable || !law.can_break(d) {
                continue;
            }
            let u = p.strength[c.index];
            if crate::breakage::commit::draws_break(law, &mut self.state.rng, d, u, c.w_m) {
                let event = c.event().expect("a strike event") as u64;
                self.state.doomed.push(crate::state::Doomed { id: c.id, w_m: c.w_m, event, delta });
            }
        }
    }

    /// Doomed particles ready to be replaced become decided candidates: those whose ball
    /// contact closed (or the ball left play), or whose geometric ball overlap did not grow
    /// over this step (peak compression passed), or all of them with `all`.
    pub(super) fn ready_doomed(&mut self, all: bool, candidates: &mut Vec<Candidate>) {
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
                let origin = Origin::Doomed(Some(d.event as usize));
                candidates.push(Candidate { index: k, id: d.id, w_m: d.w_m, origin });
            }
            !ready
        });
    }

    /// End of a strike cycle: doomed particles still waiting are replaced now (their ball
    /// contact cannot stop loading after the cycle), the ball's energy out is taken now if it is
    /// still in play, the energy residual is checked, and the strike is counted (the cycle is
    /// over: the next one starts with [`Simulation::start_cycle`]).
    pub fn end_cycle(&mut self) -> Result<(), SimError> {
        if !self.state.doomed.is_empty() {
            let mut candidates = Vec::new();
            self.ready_doomed(true, &mut candidates);
            self.commit(&mut candidates)?;
        }
        if !self.state.stats.ball_left {
            self.state.stats.ball_energy_out = self.state.ball.map_or(0.0, |b| b.kinetic_energy());
        }
        self.check_residual()?;
        self.state.impact += 1;
        self.state.in_cycle = false;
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
        let bed = crate::bed::members(p, &self.state.contacts, &self.setup.domain);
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
            let contacts = self.ball_contact_energy(&old);
            let floor = crate::energy::ball_floor_parts(&old, &self.setup.table, &self.setup.domain);
            let l = &mut self.state.ledger;
            l.ball_leaves(&old, self.setup.domain.gravity, &[contacts, floor]);
            l.work_damping -= old.open_work.x;
            l.work_tangential -= old.open_work.y;
            l.work_rolling -= old.open_work.z;
        }
        let p = &self.state.particles;
        let ball = self.state.ball.as_mut().expect("a scene with [ball] has a ball");
        let at_bed = cfg.start == crate::scene::BallStart::AtBed;
        let placed = strike::place(ball, x, y, &bed, cfg.impact_speed, g, p, &self.setup.domain, at_bed);
        if at_bed {
            for (k, overlap) in strike::overlapped_at_start(ball, p, &self.setup.domain) {
                let q = &mut self.state.particles;
                (q.ball_touch[k], q.ball_offset[k], q.ball_xi[k]) = (1, overlap, DVec3::ZERO);
            }
        }
        let (p, ball) = (&self.state.particles, self.state.ball.as_mut().expect("a scene with [ball] has a ball"));
        self.state.cycle_start = self.state.time;
        self.state.in_cycle = true;
        self.state.events.clear();
        ball.open_work = DVec3::ZERO;
        self.state.ledger.ball_added +=
            ball.kinetic_energy() - ball.mass * self.setup.domain.gravity.dot(ball.position);
        self.state.stats = crate::state::Stats {
            ball_energy_in: ball.kinetic_energy(),
            ball_raised: placed.raised,
            bed_top: crate::bed::top(p, &bed),
            ball_speed_at_bed: -1.0,
            flier_mass_share: crate::bed::flier_mass_share(p, &bed),
            ball_held: placed.held as u64,
            ..Default::default()
        };
        self.state.losses = Default::default();
        self.state.bed = crate::bed::ids(p, &bed);
        Ok(())
    }

    /// Particles outside the bed ([`crate::bed::members`]): in flight, or resting on the
    /// ball or on other fliers.
    pub fn airborne(&self) -> usize {
        crate::bed::members(&self.state.particles, &self.state.contacts, &self.setup.domain)
            .iter()
            .filter(|&&b| !b)
            .count()
    }

    /// Record this step's ball openings for the strike speed at the bed: the first opening on
    /// a bed sphere gives `ball_speed_at_bed`; openings on other spheres before it are
    /// `flier_strikes`.
    pub(super) fn note_bed_contacts(&mut self, openings: &[strike::Opening]) {
        if self.state.stats.ball_speed_at_bed >= 0.0 || openings.is_empty() {
            return;
        }
        let Some(ball) = self.state.ball else { return };
        let p = &self.state.particles;
        let mut ids: Vec<u64> = openings.iter().map(|op| p.id[op.index]).collect();
        ids.sort_unstable();
        let on_bed = ids.iter().filter(|id| self.state.bed.binary_search(id).is_ok()).count();
        if on_bed > 0 {
            self.state.stats.ball_speed_at_bed = ball.velocity.length();
            self.state.stats.ball_energy_at_bed = ball.kinetic_energy();
        } else {
            self.state.stats.flier_strikes += ids.len() as u64;
        }
    }

    /// Largest particle speed |v| (m/s), ball excluded.
    pub fn max_speed(&self) -> f64 {
        self.state.particles.velocity.iter().map(|v| v.length()).fold(0.0, f64::max)
    }
}
