//! Physics-level checks of a parsed scene. Each rule names the dotted key it concerns.

use super::*;
use crate::contact::rayleigh_time;

/// Shortest `ball.period` accepted, in time steps: a cycle must hold the ball's approach,
/// contact and rebound, each tens of steps.
pub const MIN_PERIOD_STEPS: f64 = 100.0;

type Check = Result<(), InputError>;

/// The ranges a DEM run of this engine can represent (schemas/scene.md, "Ranges"): values
/// outside them are refused with exit 2 before anything is built.
pub mod range {
    /// Sphere and box lengths (m): below a micrometre contact laws without cohesion and the
    /// step (≲ 1e-10 s) leave the model's range; a kilometre is far beyond any granular scene.
    pub const LENGTH: (f64, f64) = (1e-6, 1e3);
    /// Densities (kg/m³): from light foams to well beyond osmium (22,590).
    pub const DENSITY: (f64, f64) = (1.0, 1e5);
    /// Young's moduli (Pa): from soft gels to beyond diamond (1.2e12).
    pub const MODULUS: (f64, f64) = (1e3, 1e13);
    /// Speeds (m/s): above 10 km/s an impact is hypervelocity (faster than sound in any
    /// solid), outside contact mechanics; V²/2g then stays below 1e7 m, far inside f64.
    pub const SPEED: f64 = 1e4;
    /// Angular speeds (rad/s).
    pub const SPIN: f64 = 1e8;
    /// Gravity's components (m/s²): up to a thousand g, as in a centrifuge.
    pub const GRAVITY: f64 = 1e4;
    /// Normal damping γ_n (s): a time; the study's is 3e-5 s, and a contact damped over a
    /// second is no longer a collision.
    pub const DAMPING: f64 = 1.0;
    /// Friction coefficients (sliding and rolling): above 1e3 sliding never happens anyway.
    pub const FRICTION: f64 = 1e3;
    /// `breakage.f_mat` (kg/(J·m)) and `breakage.d_w_min` (J·m/kg).
    pub const BREAKAGE: f64 = 1e6;
    /// `breakage.alpha` = [A, B].
    pub const ALPHA: f64 = 1e3;
    /// Times (s): the period, settling, duration, frame interval.
    pub const TIME: f64 = 1e6;
    /// The shortest step (s) the engine takes (from `time.step` or the Rayleigh time).
    pub const MIN_STEP: f64 = 1e-12;
    /// Settling speed (m/s).
    pub const SETTLE_SPEED: f64 = 1e3;
    /// Positions of explicit spheres (m).
    pub const POSITION: f64 = 1e6;
    /// Memory a run holds per sphere (bytes): the peak resident size over the spheres at the
    /// largest bed measured (81,600 spheres: docs/performance.md), rounded up.
    pub const BYTES_PER_SPHERE: f64 = 6000.0;
}

/// This machine's memory (bytes), from /proc/meminfo; `None` where it cannot be read.
pub fn machine_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

