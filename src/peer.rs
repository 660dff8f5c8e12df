//! Start states shared with a peer engine (LAMMPS GRANULAR, `../shared/peers/lammps/`) for
//! side-by-side timing (`scripts/compare-lammps.sh`): the same spheres at the same places and
//! speeds, written as a dembreak scene (explicit `[[particles]]`, a fixed `time.step`, a
//! `run.duration`) and as a LAMMPS data file (`atom_style sphere`). The striking ball is an
//! ordinary steel sphere in both (type 2 in LAMMPS), so both engines do the same work: pair
//! contacts, a floor, gravity, friction and rolling resistance; no breakage. At 10.8 m/s the
//! ball pushes a few small spheres through the floor in both engines: LAMMPS drops them
//! (`lost warn`), and the scene asks dembreak to do the same (`run.lost = "drop"`).
//!
//! - [`PeerCase::Polydisperse`]: the fixed-seed polydisperse bed of [`crate::fixtures`] (2,550
//!   spheres, the feed and four fragment classes) settled under gravity, and the study's
//!   76.2 mm ball 1 mm above its top at the centre, falling at 10.8 m/s.
//! - [`PeerCase::Tiles`]: the study's settled bed (`data/scenes/bed-settle.toml`, 50 spheres of
//!   25.4 mm) tiled 10 × 10 (or K × K: `peer-case tiles --tiles K`), with a ball above each tile's centre:
//!   5,100 spheres at 10 × 10.

use crate::fixtures::polydisperse_bed;
use crate::run::simulation_from_toml;
use crate::sim::Simulation;
use crate::state::Particles;
use anyhow::Context;
use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

/// Which start state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerCase {
    /// A settled polydisperse bed and one ball.
    Polydisperse,
    /// K × K tiles of the study's settled bed (10 × 10 in the standard case), a ball per tile.
    Tiles(usize),
}

/// The study's ball: diameter (m), density (kg/m³), speed at the bed top (m/s).
const BALL: (f64, f64, f64) = (0.0762, 7800.0, 10.8);
/// Gap between a ball's lowest point and the bed top (m).
const GAP: f64 = 1.0e-3;
/// Tiles along x and y in the standard [`PeerCase::Tiles`] case.
pub const TILES: usize = 10;
/// Settling ends when every sphere's surface speed is below this (m/s), or after [`SETTLE_MAX`].
const SETTLE_SPEED: f64 = 1e-3;
/// Longest settling of the polydisperse bed (s of simulated time).
const SETTLE_MAX: f64 = 0.5;

/// One sphere of a start state: material (0 limestone, 1 steel), diameter, position, velocity,
/// angular velocity.
#[derive(Debug, Clone, Copy)]
struct Sphere {
    steel: bool,
    d: f64,
    x: DVec3,
    v: DVec3,
    w: DVec3,
}

/// The materials and pairs of the study (docs/physics.md, "Materials and pairs"), as scene text.
const MATERIALS: &str = "[materials.steel]\ndensity = 7800.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\nbreakable = false\n\
[materials.limestone]\ndensity = 2580.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\n\
[[pairs]]\nmaterials = [\"limestone\", \"limestone\"]\nfriction = 0.75\nrolling_friction = 0.02\nnormal_damping = 3.0e-5\n\
[[pairs]]\nmaterials = [\"steel\", \"limestone\"]\nfriction = 0.45\nrolling_friction = 0.02\nnormal_damping = 1.8e-5\n\
[[pairs]]\nmaterials = [\"steel\", \"steel\"]\nfriction = 0.45\nrolling_friction = 0.02\nnormal_damping = 1.8e-5\n";

/// The spheres of a simulation's state (all limestone).
fn spheres_of(p: &Particles) -> Vec<Sphere> {
    (0..p.len())
        .map(|k| Sphere {
            steel: false,
            d: 2.0 * p.radius[k],
            x: p.position[k],
            v: p.velocity[k],
            w: p.angular_velocity[k],
        })
        .collect()
}

/// A ball above (x, y) with its lowest point [`GAP`] above `top`, falling so that it reaches
/// the top at the study's speed.
fn ball_above(x: f64, y: f64, top: f64, g: f64) -> Sphere {
    let (d, _, speed) = BALL;
    let v0 = (speed * speed - 2.0 * g * GAP).max(0.0).sqrt();
    Sphere { steel: true, d, x: DVec3::new(x, y, top + GAP + 0.5 * d), v: DVec3::new(0.0, 0.0, -v0), w: DVec3::ZERO }
}

/// Step until every surface speed is below [`SETTLE_SPEED`] (checked every 100 steps) or
/// `max` seconds have passed.
fn settle(sim: &mut Simulation, max: f64) -> anyhow::Result<()> {
    let t_end = sim.state.time + max;
    while sim.state.time < t_end {
        for _ in 0..100 {
            sim.step()?;
        }
        if sim.max_surface_speed() < SETTLE_SPEED {
            break;
        }
    }
    Ok(())
}

