//! Breakage at peak compression (docs/physics.md, "Breakage"): a struck sphere that the draw breaks is *doomed* at
//! its strike event and stays whole, taking the ball's load, until the end of the first step in
//! which its geometric ball overlap does not grow (or the contact closes). Then it is replaced,
//! and the elastic energy of its contacts, Hertz normal plus tangential spring, leaves with it:
//! the fracture sink `released_energy`.
//!
//! The fixture: one feed sphere (d = 25.4 mm) resting on the steel floor, struck slightly off
//! centre (3 mm, so the tangential springs load too) by the study's 76.2 mm steel ball at
//! 1.5 m/s, slow enough that the pinched sphere stays below half its radius in overlap. f_Mat is
//! raised so that S = 1 and the sphere breaks; a second scene with d·W_min far above W_m is the
//! same strike without breakage.
//!
//! What the physics gives: the 22 g sphere pinched between the 1.8 kg ball and the floor
//! chatters. It is kicked towards the floor faster than the ball follows (a light body under a
//! heavy one reaches about twice the ball's speed), so the ball overlap rises with a ~2.3 ms
//! oscillation on top of the slow compression that peaks at ~12.6 ms (6.3 mm). The first step
//! without growth comes at ~1.5 ms (1.35 mm), and that is where the rule replaces the sphere:
//! the contact starts unloading there. The sink is the energy stored then (~2 % of the ball's),
//! and the ball goes on to crush the fragments. The test checks the rule step by step, the sink
//! against the energy computed here from the overlaps and springs, and that the commit changes
//! the total mechanical energy by exactly −sink + injected − the fines' kinetic and potential
//! energy. The
//! ball's rebound drops by far more than the sink (the rest goes into the fragment pile); the
//! test checks that it drops by at least the sink.

mod common;

use common::particle;
use dembreak::contact::hertz;
use dembreak::io::checkpoint;
use dembreak::sim::Simulation;

const D: f64 = 0.0254;
const OFF_CENTRE: f64 = 0.003;
/// The study's ball (1.8 kg).
const BALL_D: f64 = 0.0762;

fn scene(breaks: bool, speed: f64, ball_d: f64) -> String {
    let mut s = String::from("name = \"pinch\"\n[domain]\nsize = [0.1016, 0.1016]\nfloor = \"steel\"\n");
    s += &common::study_materials();
    // Resting on the floor at its static Hertz overlap under its own weight (3.9e-5 m).
    s += &particle("limestone", D, [0.0508 + OFF_CENTRE, 0.0508, 0.5 * D - 3.9e-5], [0.0; 3], [0.0; 3]);
    s += &format!(
        "[ball]\nmaterial = \"steel\"\ndiameter = {ball_d}\nimpact_speed = {speed}\nperiod = 0.5\nposition = \"centre\"\n"
    );
    let (f_mat, d_w_min) = if breaks { (2000.0, 0.0214) } else { (9.24, 1.0e3) };
    s += &format!(
        "[breakage]\nf_mat = {f_mat}\nd_w_min = {d_w_min}\nalpha = [-0.353, 1.93]\nfeed_diameter = {D}\nreplace_at = \"peak\"\n"
    );
    s += "[run]\nimpacts = 1\nseed = 7\n";
    s
}

/// Geometric ball overlap of particle `k` (m).
fn ball_overlap(sim: &Simulation, k: usize) -> f64 {
    let b = sim.state.ball.unwrap();
    let p = &sim.state.particles;
    b.radius + p.radius[k] - sim.setup.domain.separation(p.position[k], b.position).length()
}

/// Elastic energy of particle k's contacts computed here from the overlaps and springs: Hertz
/// `(8/15) E* √R* δ^{5/2}` and `½ k_t |ξ|²`, `k_t = 8 G* √(R* δ)`, for the ball and the floor
/// (the sphere has no other neighbours).
fn elastic_energy(sim: &Simulation, k: usize) -> f64 {
    let p = &sim.state.particles;
    let b = sim.state.ball.unwrap();
    let table = &sim.setup.table;
    let spring = |mat_b: u32, r_eff: f64, delta: f64, xi: glam::DVec3| {
        let pp = table.get(p.material[k], mat_b);
        if delta <= 0.0 {
            return 0.0;
        }
        hertz::energy(r_eff, pp.e_star, delta) + 0.5 * 8.0 * pp.g_star * (r_eff * delta).sqrt() * xi.length_squared()
    };
    let r = p.radius[k];
    let on_ball = spring(b.material, r * b.radius / (r + b.radius), ball_overlap(sim, k), p.ball_xi[k]);
    let on_floor = spring(sim.setup.domain.floor.unwrap(), r, r - p.position[k].z, p.floor_xi[k]);
    on_ball + on_floor
}

