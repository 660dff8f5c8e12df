//! Elastic energy of contacts, for the energy ledger and the breakage's fracture sink: one
//! Hertz + tangential-spring formula ([`spring_parts`]) applied to particle pairs, the floor
//! and the ball.

use crate::contact::geometry::bearing_overlap;
use crate::contact::{spring_parts, PairTable};
use crate::domain::Domain;
use crate::neighbor::PairList;
use crate::state::{Ball, Particles, State};

/// Elastic energy (normal, tangential) of the ball's floor contact (J).
pub fn ball_floor_parts(b: &Ball, table: &PairTable, domain: &Domain) -> (f64, f64) {
    match (domain.floor, b.floor_touch) {
        (Some(fm), 1) => spring_parts(table.get(b.material, fm), b.radius, b.radius - b.position.z, b.floor_xi),
        _ => (0.0, 0.0),
    }
}

/// The current energy (J), by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyParts {
    /// Translation + rotation, particles and the ball in play.
    pub kinetic: f64,
    /// Gravitational, `−m g·x` (z above the floor).
    pub potential: f64,
    /// Hertz energy of the contacts' force-bearing overlaps.
    pub normal: f64,
    /// Tangential springs, `½ k_t |ξ|²`.
    pub tangential: f64,
}

impl EnergyParts {
    /// Their sum (J).
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.normal + self.tangential
    }
}

/// Elastic energy of particle k's contacts (J): for each contact with a force-bearing
/// overlap δ − offset > 0, the Hertz energy `(8/15) E* √R* δ^{5/2}` plus the tangential
/// spring's `½ k_t |ξ|²` with `k_t = 8 G* √(R* δ)`; pairs, the floor and the ball. This is what
/// the breakage releases (the fracture sink, `released_energy`). As (normal, tangential).
///
/// Contacts with the particles `gone(j)` says are already removed are left out: a commit that
/// removes several touching particles books each shared contact once.
pub fn contact_energy_parts_except(
    state: &State,
    pairs: &PairList,
    table: &PairTable,
    domain: &Domain,
    k: usize,
    gone: &dyn Fn(usize) -> bool,
) -> (f64, f64) {
    let (p, c, ball) = (&state.particles, &state.contacts, state.ball);
    let mut u = (0.0, 0.0);
    let mut add = |(n, t): (f64, f64)| {
        u.0 += n;
        u.1 += t;
    };
    for (slot, k_is_i) in pairs.each_slot_of(k) {
        let j = if k_is_i { c.j[slot] } else { c.i[slot] } as usize;
        if gone(j) {
            continue;
        }
        let sum = p.radius[k] + p.radius[j];
        let d = domain.separation(p.position[k], p.position[j]);
        let delta = bearing_overlap(p.radius[k], p.radius[j], d, c.offset[slot]);
        if c.touch[slot] != 0 {
            add(spring_parts(
                table.get(p.material[k], p.material[j]),
                p.radius[k] * p.radius[j] / sum,
                delta,
                c.xi[slot],
            ));
        }
    }
    if p.floor_touch[k] != 0 {
        add(floor_spring_parts(p, k, table, domain));
    }
    if let Some(b) = ball.filter(|b| b.active && p.ball_touch[k] != 0) {
        add(ball_spring_parts(&b, p, k, table, domain));
    }
    u
}

/// [`spring_parts`] of particle k's floor contact (force-bearing overlap r − z − floor offset);
/// zeros without a floor.
pub fn floor_spring_parts(p: &Particles, k: usize, table: &PairTable, domain: &Domain) -> (f64, f64) {
    match domain.floor {
        Some(fm) => {
            let delta = p.radius[k] - p.position[k].z - p.floor_offset[k];
            spring_parts(table.get(p.material[k], fm), p.radius[k], delta, p.floor_xi[k])
        }
        None => (0.0, 0.0),
    }
}

/// [`spring_parts`] of particle k's contact with the ball (force-bearing overlap δ − ball offset).
pub fn ball_spring_parts(b: &Ball, p: &Particles, k: usize, table: &PairTable, domain: &Domain) -> (f64, f64) {
    let r_eff = p.radius[k] * b.radius / (p.radius[k] + b.radius);
    let delta = b.overlap_with(p, k, domain) - p.ball_offset[k];
    spring_parts(table.get(p.material[k], b.material), r_eff, delta, p.ball_xi[k])
}
