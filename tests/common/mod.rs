//! Shared helpers for the integration tests.
#![allow(dead_code)]

use dembreak::domain::Domain;
use dembreak::error::SimError;
use dembreak::run::simulation_from_toml;
use dembreak::sim::Simulation;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// Build a simulation from scene text (panics with the error message on bad input).
pub fn sim(text: &str, threads: usize) -> Simulation {
    simulation_from_toml(text, Path::new("test-scene.toml"), threads).unwrap_or_else(|e| panic!("{e:#}"))
}

/// A material block `[materials.NAME]`.
pub fn material(name: &str, density: f64, y: f64, nu: f64) -> String {
    format!("[materials.{name}]\ndensity = {density:e}\nyoungs_modulus = {y:e}\npoisson_ratio = {nu}\n")
}

/// A pair block.
pub fn pair(a: &str, b: &str, mu: f64, mu_r: f64, gamma: f64) -> String {
    format!("[[pairs]]\nmaterials = [\"{a}\", \"{b}\"]\nfriction = {mu:e}\nrolling_friction = {mu_r:e}\nnormal_damping = {gamma:e}\n")
}

/// One explicit particle.
pub fn particle(mat: &str, d: f64, x: [f64; 3], v: [f64; 3], w: [f64; 3]) -> String {
    format!(
        "[[particles]]\nmaterial = \"{mat}\"\ndiameter = {d:e}\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]\nangular_velocity = [{:e}, {:e}, {:e}]\n",
        x[0], x[1], x[2], v[0], v[1], v[2], w[0], w[1], w[2]
    )
}

/// The study's `[breakage]` block (docs/physics.md, "Materials and pairs"), with `events` = "ball" or "all".
pub fn study_breakage(events: &str) -> String {
    format!(
        "[breakage]\nf_mat = 9.24\nd_w_min = 0.0214\nalpha = [-0.353, 1.93]\nfeed_diameter = 0.0254\nevents = \"{events}\"\n"
    )
}

/// The study's limestone and steel (Y = 10 MPa, ν = 0.4; steel unbreakable), with every pair
/// among them frictionless and undamped, for energy-conservation tests.
pub fn elastic_limestone_and_steel() -> String {
    let mut s = material("limestone", 2580.0, 1e7, 0.4);
    s += &material("steel", 7800.0, 1e7, 0.4);
    s += "breakable = false\n";
    for (a, b) in [("limestone", "limestone"), ("steel", "limestone"), ("steel", "steel")] {
        s += &pair(a, b, 0.0, 0.0, 0.0);
    }
    s
}

/// Relative difference |a − b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The normal law for a reference integration: `F_n(δ, δ̇)` of docs/physics.md, "The physics", clamped ≥ 0.
pub fn normal_force(e_star: f64, r_eff: f64, gamma: f64, delta: f64, delta_dot: f64) -> f64 {
    if delta <= 0.0 {
        return 0.0;
    }
    let s = (r_eff * delta).sqrt();
    (4.0 / 3.0 * e_star * s * delta + gamma * 2.0 * e_star * s * delta_dot).max(0.0)
}