impl Scene {
    /// Check every rule of README, "Commands" that serde cannot express.
    pub fn validate(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        if self.name.trim().is_empty() {
            return err("name", "must not be empty".into());
        }
        if self.materials.is_empty() {
            return err("materials", "at least one material is required".into());
        }
        for (name, m) in &self.materials {
            let k = |f: &str| format!("materials.{name}.{f}");
            within(file, &k("density"), m.density, range::DENSITY, "kg/m³")?;
            within(file, &k("youngs_modulus"), m.youngs_modulus, range::MODULUS, "Pa")?;
            if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
                return err(&k("poisson_ratio"), format!("must lie in (-1, 0.5), got {}", m.poisson_ratio));
            }
        }
        self.check_domain_and_pairs(file)?;
        self.check_bed_and_ball(file)?;
        self.check_breakage(file)?;
        self.check_particles(file)?;
        self.check_table_time_run(file)?;
        self.check_box_and_period(file)?;
        self.check_step(file)?;
        Ok(())
    }

    /// The step the scene starts with must not fall below [`range::MIN_STEP`]: the message
    /// names the sphere and material that set it.
    fn check_step(&self, file: &Path) -> Check {
        let dt = self.initial_dt();
        if dt >= range::MIN_STEP && dt.is_finite() {
            return Ok(());
        }
        let factor = self.time.step_factor.unwrap_or(DEFAULT_STEP_FACTOR);
        let key = match self.time.step {
            Some(_) => "time.step".to_string(),
            // The spheres would allow a step at the default factor: the factor is the cause.
            None if dt / factor * DEFAULT_STEP_FACTOR >= range::MIN_STEP => "time.step_factor".to_string(),
            None => {
                // The sphere with the shortest Rayleigh time.
                let mut spheres: Vec<(String, &str, f64)> = self
                    .particles
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (format!("particles[{i}].diameter"), p.material.as_str(), p.diameter))
                    .collect();
                spheres.extend(self.bed.iter().map(|b| ("bed.diameter".to_string(), b.material.as_str(), b.diameter)));
                let t = |mat: &str, d: f64| {
                    self.materials
                        .get(mat)
                        .map_or(f64::INFINITY, |m| rayleigh_time(0.5 * d, m.density, m.youngs_modulus, m.poisson_ratio))
                };
                match spheres.iter().min_by(|a, b| t(a.1, a.2).total_cmp(&t(b.1, b.2))) {
                    Some((k, mat, _)) => format!("{k} (with materials.{mat})"),
                    None => "time".to_string(),
                }
            }
        };
        let hint = if self.time.step.is_some() || key == "time.step_factor" {
            "a larger step"
        } else {
            "a larger sphere, a lower modulus or a higher density"
        };
        Err(InputError::new(
            file,
            key,
            format!(
                "the time step would be {dt:.3e} s, below the shortest the engine takes ({:e} s): {hint}",
                range::MIN_STEP
            ),
        ))
    }

    /// `key` names a material of the scene.
    fn known(&self, file: &Path, key: &str, name: &str) -> Check {
        if self.materials.contains_key(name) {
            Ok(())
        } else {
            Err(InputError::new(file, key, format!("unknown material \"{name}\"")))
        }
    }

    /// `validate`'s rules for domain, pairs.
    fn check_domain_and_pairs(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Domain.
        if let Some(size) = self.domain.size {
            for (axis, v) in ["x", "y"].iter().zip(size) {
                within(file, &format!("domain.size ({axis})"), v, range::LENGTH, "m")?;
            }
        }
        if let Some(f) = &self.domain.floor {
            self.known(file, "domain.floor", f)?;
        }
        if self.domain.gravity.iter().any(|g| !g.is_finite()) {
            return err("domain.gravity", "must be finite".into());
        }
        if self.domain.gravity.iter().any(|g| g.abs() > range::GRAVITY) {
            return err("domain.gravity", format!("each component must lie within ±{:e} m/s²", range::GRAVITY));
        }
        // Pairs.
        for (i, p) in self.pairs.iter().enumerate() {
            let k = |f: &str| format!("pairs[{i}].{f}");
            self.known(file, &k("materials"), &p.materials[0])?;
            self.known(file, &k("materials"), &p.materials[1])?;
            up_to(file, &k("friction"), p.friction, range::FRICTION, "")?;
            up_to(file, &k("rolling_friction"), p.rolling_friction, range::FRICTION, "")?;
            up_to(file, &k("normal_damping"), p.normal_damping, range::DAMPING, "s")?;
            if self.pairs[..i].iter().any(|q| same_pair(&q.materials, &p.materials)) {
                return err(&k("materials"), format!("duplicate pair {:?}", p.materials));
            }
        }
        Ok(())
    }

    /// `validate`'s rules for bed, ball.
    fn check_bed_and_ball(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Bed.
        if let Some(b) = &self.bed {
            self.known(file, "bed.material", &b.material)?;
            if b.count == 0 {
                return err("bed.count", "must be at least 1".into());
            }
            let need = b.count as f64 * range::BYTES_PER_SPHERE;
            if let Some(have) = machine_memory().filter(|&m| need > m) {
                return err(
                    "bed.count",
                    format!(
                        "{} spheres need about {:.0} GB; this machine has {:.0} GB",
                        b.count,
                        need / 1e9,
                        have / (1u64 << 30) as f64
                    ),
                );
            }
            within(file, "bed.diameter", b.diameter, range::LENGTH, "m")?;
            within(file, "bed.settle_speed", b.settle_speed, (0.0, range::SETTLE_SPEED), "m/s")?;
            within(file, "bed.settle_time", b.settle_time, (0.0, range::TIME), "s")?;
            if self.domain.size.is_none() {
                return err("bed", "a bed needs a periodic box: set domain.size".into());
            }
            if self.domain.floor.is_none() {
                return err("bed", "a bed settles on the floor: set domain.floor".into());
            }
            if self.domain.gravity[2] >= 0.0 {
                return err("domain.gravity", "a bed settles under gravity along -z".into());
            }
        }
        // Ball.
        if let Some(b) = &self.ball {
            self.known(file, "ball.material", &b.material)?;
            within(file, "ball.diameter", b.diameter, range::LENGTH, "m")?;
            within(file, "ball.impact_speed", b.impact_speed, (0.0, range::SPEED), "m/s")?;
            within(file, "ball.period", b.period, (0.0, range::TIME), "s")?;
            if self.bed.is_none() && self.particles.is_empty() {
                return err("ball", "a ball needs a bed to strike: add [bed] or [[particles]]".into());
            }
            if self.domain.gravity[2] >= 0.0 {
                return err("domain.gravity", "the ball falls under gravity along -z".into());
            }
        }
        Ok(())
    }

    /// `validate`'s rules for breakage.
    fn check_breakage(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Breakage.
        if let Some(b) = &self.breakage {
            within(file, "breakage.f_mat", b.f_mat, (0.0, range::BREAKAGE), "kg/(J·m)")?;
            up_to(file, "breakage.d_w_min", b.d_w_min, range::BREAKAGE, "J·m/kg")?;
            if b.alpha.iter().any(|a| !a.is_finite()) {
                return err("breakage.alpha", "must be finite".into());
            }
            if b.alpha.iter().any(|a| a.abs() > range::ALPHA) {
                return err("breakage.alpha", format!("each must lie within ±{:e}", range::ALPHA));
            }
            if b.sieves.is_empty() {
                return err("breakage.sieves", "at least one sieve is required".into());
            }
            if b.sieves.len() > crate::state::MAX_SIEVES {
                return err("breakage.sieves", format!("at most {} sieves", crate::state::MAX_SIEVES));
            }
            for (i, s) in b.sieves.iter().enumerate() {
                if !(*s > 0.0 && *s < 1.0) {
                    return err("breakage.sieves", format!("sieve {i} must lie in (0, 1), got {s}"));
                }
                if i > 0 && *s >= b.sieves[i - 1] {
                    return err("breakage.sieves", "must be strictly decreasing".into());
                }
            }
            match (b.feed_diameter, &self.bed) {
                (Some(d), _) => within(file, "breakage.feed_diameter", d, range::LENGTH, "m")?,
                (None, Some(_)) => {}
                (None, None) => return err("breakage.feed_diameter", "required when there is no [bed]".into()),
            }
        }
        Ok(())
    }

    /// `validate`'s rules for particles.
    fn check_particles(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Explicit particles.
        for (i, p) in self.particles.iter().enumerate() {
            let k = |f: &str| format!("particles[{i}].{f}");
            self.known(file, &k("material"), &p.material)?;
            within(file, &k("diameter"), p.diameter, range::LENGTH, "m")?;
            for (name, v, limit) in [
                ("position", p.position, range::POSITION),
                ("velocity", p.velocity, range::SPEED),
                ("angular_velocity", p.angular_velocity, range::SPIN),
            ] {
                if v.iter().any(|c| !c.is_finite()) {
                    return err(&k(name), "must be finite".into());
                }
                if v.iter().any(|c| c.abs() > limit) {
                    return err(&k(name), format!("each component must lie within ±{limit:e}"));
                }
            }
            if let Some(size) = self.domain.size {
                for a in 0..2 {
                    if !(p.position[a] >= 0.0 && p.position[a] < size[a]) {
                        return err(
                            &k("position"),
                            format!("outside the box [0, {}) along {}", size[a], ["x", "y"][a]),
                        );
                    }
                }
            }
            if self.domain.floor.is_some() && p.position[2] < 0.25 * p.diameter {
                return err(&k("position"), "sinks into the floor by more than half its radius".into());
            }
        }
        if let Some((i, j)) = deep_overlap(&self.particles, self.domain.size) {
            return err(
                &format!("particles[{j}].position"),
                format!("overlaps particles[{i}] by more than half the smaller radius"),
            );
        }
        Ok(())
    }

    /// `validate`'s rules for table, time, run.
    fn check_table_time_run(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Pair table completeness: every two body materials, and each body with the floor.
        let bodies = self.body_materials();
        let mut needed: Vec<(&str, &str)> = Vec::new();
        for (ia, a) in bodies.iter().enumerate() {
            for b in &bodies[ia..] {
                needed.push((a, b));
            }
            if let Some(f) = &self.domain.floor {
                needed.push((a, f));
            }
        }
        for (a, b) in needed {
            if self.pair(a, b).is_none() {
                return err("pairs", format!("no [[pairs]] entry for materials [\"{a}\", \"{b}\"]"));
            }
        }
        // Time.
        match (self.time.step_factor, self.time.step) {
            (Some(_), Some(_)) => return err("time", "give step_factor or step, not both".into()),
            (Some(f), None) => within(file, "time.step_factor", f, (0.0, 1.0), "")?,
            (None, Some(s)) => within(file, "time.step", s, (range::MIN_STEP, 1.0), "s")?,
            (None, None) => {}
        }
        // Run.
        if let Some(d) = self.run.duration {
            up_to(file, "run.duration", d, range::TIME, "s")?;
        }
        if self.run.checkpoint_every == Some(0) {
            return err("run.checkpoint_every", "must be at least 1".into());
        }
        if let Some(f) = self.output.as_ref().and_then(|o| o.frame_interval) {
            within(file, "output.frame_interval", f, (0.0, range::TIME), "s")?;
        }
        Ok(())
    }

    /// `validate`'s rules for image.
    fn check_box_and_period(&self, file: &Path) -> Check {
        let err = |key: &str, reason: String| Err(InputError::new(file, key, reason));
        // Minimum image: no sphere may touch two images of another.
        if let Some(size) = self.domain.size {
            let mut radii = self.radii_present();
            radii.sort_by(|a, b| b.total_cmp(a));
            let range = match radii.as_slice() {
                [] => 0.0,
                [r] => 2.0 * r,
                [r1, r2, ..] => r1 + r2,
            };
            let side = size[0].min(size[1]);
            // A tolerance of one part in 1e12 lets a box of exactly twice the range through:
            // contact needs a strictly positive overlap, so the nearest image is unique there.
            if side < 2.0 * range * (1.0 - 1e-12) {
                return err(
                    "domain.size",
                    format!("the periodic box ({side} m) is smaller than twice the largest contact range ({range} m)"),
                );
            }
        }
        if let Some(b) = &self.ball {
            let dt = self.initial_dt();
            if b.period < MIN_PERIOD_STEPS * dt {
                return err(
                    "ball.period",
                    format!(
                        "{} s is too short for the step {dt:.3e} s (needs at least {MIN_PERIOD_STEPS} steps)",
                        b.period
                    ),
                );
            }
        }
        Ok(())
    }

    /// Names of the materials of spheres (explicit particles, bed, ball), in index order.
    pub fn body_materials(&self) -> Vec<String> {
        let mut used: Vec<&str> = self.particles.iter().map(|p| p.material.as_str()).collect();
        used.extend(self.bed.iter().map(|b| b.material.as_str()));
        used.extend(self.ball.iter().map(|b| b.material.as_str()));
        self.materials.keys().filter(|k| used.contains(&k.as_str())).cloned().collect()
    }

    /// Radii of the spheres a scene starts with (bed, explicit particles, ball).
    fn radii_present(&self) -> Vec<f64> {
        let mut r: Vec<f64> = self.particles.iter().map(|p| 0.5 * p.diameter).collect();
        r.extend(self.bed.iter().map(|b| 0.5 * b.diameter));
        r.extend(self.ball.iter().map(|b| 0.5 * b.diameter));
        r
    }

    /// The step the scene starts with: `time.step`, or `step_factor` × the smallest Rayleigh
    /// time among the bed and explicit particles (docs/physics.md, "The physics").
    pub fn initial_dt(&self) -> f64 {
        let time_of = |mat: &str, d: f64| {
            self.materials
                .get(mat)
                .map(|m| rayleigh_time(0.5 * d, m.density, m.youngs_modulus, m.poisson_ratio))
                .unwrap_or(f64::INFINITY)
        };
        let spheres = self.particles.iter().map(|p| time_of(&p.material, p.diameter));
        let mut times: Vec<f64> = spheres.chain(self.bed.iter().map(|b| time_of(&b.material, b.diameter))).collect();
        // Only the ball: its own time.
        if !times.iter().any(|t| t.is_finite()) {
            times.extend(self.ball.iter().map(|b| time_of(&b.material, b.diameter)));
        }
        self.step_rule().dt(times.into_iter())
    }

    /// How the scene chooses dt: `time.step`, or `time.step_factor` (default
    /// [`DEFAULT_STEP_FACTOR`]) × the smallest Rayleigh time.
    pub fn step_rule(&self) -> StepRule {
        match self.time.step {
            Some(dt) => StepRule::Fixed(dt),
            None => StepRule::Rayleigh(self.time.step_factor.unwrap_or(DEFAULT_STEP_FACTOR)),
        }
    }
}

