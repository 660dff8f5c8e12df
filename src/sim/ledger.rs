//! The energy ledger of a simulation: the current energy by kind, the dissipated energies and
//! the residual (see [`crate::state::Ledger`]).

use super::Simulation;
use crate::contact::geometry::bearing_overlap;

impl Simulation {
    /// Total mechanical energy of the particles and the ball in play (J): kinetic
    /// (translation + rotation), gravitational potential `−m g·x` (z above the floor), and the
    /// elastic energy of every touching contact (Hertz normal of the force-bearing overlap
    /// δ − offset plus the tangential spring `½ k_t |ξ|²`; see
    /// [`crate::contact::spring_parts`]): particle pairs, the floor and the ball.
    pub fn total_energy(&self) -> f64 {
        self.energy_parts().total()
    }

    /// The parts of [`Simulation::total_energy`].
    pub fn energy_parts(&self) -> crate::energy::EnergyParts {
        use crate::contact::spring_parts;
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
        let c = &self.state.contacts;
        for s in 0..c.len() {
            let (a, b) = (c.i[s] as usize, c.j[s] as usize);
            let sum = p.radius[a] + p.radius[b];
            let d = domain.separation(p.position[a], p.position[b]);
            let delta = bearing_overlap(p.radius[a], p.radius[b], d, c.offset[s]);
            let params = table.get(p.material[a], p.material[b]);
            add(spring_parts(params, p.radius[a] * p.radius[b] / sum, delta, c.xi[s]));
        }
        e.potential = -(0..p.len()).map(|k| p.mass[k] * domain.gravity.dot(p.position[k])).sum::<f64>();
        if let Some(b) = ball {
            e.kinetic += b.kinetic_energy();
            e.potential -= b.mass * domain.gravity.dot(b.position);
        }
        e
    }

    /// Elastic energy of particle k's contacts (J); see [`crate::energy::contact_energy_parts_except`].
    pub fn contact_energy(&self, k: usize) -> f64 {
        let (s, setup) = (&self.state, &self.setup);
        let (n, t) =
            crate::energy::contact_energy_parts_except(s, &self.pairs, &setup.table, &setup.domain, k, &|_| false);
        n + t
    }

    /// Elastic energy (normal, tangential) of the ball's contacts with particles (J).
    pub(super) fn ball_contact_energy(&self, b: &crate::state::Ball) -> (f64, f64) {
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
}