/// Runs the strike step by step. Returns (released energy reported, released energy computed
/// here, steps from opening to replacement, deepest overlap ratio, ball's rebound energy,
/// ball's energy at the strike's start, sim).
struct Strike {
    released: f64,
    computed: f64,
    steps_doomed: usize,
    deepest: f64,
    rebound: f64,
    energy_in: f64,
    /// Total energy after the commit − (before − sink + injected − fines' kinetic and potential
    /// energy) (J).
    commit_error: f64,
    /// The energy ledger's residual when the ball has left (or 50 ms after the strike), J, and
    /// the sibling offsets still open then.
    residual: f64,
    offsets_open: usize,
}

fn strike(breaks: bool, ball_d: f64) -> Strike {
    let mut sim = common::sim(&scene(breaks, 1.5, ball_d), 1);
    sim.start_ledger();
    sim.start_cycle().unwrap();
    let energy_in = sim.state.ball.unwrap().kinetic_energy();
    let mut out = Strike {
        released: 0.0,
        computed: 0.0,
        steps_doomed: 0,
        deepest: 0.0,
        rebound: 0.0,
        energy_in,
        commit_error: 0.0,
        residual: 0.0,
        offsets_open: 0,
    };
    // Up to the strike event: the sphere is doomed, not replaced.
    while sim.state.events.is_empty() {
        sim.step().unwrap();
    }
    assert_eq!(sim.state.events.len(), 1);
    assert_eq!(sim.state.particles.len(), 1, "the struck sphere is not replaced at opening");
    assert_eq!(sim.state.doomed.len(), breaks as usize);
    let mut prev = ball_overlap(&sim, 0);
    let first_fresh = sim.state.next_id;
    let mut replaced = !breaks;
    let t_strike = sim.state.time;
    while sim.state.time < t_strike + 0.05 {
        // The ids touching the ball before this step: a strike event on any of them would be a
        // fragment's inherited contact counted as a strike.
        let touching_before: Vec<u64> = {
            let p = &sim.state.particles;
            (0..p.len()).filter(|&k| p.ball_touch[k] != 0).map(|k| p.id[k]).collect()
        };
        let events_before = sim.state.events.len();
        let advanced = sim.advance().unwrap();
        if !replaced {
            let p = &sim.state.particles;
            let delta = ball_overlap(&sim, 0);
            out.deepest = out.deepest.max(delta / p.radius[0]).max((p.radius[0] - p.position[0].z) / p.radius[0]);
            let peak = p.ball_touch[0] == 0 || delta <= prev;
            let computed = elastic_energy(&sim, 0);
            let (e_before, m_fines, p_fines) = (sim.total_energy(), sim.state.fines_mass, sim.state.fines_momentum);
            let parent_moment = sim.state.particles.mass[0] * sim.state.particles.position[0];
            sim.end_step(advanced).unwrap();
            if peak {
                replaced = true;
                out.computed = computed;
                let ev = sim.state.events[0];
                out.released = ev.released_energy;
                assert!(ev.broke);
                assert!(sim.state.particles.id.iter().all(|&id| id >= first_fresh), "the parent is gone");
                let (dm, dp) = (sim.state.fines_mass - m_fines, sim.state.fines_momentum - p_fines);
                let fines_ke = if dm > 0.0 { 0.5 * dp.length_squared() / dm } else { 0.0 };
                // The fines also take the potential energy of the mass they hold: their centre
                // of mass balances the fragments' against the parent's.
                let p = &sim.state.particles;
                let frag_moment: glam::DVec3 = (0..p.len()).map(|k| p.mass[k] * p.position[k]).sum();
                let fines_pe = -sim.setup.domain.gravity.dot(parent_moment - frag_moment);
                let expect = e_before - ev.released_energy + ev.injected_energy - fines_ke - fines_pe;
                out.commit_error = sim.total_energy() - expect;
            } else {
                out.steps_doomed += 1;
                assert_eq!(sim.state.particles.len(), 1, "replaced before its ball overlap stopped growing");
                prev = delta;
            }
        } else {
            sim.end_step(advanced).unwrap();
        }
        for e in &sim.state.events[events_before..] {
            assert!(!touching_before.contains(&e.particle_id), "particle {} was touching the ball", e.particle_id);
            assert!(e.particle_id < first_fresh || !sim.state.ball.unwrap().descending || e.time > t_strike);
        }
        let b = sim.state.ball.unwrap();
        if b.velocity.z > 0.0 {
            out.rebound = out.rebound.max(b.kinetic_energy());
        }
        if !b.active {
            break;
        }
    }
    out.residual = sim.energy_residual();
    out.offsets_open = sim.state.contacts.offset.iter().filter(|&&o| o > 0.0).count();
    out
}