fn same_pair(a: &[String; 2], b: &[String; 2]) -> bool {
    (a[0] == b[0] && a[1] == b[1]) || (a[0] == b[1] && a[1] == b[0])
}

fn positive(file: &Path, key: &str, v: f64) -> Check {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(InputError::new(file, key, format!("must be positive and finite, got {v}")))
    }
}

/// `v` finite and in `(lo, hi]` when `lo` is 0, else in `[lo, hi]`.
fn within(file: &Path, key: &str, v: f64, (lo, hi): (f64, f64), unit: &str) -> Check {
    positive(file, key, v)?;
    let low = if lo == 0.0 { "0 (excluded)".to_string() } else { format!("{lo:e}") };
    in_range(file, key, v, lo == 0.0 || v >= lo, &low, hi, unit)
}

/// `v` finite and in `[0, hi]`.
fn up_to(file: &Path, key: &str, v: f64, hi: f64, unit: &str) -> Check {
    non_negative(file, key, v)?;
    in_range(file, key, v, true, "0", hi, unit)
}

/// Refuse `v` unless it is above its low end (`low_ok`, said as `low`) and at most `hi`.
fn in_range(file: &Path, key: &str, v: f64, low_ok: bool, low: &str, hi: f64, unit: &str) -> Check {
    if low_ok && v <= hi {
        return Ok(());
    }
    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    Err(InputError::new(
        file,
        key,
        format!("{v:e}{unit} is outside the range a run can represent, {low} to {hi:e}{unit} (schemas/scene.md, \"Ranges\")"),
    ))
}

