//! The ball and its strike cycle (docs/physics.md, "The bed and the strike speed").
//!
//! At each cycle's start the ball is placed at the centre or a random x, y, with its lowest
//! point [`GAP`] above the first bed sphere on its vertical path ([`crate::bed`]: the spheres
//! the floor carries through force-bearing contacts), raised if it would overlap a flier, with
//! no spin and the downward speed that gives exactly `impact_speed` when it reaches that bed
//! sphere; a ball that must start higher than V²/2g is held ([`place`]).
//!
//! A *strike event* is the opening of a ball–particle contact while the ball descends (before
//! its vertical velocity first turns upward in the cycle). Once the ball rises and touches no
//! particle it leaves the game until the next cycle, so it never strikes twice.
//!
//! The ball touches particles through per-particle wall-like contacts (`ball_xi`,
//! `ball_touch` in the particle store). Its candidates come from the pair list's grid
//! ([`BallSearch`], [`crate::neighbor::PairList::near`]), not from a scan of all N, and its
//! force is summed over them in index order, so it is deterministic and the same as a sum over
//! every particle.

use crate::contact::geometry::Body;
use crate::contact::history::{advance, History, Phase};
use crate::contact::rolling;
use crate::contact::{evaluate_with, Features, Geometry, PairTable};
use crate::domain::Domain;
use crate::forces::ExternalSum;
use crate::integrate::{close_kick, open_kick_drift, KickParts, Load, Work};
use crate::neighbor::PairList;
use crate::state::{Ball, Particles};
use glam::DVec3;

/// Gap between the ball's lowest point and the bed top at a cycle's start (m).
pub const GAP: f64 = 1.0e-3;

/// The ball's own skin, as a fraction of its radius: its candidates are searched again once it
/// has moved this far (or the pair list has changed).
pub const BALL_SKIN: f64 = 0.05;

/// Workspace of the ball's contact search: the candidates near the ball, and the particles
/// whose ball contact state (touch flag, spring, offset or contact sum) may be nonzero. Every
/// particle outside `touched` has a zero ball state, so visiting the candidates and `touched`
/// does what a pass over all particles would.
#[derive(Debug, Clone, Default)]
pub struct BallSearch {
    near: Vec<u32>,
    touched: Vec<u32>,
    list: Vec<u32>,
    /// Ball position, pair-list builds and updates at the last search.
    anchor: Option<(DVec3, u64, u64)>,
}

impl BallSearch {
    /// After the particles changed (reorder, commit, restore): find the particles with a ball
    /// state again (O(N), as the rebuild that comes with it) and search anew.
    pub fn reset(&mut self, p: &Particles) {
        self.touched.clear();
        self.touched.extend((0..p.len() as u32).filter(|&k| {
            let k = k as usize;
            p.ball_touch[k] != 0 || p.ball_offset[k] != 0.0 || p.ball_xi[k] != DVec3::ZERO
        }));
        self.anchor = None;
    }

    /// Particles visited at the last step (candidates near the ball and those with a ball
    /// state), for diagnostics and benches.
    pub fn visited(&self) -> usize {
        self.list.len()
    }

    /// The particles to visit this step, sorted: the candidates within reach of the ball (a new
    /// grid search when the ball has moved more than its skin or the pair list has changed)
    /// and those with a ball state.
    pub fn visit(&mut self, ball: &Ball, pairs: &PairList, domain: &Domain) -> &[u32] {
        let skin = BALL_SKIN * ball.radius;
        let stale = self.anchor.is_none_or(|(x, b, u)| {
            b != pairs.builds() || u != pairs.updates() || domain.separation(ball.position, x).length() > skin
        });
        if stale {
            pairs.near(ball.position, ball.radius, skin, domain, &mut self.near);
            self.anchor = Some((ball.position, pairs.builds(), pairs.updates()));
        }
        // Both lists are sorted and free of repeats: merge them.
        self.list.clear();
        let (a, b) = (&self.near, &self.touched);
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            let (x, y) = (a[i], b[j]);
            self.list.push(x.min(y));
            i += (x <= y) as usize;
            j += (y <= x) as usize;
        }
        self.list.extend_from_slice(&a[i..]);
        self.list.extend_from_slice(&b[j..]);
        &self.list
    }
}