/// The spheres and box side of a case.
fn build(case: PeerCase, threads: usize, root: &Path) -> anyhow::Result<(Vec<Sphere>, f64)> {
    let g = 9.81;
    match case {
        PeerCase::Polydisperse => {
            let mut sim = polydisperse_bed(2550, 42, threads);
            sim.in_pool(|sim| settle(sim, SETTLE_MAX))?;
            let side = sim.setup.domain.size.expect("the fixture has a box")[0];
            let p = &sim.state.particles;
            let top = (0..p.len()).map(|k| p.position[k].z + p.radius[k]).fold(0.0, f64::max);
            let mut s = spheres_of(p);
            s.push(ball_above(0.5 * side, 0.5 * side, top, g));
            Ok((s, side))
        }
        PeerCase::Tiles(tiles) => {
            let scene = root.join("data/scenes/bed-settle.toml");
            let mut sim = crate::run::build_simulation(&scene, threads)?;
            sim.in_pool(|sim| crate::run::settle(sim, &mut crate::progress::Reporter::new(true)))?;
            let side = sim.setup.domain.size.expect("the study's bed has a box")[0];
            let p = &sim.state.particles;
            let top = (0..p.len()).map(|k| p.position[k].z + p.radius[k]).fold(0.0, f64::max);
            let tile = spheres_of(p);
            let mut s = Vec::with_capacity(tiles * tiles * (tile.len() + 1));
            for a in 0..tiles {
                for b in 0..tiles {
                    let shift = DVec3::new(a as f64 * side, b as f64 * side, 0.0);
                    s.extend(tile.iter().map(|t| Sphere { x: t.x + shift, ..*t }));
                    s.push(ball_above(shift.x + 0.5 * side, shift.y + 0.5 * side, top, g));
                }
            }
            Ok((s, tiles as f64 * side))
        }
    }
}

/// The case as a dembreak scene: explicit spheres, fixed step `dt`, run for `duration`.
fn scene_text(name: &str, spheres: &[Sphere], side: f64, dt: f64, duration: f64) -> String {
    let mut t = format!(
        "# {name}: a start state shared with LAMMPS (dembreak peer-case); no breakage, the ball is a sphere.\n\
         name = \"{name}\"\n[domain]\nsize = [{side:e}, {side:e}]\nfloor = \"steel\"\ngravity = [0.0, 0.0, -9.81]\n\
         {MATERIALS}[time]\nstep = {dt:e}\n[run]\nduration = {duration:e}\nlost = \"drop\"\n"
    );
    for s in spheres {
        let m = if s.steel { "steel" } else { "limestone" };
        let _ = write!(
            t,
            "[[particles]]\nmaterial = \"{m}\"\ndiameter = {:e}\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]\nangular_velocity = [{:e}, {:e}, {:e}]\n",
            s.d, s.x.x, s.x.y, s.x.z, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z
        );
    }
    t
}

/// The case as a LAMMPS data file (`atom_style sphere`; type 1 limestone, type 2 steel; box
/// periodic in x and y, from just below the floor at z = 0 to above the highest sphere).
fn lammps_data(name: &str, spheres: &[Sphere], side: f64) -> String {
    let z_hi = spheres.iter().map(|s| s.x.z + s.d).fold(0.0, f64::max) + 0.01;
    let mut t = format!(
        "LAMMPS data file: {name}, written by dembreak peer-case\n\n{} atoms\n2 atom types\n\n\
         0 {side:e} xlo xhi\n0 {side:e} ylo yhi\n-1.0e-3 {z_hi:e} zlo zhi\n\nAtoms # sphere\n\n",
        spheres.len()
    );
    for (k, s) in spheres.iter().enumerate() {
        let (ty, rho) = if s.steel { (2, BALL.1) } else { (1, 2580.0) };
        let _ = writeln!(t, "{} {ty} {:e} {rho:e} {:e} {:e} {:e}", k + 1, s.d, s.x.x, s.x.y, s.x.z);
    }
    t.push_str("\nVelocities\n\n");
    for (k, s) in spheres.iter().enumerate() {
        let _ = writeln!(t, "{} {:e} {:e} {:e} {:e} {:e} {:e}", k + 1, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z);
    }
    t
}

/// Build a case and write `DIR/case.toml` and `DIR/case.data`; `root` is the repository (for
/// the study's bed scene). Returns the number of spheres.
pub fn write_case(
    case: PeerCase,
    dir: &Path,
    dt: f64,
    duration: f64,
    threads: usize,
    root: &Path,
) -> anyhow::Result<usize> {
    let name = match case {
        PeerCase::Polydisperse => "peer-polydisperse",
        PeerCase::Tiles(_) => "peer-tiles",
    };
    let (spheres, side) = build(case, threads, root)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let toml = scene_text(name, &spheres, side, dt, duration);
    // The scene must be valid before anyone times it.
    simulation_from_toml(&toml, Path::new(name), 1).context("the peer case's scene")?;
    std::fs::write(dir.join("case.toml"), toml).with_context(|| format!("cannot write {}", dir.display()))?;
    std::fs::write(dir.join("case.data"), lammps_data(name, &spheres, side))
        .with_context(|| format!("cannot write {}", dir.display()))?;
    Ok(spheres.len())
}