/// Accurate reference for a head-on damped impact: RK4 on `m* δ̈ = −F_n(δ, δ̇)` from δ = 0,
/// δ̇ = v, with `steps` steps over an interval long enough for the contact. Returns
/// (contact time, exit speed), the exit located by linear interpolation.
pub fn reference_head_on(
    m_eff: f64,
    e_star: f64,
    r_eff: f64,
    gamma: f64,
    v: f64,
    t_span: f64,
    steps: usize,
) -> (f64, f64) {
    let h = t_span / steps as f64;
    let f = |y: [f64; 2]| [y[1], -normal_force(e_star, r_eff, gamma, y[0], y[1]) / m_eff];
    let mut y = [0.0, v];
    let mut t = 0.0;
    for _ in 0..steps {
        let k1 = f(y);
        let k2 = f([y[0] + 0.5 * h * k1[0], y[1] + 0.5 * h * k1[1]]);
        let k3 = f([y[0] + 0.5 * h * k2[0], y[1] + 0.5 * h * k2[1]]);
        let k4 = f([y[0] + h * k3[0], y[1] + h * k3[1]]);
        let next = [
            y[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        ];
        if t > 0.0 && next[0] <= 0.0 {
            let frac = y[0] / (y[0] - next[0]);
            return (t + frac * h, -next[1]);
        }
        y = next;
        t += h;
    }
    panic!("reference contact did not end within t_span");
}

/// Overlap-crossing clock: feed it (time, overlap) after each step; it reports the contact's
/// start and end times by linear interpolation between steps.
#[derive(Default)]
pub struct ContactClock {
    prev: Option<(f64, f64)>,
    pub start: Option<f64>,
    pub end: Option<f64>,
    pub deepest: f64,
}

impl ContactClock {
    pub fn feed(&mut self, t: f64, delta: f64) {
        if let Some((t0, d0)) = self.prev {
            let cross = t0 + (t - t0) * d0 / (d0 - delta);
            if d0 <= 0.0 && delta > 0.0 && self.start.is_none() {
                self.start = Some(cross);
            }
            if d0 > 0.0 && delta <= 0.0 && self.start.is_some() && self.end.is_none() {
                self.end = Some(cross);
            }
        }
        self.deepest = self.deepest.max(delta);
        self.prev = Some((t, delta));
    }

    pub fn duration(&self) -> f64 {
        self.end.expect("contact ended") - self.start.expect("contact began")
    }
}

/// The study's limestone and steel (docs/physics.md, "Materials and pairs") with the study's pair values: limestone pairs use
/// the limestone column, steel–limestone and steel–steel the steel column.
pub fn study_materials() -> String {
    let mut s = material("limestone", 2580.0, 1e7, 0.4);
    s += &material("steel", 7800.0, 1e7, 0.4);
    s += "breakable = false\n";
    s += &pair("limestone", "limestone", 0.75, 0.02, 3.0e-5);
    s += &pair("steel", "limestone", 0.45, 0.02, 1.8e-5);
    s += &pair("steel", "steel", 0.45, 0.02, 1.8e-5);
    s
}

/// The pair list with its contacts, as the tests drive it: full builds with a uniform margin,
/// updates that find their own movers, and the rebuild criterion (the engine drives
/// [`PairList::update_found`] with movers found while drifting).
#[derive(Default)]
pub struct List {
    /// The workspace.
    pub list: dembreak::neighbor::PairList,
    /// The contacts it lists (keys and histories).
    pub c: dembreak::state::Contacts,
}

impl std::ops::Deref for List {
    type Target = dembreak::neighbor::PairList;
    fn deref(&self) -> &Self::Target {
        &self.list
    }
}

impl List {
    /// A full build with margin `skin / 2` for every sphere.
    pub fn build(&mut self, pos: &[DVec3], rad: &[f64], domain: &Domain, skin: f64) -> Result<(), SimError> {
        self.build_with_margins(pos, rad, vec![0.5 * skin; pos.len()], domain)
    }

    /// A full build with a margin per sphere.
    pub fn build_with_margins(
        &mut self,
        pos: &[DVec3],
        rad: &[f64],
        margin: Vec<f64>,
        domain: &Domain,
    ) -> Result<(), SimError> {
        self.list.build_with_margins(&mut self.c, pos, rad, margin, domain)
    }

    /// Bring the list up to date, finding the movers by a scan.
    pub fn update(
        &mut self,
        pos: &[DVec3],
        rad: &[f64],
        refer: impl Fn(usize, bool) -> (DVec3, f64) + Sync,
        domain: &Domain,
    ) -> Result<(), SimError> {
        let n = pos.len();
        let mut movers = self.list.take_movers();
        movers.extend((0..n as u32).filter(|&k| self.list.moved(k as usize, pos[k as usize], n, domain)));
        self.list.update_found(&mut self.c, pos, rad, refer, domain, movers)
    }

    /// Must the list be rebuilt: built for other spheres, or some sphere beyond its margin?
    pub fn needs_rebuild(&self, pos: &[DVec3], domain: &Domain) -> bool {
        let n = pos.len();
        n != self.list.listed() || (0..n).any(|k| self.list.moved(k, pos[k], n, domain))
    }
}

/// Brute force reference: every pair i < j closer than `R_i + R_j + skin` (minimum image),
/// sorted by (i, j). O(N²).
pub fn brute_force_pairs(pos: &[DVec3], radius: &[f64], domain: &Domain, skin: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let cut = radius[i] + radius[j] + skin;
            if domain.separation(pos[i], pos[j]).length_squared() < cut * cut {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

/// The 8-sphere fixture `data/scenes/small-strike.toml` with `line` added at the top of its
/// `[section]`, written to `dir/NAME.toml`.
pub fn small_strike_with(dir: &Path, section: &str, line: &str, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/small-strike.toml")).unwrap();
    let header = format!("[{section}]\n");
    assert!(text.contains(&header), "the fixture has [{section}]");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text.replacen(&header, &format!("{header}{line}\n"), 1)).unwrap();
    path
}

/// `dembreak analyze` on the members that `dir/members.txt` lists (paths from the repository
/// root) reproduces `dir`'s committed `kinetics.csv` and `lambda_sensitivity.csv` byte for byte.
pub fn assert_analysis_reproduces(dir: &Path) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let list = std::fs::read_to_string(dir.join("members.txt")).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let members: Vec<_> = list.lines().filter(|l| !l.trim().is_empty()).map(|l| root.join(l)).collect();
    assert!(!members.is_empty(), "{}: no member listed", dir.display());
    let out = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dembreak"))
        .arg("analyze")
        .args(&members)
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}: {}", dir.display(), String::from_utf8_lossy(&o.stderr));
    for name in ["kinetics.csv", "lambda_sensitivity.csv"] {
        let fresh = std::fs::read(out.path().join(name)).unwrap();
        let committed = std::fs::read(dir.join(name)).unwrap();
        assert!(fresh == committed, "analyze no longer reproduces {}/{name}", dir.display());
    }
}