/// A ball–particle contact that opened while the ball descends: a strike event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Opening {
    /// Particle index.
    pub index: usize,
    /// V_n = |(v_ball − v_p)·n| (m/s).
    pub normal_speed: f64,
    /// Geometric overlap δ at the opening step (m).
    pub delta: f64,
}

/// Where and how the ball was placed for a cycle ([`place`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Height it was raised by beyond the gap to clear spheres in flight (m).
    pub raised: f64,
    /// It is held: free fall from its start could not give `impact_speed` at the bed.
    pub held: bool,
}

/// Height of the ball's centre (radius `radius`, at x, y) when, coming down vertically, it
/// first touches a bed sphere; the floor (`radius`) if no bed sphere lies under it.
pub fn first_touch(radius: f64, x: f64, y: f64, p: &Particles, bed: &[bool], domain: &Domain) -> f64 {
    let centre = DVec3::new(x, y, 0.0);
    let mut z = radius;
    for k in (0..p.len()).filter(|&k| bed[k]) {
        let d = domain.separation(centre, p.position[k]);
        let reach = radius + p.radius[k];
        let rho2 = d.x * d.x + d.y * d.y;
        if rho2 < reach * reach {
            z = z.max(p.position[k].z + (reach * reach - rho2).sqrt());
        }
    }
    z
}

/// Place the ball for a new cycle at (x, y), its lowest point [`GAP`] (or V²/4g for a ball
/// too slow for that gap) above the point where,
/// coming down vertically, it first touches a bed sphere (`bed` flags the bed's spheres,
/// [`crate::bed::members`]), raised further if it would overlap any sphere there (spheres in
/// flight from the last strike): to the lowest height at which it overlaps none. Its
/// downward speed `v₀ = √(V² − 2 g h)`, with h its fall to that first touch, gives exactly
/// `impact_speed` there.
///
/// When the start must be higher than V²/2g above the first touch, free fall cannot give the
/// speed. The ball is then *held*: it moves down at the constant speed `v_h = √(V² − 2 g·GAP)`
/// as a body of unbounded mass (the fliers it meets bounce off it; it neither slows nor
/// spins; the work its holder does is booked as ball energy added), until its centre is the
/// gap above the first touch, where it is released into free fall and reaches the bed at
/// exactly `impact_speed`.
///
/// With `at_bed` (`ball.start = "at-bed"`) the ball is not raised: it starts the gap above
/// the first touch whatever flies there, and the caller gives the spheres it overlaps there
/// force-free offsets ([`overlapped_at_start`]).
#[allow(clippy::too_many_arguments)]
pub fn place(
    ball: &mut Ball,
    x: f64,
    y: f64,
    bed: &[bool],
    impact_speed: f64,
    g: f64,
    p: &Particles,
    domain: &Domain,
    at_bed: bool,
) -> Placement {
    let touch_z = first_touch(ball.radius, x, y, p, bed, domain);
    let v2 = impact_speed * impact_speed;
    // The gap, or half the fall that gives the speed when that is shorter (a slow ball).
    let gap = GAP.min(0.25 * v2 / g);
    let mut z = touch_z + gap;
    // Raise the ball just above every sphere it would overlap (not at the bed); repeat, as the
    // raised ball may meet spheres higher up (a few passes at most: each pass clears at least
    // one sphere).
    if !at_bed {
        loop {
            let centre = DVec3::new(x, y, z);
            let mut clear = z;
            for k in 0..p.len() {
                let d = domain.separation(centre, p.position[k]);
                let reach = ball.radius + p.radius[k];
                if d.length_squared() < reach * reach {
                    let rho2 = d.x * d.x + d.y * d.y;
                    let z_clear = p.position[k].z + (reach * reach - rho2).max(0.0).sqrt();
                    clear = clear.max(z_clear * (1.0 + 1e-12) + 1e-12);
                }
            }
            if clear == z {
                break;
            }
            z = clear;
        }
    }
    let raised = z - (touch_z + gap);
    ball.position = domain.wrap(DVec3::new(x, y, z));
    let fall = z - touch_z;
    let held = 2.0 * g * fall > v2;
    let (v0, hold_z) = if held {
        ((v2 - 2.0 * g * gap).max(0.0).sqrt(), touch_z + gap)
    } else {
        ((v2 - 2.0 * g * fall).max(0.0).sqrt(), 0.0)
    };
    ball.velocity = DVec3::new(0.0, 0.0, -v0);
    ball.hold_z = hold_z;
    ball.angular_velocity = DVec3::ZERO;
    ball.force = ball.mass * DVec3::new(0.0, 0.0, -g);
    ball.torque = DVec3::ZERO;
    ball.active = true;
    ball.descending = true;
    ball.floor_xi = DVec3::ZERO;
    ball.floor_touch = 0;
    Placement { raised, held }
}

