//! From a valid scene to the initial state: explicit `[[particles]]`, then the `[bed]`
//! placed at random without overlap (seeded by `bed.seed`) in a loose column above the floor.
//! Settling the bed under gravity is done by the run driver ([`crate::run::settle`]).

use super::Setup;
use crate::error::InputError;
use crate::scene::Scene;
use crate::state::{ParticleRecord, Particles, RunRng, State};
use glam::DVec3;
use std::f64::consts::PI;
use std::path::Path;

/// Solid fraction of the loose column the bed is placed in before settling.
pub const LOOSE_PACKING: f64 = 0.25;

/// Sphere of diameter `d` and density `rho` at rest at `x`.
pub fn sphere(id: u64, material: u32, d: f64, rho: f64, x: DVec3) -> ParticleRecord {
    let r = 0.5 * d;
    ParticleRecord { id, material, radius: r, mass: rho * PI / 6.0 * d * d * d, position: x, ..Default::default() }
}

/// Initial particles and state of a scene (bed unsettled).
pub fn initial_state(scene: &Scene, setup: &Setup, file: &Path) -> Result<State, InputError> {
    let mut p = Particles::default();
    let mut next_id = 1u64;
    for c in &scene.particles {
        let m = scene.material_index(&c.material).expect("validated");
        let rho = scene.materials[&c.material].density;
        let mut rec = sphere(next_id, m, c.diameter, rho, DVec3::from_array(c.position));
        rec.velocity = DVec3::from_array(c.velocity);
        rec.angular_velocity = DVec3::from_array(c.angular_velocity);
        p.push(rec);
        next_id += 1;
    }
    if let Some(bed) = &scene.bed {
        let size = scene.domain.size.expect("validated: a bed has a box");
        let m = scene.material_index(&bed.material).expect("validated");
        let rho = scene.materials[&bed.material].density;
        let centres = place_bed(&p, size, bed.count as usize, bed.diameter, bed.seed)
            .ok_or_else(|| InputError::new(file, "bed.count", "cannot place this many spheres without overlap"))?;
        for x in centres {
            p.push(sphere(next_id, m, bed.diameter, rho, x));
            next_id += 1;
        }
    }
    // Explicit particles start with their gravity force, so the first half-kick is right.
    for k in 0..p.len() {
        p.force[k] = p.mass[k] * setup.domain.gravity;
    }
    let dt = setup.dt_for(&p.radius, &p.material);
    let mut state = State::new(p, dt, scene.run.seed);
    // The feed is born here: its strengths first from the run's stream, in index order.
    crate::breakage::commit::draw_strengths(
        setup.breakage.as_ref(),
        &mut state.rng,
        state.particles.strength.iter_mut(),
    );
    state.next_id = next_id;
    state.settled = scene.bed.is_none();
    if let Some(bc) = &scene.ball {
        let mat = scene.material_index(&bc.material).expect("validated");
        let rho = scene.materials[&bc.material].density;
        let r = 0.5 * bc.diameter;
        state.ball = Some(crate::state::Ball {
            material: mat,
            radius: r,
            mass: rho * PI / 6.0 * bc.diameter.powi(3),
            ..Default::default()
        });
    }
    Ok(state)
}

/// Random sequential placement of `count` spheres of diameter `d` in the box, above the
/// floor and clear of `existing` spheres, in a column whose height gives a solid fraction of
/// [`LOOSE_PACKING`]; the column grows when a placement keeps failing. `None` if hopeless.
fn place_bed(existing: &Particles, size: [f64; 2], count: usize, d: f64, seed: u64) -> Option<Vec<DVec3>> {
    let mut rng = RunRng::seeded(seed);
    let r = 0.5 * d;
    let volume = count as f64 * PI / 6.0 * d * d * d;
    let mut height = (volume / (LOOSE_PACKING * size[0] * size[1])).max(d);
    let mut placed: Vec<DVec3> = Vec::with_capacity(count);
    let fold = |mut v: DVec3| {
        for a in 0..2 {
            v[a] -= size[a] * (v[a] / size[a]).round();
        }
        v
    };
    let clear = |x: DVec3, placed: &[DVec3]| {
        placed.iter().all(|q| fold(*q - x).length_squared() >= d * d)
            && (0..existing.len()).all(|k| fold(existing.position[k] - x).length() >= r + existing.radius[k])
    };
    let mut failures = 0usize;
    while placed.len() < count {
        let x = DVec3::new(rng.uniform() * size[0], rng.uniform() * size[1], r + rng.uniform() * height);
        if clear(x, &placed) {
            placed.push(x);
            failures = 0;
        } else {
            failures += 1;
            if failures > 2000 {
                height *= 1.25;
                failures = 0;
                if height > 1e4 * d * count as f64 {
                    return None;
                }
            }
        }
    }
    Some(placed)
}
