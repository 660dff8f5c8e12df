//! The whole restartable state, kept apart from scratch workspace: what is here is what a
//! checkpoint holds (the pair contacts' non-touching slots carry zero history and are left
//! out of it).

mod ball;
mod contacts;
mod cycle;
mod particles;

pub use ball::Ball;
pub use contacts::{Contacts, HistoryEntry, HistoryRow};
pub use cycle::{Channel, Doomed, Losses, Stats, StrikeEvent, CHANNELS, MAX_SIEVES};
pub use particles::{
    sphere_inertia, FieldValue, FieldVisitor, FieldVisitorMut, ParticleRecord, Particles, OPTIONAL_FIELDS,
    SOLID_SPHERE_INERTIA,
};

use glam::DVec3;
use rand_xoshiro::rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The run's random stream (xoshiro256++), with its four state words exposed for checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRng(Xoshiro256PlusPlus);

impl RunRng {
    /// A stream seeded from `seed` (xoshiro's seed_from_u64).
    pub fn seeded(seed: u64) -> Self {
        RunRng(Xoshiro256PlusPlus::seed_from_u64(seed))
    }

    /// Uniform in [0, 1): the top 53 bits of one 64-bit draw.
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// The four state words s[0..4].
    pub fn words(&self) -> [u64; 4] {
        #[derive(serde::Deserialize)]
        struct S {
            s: [u64; 4],
        }
        let v = serde_json::to_value(&self.0).expect("xoshiro state serialises");
        serde_json::from_value::<S>(v).expect("xoshiro state has s[4]").s
    }

    /// Restore from the four state words (the exact stream continues).
    pub fn from_words(w: [u64; 4]) -> Self {
        let mut seed = [0u8; 32];
        for (k, word) in w.iter().enumerate() {
            seed[8 * k..8 * k + 8].copy_from_slice(&word.to_le_bytes());
        }
        RunRng(Xoshiro256PlusPlus::from_seed(seed))
    }
}

/// Everything that defines where a run is, besides the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// The particles.
    pub particles: Particles,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Time step in use (s).
    pub dt: f64,
    /// Next fresh particle id.
    pub next_id: u64,
    /// The run's random stream.
    pub rng: RunRng,
    /// Mass of fines: broken material below the last sieve, not simulated (kg).
    pub fines_mass: f64,
    /// Momentum the fines carried off (kg·m/s).
    pub fines_momentum: DVec3,
    /// Mass of the feed (kg): particles + fines must always add up to it.
    pub feed_mass: f64,
    /// The ball, for scenes with one.
    pub ball: Option<Ball>,
    /// Strikes completed.
    pub impact: u64,
    /// Start time of the current strike cycle (s).
    pub cycle_start: f64,
    /// A strike cycle is in progress (started, not yet ended).
    pub in_cycle: bool,
    /// The bed has settled (always true for scenes without a bed).
    pub settled: bool,
    /// Doomed particles: struck, broken by the draw, and waiting for peak compression to be
    /// replaced (`breakage.replace_at = "peak"`), in the order they were doomed.
    pub doomed: Vec<Doomed>,
    /// The energy ledger.
    pub ledger: Ledger,
    /// Strike events of the current cycle, in the order found (step, then particle index).
    pub events: Vec<StrikeEvent>,
    /// The current cycle's statistics.
    pub stats: Stats,
    /// The current cycle's size-class changes by channel.
    pub losses: Losses,
    /// Ids of the spheres in the bed at the cycle's start, sorted ([`crate::bed`]).
    pub bed: Vec<u64>,
    /// The pair contacts: keys and histories per slot of the pair list.
    pub contacts: Contacts,
}