/// The spheres a ball just placed overlaps, with their geometric overlaps (m), in index order
/// (`ball.start = "at-bed"`: they start touching it with that much force-free offset, as
/// fragments placed into a contact do, so the placement adds no energy).
pub fn overlapped_at_start(ball: &Ball, p: &Particles, domain: &Domain) -> Vec<(usize, f64)> {
    (0..p.len())
        .filter_map(|k| {
            let overlap = ball.radius + p.radius[k] - domain.separation(ball.position, p.position[k]).length();
            (overlap > 0.0).then_some((k, overlap))
        })
        .collect()
}

/// The ball's force and torque at the last evaluation, with its mass and inertia, for a kick.
fn load(ball: &Ball) -> Load {
    Load { force: ball.force, torque: ball.torque, mass: ball.mass, inertia: ball.inertia() }
}

/// Opening half-kick and drift of the ball ([`open_kick_drift`]). A held ball ([`place`])
/// only drifts at its velocity, and is released once its centre is down to `hold_z`.
/// Returns the work its holder did over the opening half-step (J; zero when free): the
/// holder's force cancels the ball's, `W = −F·v dt/2`.
pub fn kick_drift(ball: &mut Ball, domain: &Domain, dt: f64) -> f64 {
    if ball.hold_z > 0.0 {
        let work = -0.5 * dt * ball.force.dot(ball.velocity);
        ball.position = domain.wrap(ball.position + dt * ball.velocity);
        if ball.position.z <= ball.hold_z {
            ball.hold_z = 0.0;
        }
        return work;
    }
    let load = load(ball);
    open_kick_drift(&mut ball.position, &mut ball.velocity, &mut ball.angular_velocity, &load, domain, dt);
    0.0
}