#[test]
fn struck_sphere_is_replaced_at_peak_compression_and_releases_its_elastic_energy() {
    let broken = strike(true, BALL_D);
    let whole = strike(false, BALL_D);
    eprintln!(
        "doomed for {} steps; released {:.6e} J (computed {:.6e} J); deepest overlap {:.3} R; \
         ball in {:.4} J, rebound {:.4} J without breakage, {:.4} J with; commit energy error {:.3e} J",
        broken.steps_doomed,
        broken.released,
        broken.computed,
        broken.deepest,
        broken.energy_in,
        whole.rebound,
        broken.rebound,
        broken.commit_error,
    );
    // Loaded before the replacement: not replaced at the opening step.
    assert!(broken.steps_doomed > 0);
    assert!(broken.deepest < 0.5, "pinched overlap {} of a radius", broken.deepest);
    // The sink is exactly the elastic energy of the parent's contacts at that step (the same
    // sums in another order: rounding only).
    assert!(broken.computed > 1e-3 * broken.energy_in);
    assert!((broken.released - broken.computed).abs() <= 1e-12 * broken.computed);
    // The commit removes the sink (and the fines' kinetic energy) and adds only the injected
    // energy, to rounding of the ~2 J total.
    assert!(broken.commit_error.abs() < 1e-12 * broken.energy_in, "{}", broken.commit_error);
    // Without breakage damping takes little (the two contacts' γ_n ω ≈ 2 %); with breakage the
    // ball loses at least the sink.
    let damping = whole.energy_in - whole.rebound;
    assert!(damping > 0.0 && damping < 0.05 * whole.energy_in, "{damping}");
    assert!(whole.rebound - broken.rebound >= broken.released);
    // Following the fragments on until the ball has left (their offsets relax as they move
    // apart), the energy ledger still closes: no energy appears beyond the commit's column
    // (the residual is the integrator's error, damped contacts included).
    eprintln!("residual after the strike {:.3e} J; {} offsets still open", broken.residual, broken.offsets_open);
    assert!(broken.residual.abs() < 1e-3 * broken.energy_in, "{}", broken.residual);
}

/// Fragments born touching the ball inherit the parent's contact: no strike event, until they
/// have left the ball and a new contact opens (run 1's speed on the 8-sphere fixture).
#[test]
fn fragments_born_touching_the_ball_are_not_struck() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml");
    let mut sim = dembreak::run::build_simulation(std::path::Path::new(scene), 2).unwrap();
    dembreak::run::settle(&mut sim, &mut dembreak::progress::Reporter::new(true)).unwrap();
    sim.canonicalize().unwrap();
    sim.start_cycle().unwrap();
    let first_fresh = sim.state.next_id;
    let mut born_touching = 0;
    while sim.state.ball.unwrap().active {
        let p = &sim.state.particles;
        let touching: Vec<u64> = (0..p.len()).filter(|&k| p.ball_touch[k] != 0).map(|k| p.id[k]).collect();
        let (events, next_id) = (sim.state.events.len(), sim.state.next_id);
        sim.step().unwrap();
        for e in &sim.state.events[events..] {
            assert!(!touching.contains(&e.particle_id), "particle {} struck while touching the ball", e.particle_id);
        }
        let p = &sim.state.particles;
        born_touching += (0..p.len()).filter(|&k| p.id[k] >= next_id && p.ball_touch[k] != 0).count();
    }
    eprintln!("{born_touching} fragments born touching the ball");
    assert!(born_touching > 0, "the check needs fragments born touching the ball");
    assert!(sim.state.events.iter().any(|e| e.particle_id >= first_fresh), "fragments are struck later");
}

/// The bytes of every particle field, for bit-exact comparison.
fn particle_bytes(sim: &Simulation) -> String {
    format!("{:?}", sim.state.particles)
}

#[test]
fn checkpoint_while_doomed_restarts_bit_exact_on_one_and_two_threads() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml");
    let mut sim = dembreak::run::build_simulation(std::path::Path::new(scene), 2).unwrap();
    dembreak::run::settle(&mut sim, &mut dembreak::progress::Reporter::new(true)).unwrap();
    sim.canonicalize().unwrap();
    sim.start_cycle().unwrap();
    while sim.state.doomed.is_empty() {
        sim.step().unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("doomed.h5");
    checkpoint::write(&path, &sim.checkpoint(vec![0; sim.state.particles.len()])).unwrap();
    const STEPS: usize = 3000;
    for _ in 0..STEPS {
        sim.step().unwrap();
    }
    let straight = particle_bytes(&sim);
    assert!(sim.state.particles.len() > 20, "breakages happened after the checkpoint");
    for threads in [1, 2] {
        let ck = checkpoint::read(&path).unwrap();
        assert!(!ck.state.doomed.is_empty(), "the checkpoint holds the doomed sphere");
        let mut again = Simulation::from_checkpoint(ck, &path, threads).unwrap();
        for _ in 0..STEPS {
            again.step().unwrap();
        }
        assert_eq!(particle_bytes(&again), straight, "restart on {threads} threads differs");
        assert_eq!(again.state.events, sim.state.events);
        assert_eq!(again.state.rng, sim.state.rng);
    }
}
