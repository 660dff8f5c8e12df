//! Fixed-seed fixtures for benches and tests: polydisperse beds built without settling.

use crate::run::simulation_from_toml;
use crate::sim::Simulation;
use crate::state::RunRng;
use std::fmt::Write;
use std::path::Path;

/// The reference study's breakage law (f_Mat 9.24 kg/(J·m), d·W_min 0.0214 J·m/kg,
/// α = −0.353 ln(d·W_m) + 1.93, sieves 0.5, 0.25, 0.16, 0.1 of the 25.4 mm feed), drawn per
/// event, fines to the ledger: the scenes' defaults.
pub fn study_law() -> crate::breakage::BreakageLaw {
    crate::breakage::BreakageLaw {
        f_mat: 9.24,
        d_w_min: 0.0214,
        alpha: [-0.353, 1.93],
        sieves: vec![0.5, 0.25, 0.16, 0.1],
        feed_diameter: 0.0254,
        per_sphere: false,
        fines_spheres: false,
    }
}

/// A polydisperse bed of `n` limestone spheres (the study's materials), diameters 2.54 mm
/// (fragments) to 25.4 mm (feed) with 80 % of the count in the two smallest classes,
/// in layers of jittered square lattices spaced at 0.995 d so that neighbours touch, on a
/// steel floor in a periodic box sized for about 60 small spheres per row. Friction, rolling
/// resistance and damping as in the study. `threads` = 0 uses every core.
pub fn polydisperse_bed(n: usize, seed: u64, threads: usize) -> Simulation {
    polydisperse_bed_with(n, seed, threads, "")
}

/// [`polydisperse_bed`] with extra scene text (e.g. a `[breakage]` table) appended.
pub fn polydisperse_bed_with(n: usize, seed: u64, threads: usize, extra: &str) -> Simulation {
    let mut rng = RunRng::seeded(seed);
    let d_feed = 0.0254;
    let sieve = [1.0, 0.5, 0.25, 0.16, 0.1];
    // Count per class: 80 % in the two smallest, the rest spread over the larger ones.
    let share = [0.02, 0.06, 0.12, 0.3, 0.5];
    let mut counts: Vec<usize> = share.iter().map(|s| (s * n as f64).round() as usize).collect();
    let total: usize = counts.iter().sum();
    counts[4] = (counts[4] + n).saturating_sub(total);
    let side = 60.0 * 0.1 * d_feed * (n as f64 / 2500.0).sqrt().max(1.0);
    let mut text = format!(
        "name = \"bench-bed\"\n[domain]\nsize = [{side:e}, {side:e}]\nfloor = \"steel\"\n\
         [materials.steel]\ndensity = 7800.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\nbreakable = false\n\
         [materials.limestone]\ndensity = 2580.0\nyoungs_modulus = 1.0e7\npoisson_ratio = 0.4\n\
         [[pairs]]\nmaterials = [\"limestone\", \"limestone\"]\nfriction = 0.75\nrolling_friction = 0.02\nnormal_damping = 3.0e-5\n\
         [[pairs]]\nmaterials = [\"steel\", \"limestone\"]\nfriction = 0.45\nrolling_friction = 0.02\nnormal_damping = 1.8e-5\n"
    );
    let mut z = 0.0;
    for (class, &count) in counts.iter().enumerate() {
        let d = sieve[class] * d_feed;
        let spacing = 0.995 * d;
        let per_row = (side / spacing).floor().max(1.0) as usize;
        let spacing = side / per_row as f64;
        for k in 0..count {
            let layer = k / (per_row * per_row);
            let (a, b) = (k % per_row, (k / per_row) % per_row);
            let jitter = |rng: &mut RunRng| (rng.uniform() - 0.5) * 0.002 * d;
            let x = [
                ((a as f64 + 0.5) * spacing + jitter(&mut rng)).rem_euclid(side),
                ((b as f64 + 0.5) * spacing + jitter(&mut rng)).rem_euclid(side),
                z + 0.5 * d * 0.995 + layer as f64 * 0.995 * d,
            ];
            let v = [rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5].map(|c| 0.02 * c);
            writeln!(
                text,
                "[[particles]]\nmaterial = \"limestone\"\ndiameter = {d:e}\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]",
                x[0], x[1], x[2], v[0], v[1], v[2]
            )
            .expect("write to string");
        }
        let layers = count.div_ceil(per_row * per_row);
        z += layers as f64 * 0.995 * d;
    }
    text.push_str(extra);
    simulation_from_toml(&text, Path::new("bench-bed"), threads).expect("the fixture is a valid scene")
}