/// Ball–particle (and ball–floor) contacts: fills `external` for the particle pass, records
/// strike events (contact openings while the ball descends), and sets the ball's force and
/// torque. Visits the particles `search` lists ([`BallSearch::visit`]), in index order.
/// Returns the deepest ball–particle overlap over the particle's radius and the number
/// of particles touching the ball.
#[allow(clippy::too_many_arguments)]
pub fn contacts(
    ball: &mut Ball,
    p: &mut Particles,
    pairs: &PairList,
    search: &mut BallSearch,
    external: &mut [ExternalSum],
    table: &PairTable,
    domain: &Domain,
    features: Features,
    dt: f64,
    events: &mut Vec<Opening>,
) -> (f64, usize, KickParts) {
    let bb = Body { radius: ball.radius, velocity: ball.velocity, angular_velocity: ball.angular_velocity };
    let mut force = ball.mass * domain.gravity;
    let mut torque = DVec3::ZERO;
    let mut parts = KickParts::default();
    let mut roll = 0.0;
    let mut deepest = 0.0f64;
    let mut touching = 0usize;
    search.visit(ball, pairs, domain);
    let BallSearch { list, touched, .. } = search;
    touched.clear();
    for &k in list.iter() {
        let k = k as usize;
        external[k] = ExternalSum::default();
        let d = domain.separation(p.position[k], ball.position);
        let bk = Body { radius: p.radius[k], velocity: p.velocity[k], angular_velocity: p.angular_velocity[k] };
        let mut geometry = Geometry::spheres(d, &bk, &bb);
        // The event records the geometric overlap, before any offset.
        let geometric = geometry.map(|g| g.delta);
        let h = History { xi: &mut p.ball_xi[k], offset: &mut p.ball_offset[k], touch: &mut p.ball_touch[k] };
        let (opened, phase) = advance(h, geometry.as_mut(), true);
        if let (Some(g), Some(delta)) = (&geometry, geometric) {
            if opened && ball.descending {
                events.push(Opening { index: k, normal_speed: g.v_c.dot(g.n).abs(), delta });
            }
            touching += 1;
            touched.push(k as u32);
        }
        // Resting: inside a fragment's rest overlap with the ball, no force and no spring.
        if let (Phase::Bearing, Some(g)) = (phase, &geometry) {
            let o = evaluate_with(features, table.get(p.material[k], ball.material), g, &mut p.ball_xi[k], dt);
            external[k] = ExternalSum {
                force: o.force,
                torque: p.radius[k] * o.n_cross_ft,
                rolling: p.radius[k] * o.rolling,
                damping: o.damping,
                tangential: o.tangential,
            };
            force -= o.force;
            parts.damping -= o.damping;
            parts.tangential -= o.tangential;
            torque += ball.radius * o.n_cross_ft;
            roll += ball.radius * o.rolling;
            deepest = deepest.max(g.delta / p.radius[k].min(ball.radius));
        }
    }
    if let Some(fm) = domain.floor {
        // The ball carries no sibling offset with the floor.
        let mut no_offset = 0.0;
        let h = History { xi: &mut ball.floor_xi, offset: &mut no_offset, touch: &mut ball.floor_touch };
        let mut geometry = Geometry::floor(ball.position.z, &bb);
        if let ((_, Phase::Bearing), Some(g)) = (advance(h, geometry.as_mut(), false), &geometry) {
            let o = evaluate_with(features, table.get(ball.material, fm), g, &mut ball.floor_xi, dt);
            force += o.force;
            parts.damping += o.damping;
            parts.tangential += o.tangential;
            torque += ball.radius * o.n_cross_ft;
            roll += ball.radius * o.rolling;
        }
    }
    parts.t_tang = torque;
    if roll > 0.0 {
        parts.t_roll = rolling::torque(roll, ball.angular_velocity, torque, ball.inertia(), dt);
        torque += parts.t_roll;
    }
    ball.force = force;
    ball.torque = torque;
    (deepest, touching, parts)
}

/// The kick of a held ball: its velocity stays, and its parts work over the half-steps'
/// displacement `v dt/2` each (no spin).
fn held_kick(v: DVec3, parts: &KickParts, dt: f64) -> (Work, Work) {
    let half =
        Work { damping: parts.damping.dot(0.5 * dt * v), tangential: parts.tangential.dot(0.5 * dt * v), rolling: 0.0 };
    (half, half)
}

/// Work of the holder of a held ball over the closing half-step (J): `−F·v dt/2`.
pub fn hold_work_close(ball: &Ball, dt: f64) -> f64 {
    if ball.hold_z > 0.0 {
        -0.5 * dt * ball.force.dot(ball.velocity)
    } else {
        0.0
    }
}

/// Closing half-kick of the ball ([`close_kick`]); updates the descending flag and takes the
/// ball out of play once it rises clear of every particle (`touching` = particles in contact
/// this step). Returns the work of the non-conservative parts over this kick and, if the ball
/// stays in play, the next opening kick (kept in `open_work`), as the particle pass does.
pub fn kick_close(ball: &mut Ball, touching: usize, dt: f64, parts: &KickParts) -> Work {
    let load = load(ball);
    let (close, open) = if ball.hold_z > 0.0 {
        held_kick(ball.velocity, parts, dt)
    } else {
        close_kick(&mut ball.velocity, &mut ball.angular_velocity, &load, parts, dt)
    };
    if ball.velocity.z > 0.0 {
        ball.descending = false;
    }
    if !ball.descending && touching == 0 {
        ball.active = false;
    }
    let mut total = close;
    ball.open_work = DVec3::ZERO;
    if ball.active {
        ball.open_work = open.to_vec3();
        total += open;
    }
    total
}