/// The energy ledger (J), cumulative since it started (when the bed has settled; at once for a
/// scene without a bed). With the current energy `E` (kinetic + gravitational potential +
/// elastic, of the particles and the ball in play) it closes as
///
/// `residual = E + dissipated_damping + dissipated_tangential + dissipated_rolling + fines
///             + sink + crush − injected − ball_added + ball_removed − e0`,
///
/// which is zero up to the integrator's error (O(dt²) for conservative motion).
/// `dissipated_tangential = −work_tangential − U_t + spring0 − spring_released`, with U_t the
/// tangential springs' energy now: the springs store energy and the rest of the tangential
/// work is friction and damping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ledger {
    /// The ledger runs (set when the bed has settled).
    pub started: bool,
    /// Total energy when it started.
    pub e0: f64,
    /// Tangential spring energy when it started.
    pub spring0: f64,
    /// Work of the normal damping, tangential and rolling parts of the contact forces
    /// (negative: energy taken out).
    pub work_damping: f64,
    /// Work of the tangential forces and torques (J).
    pub work_tangential: f64,
    /// Work of the rolling-resistance torques (J).
    pub work_rolling: f64,
    /// Kinetic + potential energy of the mass that became fines.
    pub fines: f64,
    /// Fracture sink: elastic energy of broken parents' contacts (strike-event breakages).
    pub sink: f64,
    /// Elastic energy of crushed spheres' contacts.
    pub crush: f64,
    /// Energy the breakage commits added (kinetic change + fragments' force-bearing start
    /// overlaps), the sum of the events' `injected_energy` and the crushes'.
    pub injected: f64,
    /// The ball's energy (kinetic + potential) when placed, summed over cycles.
    pub ball_added: f64,
    /// The ball's energy when it left play (or was placed again while still in play, with the
    /// elastic energy of its contacts then).
    pub ball_removed: f64,
    /// Tangential spring energy that left with broken parents and with the ball.
    pub spring_released: f64,
}

impl Ledger {
    /// Book the ball leaving play: its kinetic and potential energy (under `gravity`) and the
    /// elastic energy (normal, tangential) of its `contacts` then go to `ball_removed`, their
    /// tangential springs' also to `spring_released`.
    pub fn ball_leaves(&mut self, ball: &Ball, gravity: DVec3, contacts: &[(f64, f64)]) {
        let mut e = ball.kinetic_energy() - ball.mass * gravity.dot(ball.position);
        for &(n, t) in contacts {
            e += n;
            e += t;
        }
        self.ball_removed += e;
        self.spring_released += contacts.iter().map(|c| c.1).sum::<f64>();
    }
}

impl State {
    /// A state at time 0 with these particles, step `dt` and RNG seed `seed`.
    pub fn new(particles: Particles, dt: f64, seed: u64) -> Self {
        let next_id = particles.id.iter().copied().max().unwrap_or(0) + 1;
        let feed_mass = particles.total_mass();
        State {
            particles,
            time: 0.0,
            step: 0,
            dt,
            next_id,
            rng: RunRng::seeded(seed),
            fines_mass: 0.0,
            fines_momentum: DVec3::ZERO,
            feed_mass,
            ball: None,
            impact: 0,
            cycle_start: 0.0,
            in_cycle: false,
            settled: true,
            doomed: Vec::new(),
            ledger: Ledger::default(),
            events: Vec::new(),
            stats: Stats::default(),
            losses: Losses::default(),
            bed: Vec::new(),
            contacts: Contacts::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_words_round_trip() {
        let mut a = RunRng::seeded(42);
        a.uniform();
        let mut b = RunRng::from_words(a.words());
        for _ in 0..10 {
            assert_eq!(a.uniform().to_bits(), b.uniform().to_bits());
        }
    }

    #[test]
    fn permute_and_retain_follow_the_field_list() {
        let mut p = Particles::default();
        for k in 0..4u64 {
            p.push(ParticleRecord { id: k + 1, radius: k as f64, ..Default::default() });
        }
        p.permute(&[3, 1, 2, 0]);
        assert_eq!(p.id, vec![4, 2, 3, 1]);
        assert_eq!(p.radius, vec![3.0, 1.0, 2.0, 0.0]);
        p.retain(&[true, false, true, false]);
        assert_eq!(p.id, vec![4, 3]);
        assert!(p.is_consistent());
        assert_eq!(Particles::FIELDS.len(), Particles::field_docs().len());
    }
}