/// `python3 SCRIPT ARGS...`, run from the repository root, prints exactly the committed `table`
/// (a path from the root).
pub fn assert_script_reproduces(script: &str, args: &[&str], table: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new("python3")
        .arg(script)
        .args(args)
        .current_dir(root)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 {script}: {e}"));
    assert!(o.status.success(), "{script}: {}", String::from_utf8_lossy(&o.stderr));
    let committed = std::fs::read(root.join(table)).unwrap_or_else(|e| panic!("{table}: {e}"));
    assert!(o.stdout == committed, "{script} no longer reproduces {table}");
}

/// The study's breakage law as a scene section, for `dembreak::fixtures::polydisperse_bed_with`.
pub const STUDY_LAW: &str =
    "[breakage]\nf_mat = 9.24\nd_w_min = 0.0214\nalpha = [-0.353, 1.93]\nfeed_diameter = 0.0254\n";

/// A polydisperse bed of `n` spheres under the study's law, after `steps` steps.
pub fn breaking_bed(n: usize, seed: u64, threads: usize, steps: usize) -> Simulation {
    let mut sim = dembreak::fixtures::polydisperse_bed_with(n, seed, threads, STUDY_LAW);
    for _ in 0..steps {
        sim.step().unwrap();
    }
    sim
}

/// Commit the breakage of the first `count` spheres larger than 0.3 feed diameters, decided as
/// at peak compression (W_m = 40 J/kg); asserts that all of them broke.
pub fn break_large(sim: &mut Simulation, count: usize) {
    use dembreak::breakage::commit::{Candidate, Origin};
    let p = &sim.state.particles;
    let mut cands: Vec<Candidate> = (0..p.len())
        .filter(|&k| p.radius[k] > 0.3 * 0.0254)
        .take(count)
        .map(|k| Candidate { index: k, id: p.id[k], w_m: 40.0, origin: Origin::Doomed(None) })
        .collect();
    assert_eq!(sim.commit(&mut cands).unwrap(), count);
}