fn non_negative(file: &Path, key: &str, v: f64) -> Check {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(InputError::new(file, key, format!("must be non-negative and finite, got {v}")))
    }
}

/// Do spheres a and b overlap by more than half the smaller radius (minimum image along the
/// periodic sides)?
fn overlaps_deeply(ps: &[ParticleCfg], size: Option<[f64; 2]>, a: usize, b: usize) -> bool {
    let mut d2 = 0.0;
    for ax in 0..3 {
        let mut dx = ps[b].position[ax] - ps[a].position[ax];
        if let (Some(s), true) = (size, ax < 2) {
            dx -= s[ax] * (dx / s[ax]).round();
        }
        d2 += dx * dx;
    }
    let (ra, rb) = (0.5 * ps[a].diameter, 0.5 * ps[b].diameter);
    ra + rb - f64::sqrt(d2) > 0.5 * ra.min(rb)
}

/// First pair (i, j), i < j, of explicit spheres overlapping by more than half the smaller
/// radius (minimum image in a periodic box). The candidates (every overlapping pair) come from
/// the neighbour grid, O(n); a sweep along z is the fallback when the grid refuses the spheres
/// (a size ratio beyond 2^15).
fn deep_overlap(ps: &[ParticleCfg], size: Option<[f64; 2]>) -> Option<(usize, usize)> {
    use crate::domain::Domain;
    use crate::neighbor::grid::Grid;
    use glam::DVec3;
    let deep = |a: usize, b: usize| overlaps_deeply(ps, size, a, b);
    let domain = Domain { size, floor: None, gravity: DVec3::ZERO };
    let pos: Vec<DVec3> = ps.iter().map(|p| domain.wrap(DVec3::from_array(p.position))).collect();
    let radius: Vec<f64> = ps.iter().map(|p| 0.5 * p.diameter).collect();
    let mut grid = Grid::default();
    if grid.build(&pos, &radius, &domain, 0.0).is_ok() {
        let mut pairs = Vec::new();
        for i in 0..ps.len() {
            grid.neighbours_into(i, &domain, &mut pairs);
        }
        return pairs.into_iter().map(|(a, b)| (a as usize, b as usize)).filter(|&(a, b)| deep(a, b)).min();
    }
    let mut order: Vec<usize> = (0..ps.len()).collect();
    order.sort_by(|&a, &b| ps[a].position[2].total_cmp(&ps[b].position[2]));
    let d_max = ps.iter().map(|p| p.diameter).fold(0.0, f64::max);
    let mut found: Option<(usize, usize)> = None;
    for (oa, &a) in order.iter().enumerate() {
        for &b in &order[oa + 1..] {
            if ps[b].position[2] - ps[a].position[2] > d_max {
                break;
            }
            let pair = (a.min(b), a.max(b));
            if deep(a, b) && found.is_none_or(|f| pair < f) {
                found = Some(pair);
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::{deep_overlap, overlaps_deeply, ParticleCfg};
    use rand_xoshiro::rand_core::{Rng, SeedableRng};

    fn u(rng: &mut rand_xoshiro::Xoshiro256PlusPlus, a: f64, b: f64) -> f64 {
        a + (b - a) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// Every pair in turn (the search under test is the grid's).
    fn brute(ps: &[ParticleCfg], size: Option<[f64; 2]>) -> Option<(usize, usize)> {
        for a in 0..ps.len() {
            for b in a + 1..ps.len() {
                if overlaps_deeply(ps, size, a, b) {
                    return Some((a, b));
                }
            }
        }
        None
    }

    /// Polydisperse spheres (diameters over a factor 30) scattered in a thin periodic box, some
    /// outside it, so that deep overlaps occur across the seam and between sizes: the grid's
    /// answer is the brute force's, with and without periodic sides.
    #[test]
    fn deep_overlap_matches_brute_force() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let mut hits = 0;
        for trial in 0..60 {
            let n = 5 + trial / 2;
            let ps: Vec<ParticleCfg> = (0..n)
                .map(|_| ParticleCfg {
                    material: "m".into(),
                    diameter: if u(&mut rng, 0.0, 1.0) < 0.1 { 0.03 } else { u(&mut rng, 0.001, 0.005) },
                    position: [u(&mut rng, -0.01, 0.11), u(&mut rng, -0.01, 0.11), u(&mut rng, 0.0, 0.05)],
                    velocity: [0.0; 3],
                    angular_velocity: [0.0; 3],
                })
                .collect();
            for size in [Some([0.1, 0.1]), None] {
                let want = brute(&ps, size);
                hits += want.is_some() as usize;
                assert_eq!(deep_overlap(&ps, size), want, "trial {trial}, size {size:?}");
            }
        }
        assert!(hits > 20 && hits < 110, "the cases should mix overlapping and clear beds: {hits} of 120");
    }
}
