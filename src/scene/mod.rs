//! The scene file: TOML, SI units, keys fixed by README, "Commands" (documented in `schemas/scene.md`).
//!
//! Parsing is its own layer: [`Scene::from_toml`] turns text into typed sections with serde
//! (unknown keys rejected), then [`validate`](Scene::validate) checks the physics-level rules,
//! each failure an [`InputError`] naming the file and the dotted key. Building the initial
//! state from a valid scene is [`crate::setup::build::initial_state`].

mod split;
mod validate;

use crate::error::InputError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A whole scene, as written in the file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// `name`: the scene's name.
    pub name: String,
    /// `[domain]`.
    #[serde(default)]
    pub domain: DomainCfg,
    /// `[materials.NAME]`, by name.
    pub materials: BTreeMap<String, MaterialCfg>,
    /// `[[pairs]]`: contact coefficients per material pair.
    #[serde(default)]
    pub pairs: Vec<PairCfg>,
    /// `[bed]`.
    pub bed: Option<BedCfg>,
    /// `[ball]`.
    pub ball: Option<BallCfg>,
    /// `[breakage]`.
    pub breakage: Option<BreakageCfg>,
    /// `[[particles]]`.
    #[serde(default)]
    pub particles: Vec<ParticleCfg>,
    /// `[time]`.
    #[serde(default)]
    pub time: TimeCfg,
    /// `[run]`.
    #[serde(default)]
    pub run: RunCfg,
    /// `[output]`.
    pub output: Option<OutputCfg>,
}

/// `[output]` (dembreak's own section): extra output for watching impacts.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputCfg {
    /// Write a light frame (positions, radii, velocities, ids, size classes) every this many
    /// seconds of simulated time while the ball is in play, into `frames/` with
    /// `frames.xdmf`; omitted = none.
    pub frame_interval: Option<f64>,
}

/// `[domain]`: the box. `size` = periodic extent in x and y (m); omitted = unbounded.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DomainCfg {
    /// `domain.size`: periodic box lengths along x and y (m); omitted = unbounded.
    pub size: Option<[f64; 2]>,
    /// Material of the z = 0 plane; omitted = no floor.
    pub floor: Option<String>,
    /// Gravity vector (m/s²).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

impl Default for DomainCfg {
    fn default() -> Self {
        DomainCfg { size: None, floor: None, gravity: default_gravity() }
    }
}

/// `[materials.NAME]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialCfg {
    /// ρ (kg/m³)
    pub density: f64,
    /// Y (Pa)
    pub youngs_modulus: f64,
    /// ν (−), in (−1, 0.5)
    pub poisson_ratio: f64,
    /// `breakable` (default true).
    #[serde(default = "yes")]
    pub breakable: bool,
}

fn yes() -> bool {
    true
}

/// `[[pairs]]`: contact coefficients of one material pair.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairCfg {
    /// The two materials' names.
    pub materials: [String; 2],
    /// μ, sliding friction (−)
    pub friction: f64,
    /// μ_r, rolling friction (−)
    #[serde(default)]
    pub rolling_friction: f64,
    /// γ_n (s): multiplies the rate of change of the elastic normal force.
    #[serde(default)]
    pub normal_damping: f64,
}

/// `[bed]`: `count` spheres placed at random without overlap and settled under gravity.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BedCfg {
    /// `bed.material`.
    pub material: String,
    /// `bed.count`: number of spheres.
    pub count: u32,
    /// d (m)
    pub diameter: f64,
    /// `bed.seed`: seed of the random placement and of the run's RNG.
    pub seed: u64,
    /// Settling ends when every sphere's largest surface speed |v| + R|ω| is below this (m/s).
    #[serde(default = "default_settle_speed")]
    pub settle_speed: f64,
    /// Settling gives up (exit 1) after this much simulated time (s).
    #[serde(default = "default_settle_time")]
    pub settle_time: f64,
}

/// Default `bed.settle_speed` (m/s).
pub fn default_settle_speed() -> f64 {
    1e-4
}
/// Default `bed.settle_time` (s).
pub fn default_settle_time() -> f64 {
    20.0
}

/// Where the ball's centre is placed in x, y at each cycle's start.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum BallPosition {
    /// Above the box's centre.
    #[default]
    Centre,
    /// At a random x, y drawn from the run's RNG each cycle.
    Random,
}

/// `[ball]`: the striking sphere and its cycle.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BallCfg {
    /// `ball.material`.
    pub material: String,
    /// d (m)
    pub diameter: f64,
    /// Vertical speed on reaching the bed top (m/s).
    pub impact_speed: f64,
    /// Cycle length (s).
    pub period: f64,
    /// `ball.position`: `centre` or `random`.
    #[serde(default)]
    pub position: BallPosition,
    /// `ball.start`: where a strike starts (docs/physics.md, "The bed and the strike speed").
    /// Left out of written scenes at its default.
    #[serde(default, skip_serializing_if = "BallStart::is_clear")]
    pub start: BallStart,
}

/// `ball.start`: where the ball starts a strike.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BallStart {
    /// The gap above the first bed sphere on its path, raised clear of every sphere in flight
    /// there; it falls through the fliers above the bed, which may slow it.
    #[default]
    Clear,
    /// The gap above the first bed sphere on its path whatever flies there, at a speed that
    /// meets the bed at `impact_speed`; fliers it overlaps start with force-free offsets.
    AtBed,
}

impl BallStart {
    /// The default, raised clear of the fliers.
    pub fn is_clear(&self) -> bool {
        *self == BallStart::Clear
    }
}

/// Which contact openings are tested for breakage.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum BreakageEvents {
    /// Ball–particle contact openings only (strike events).
    #[default]
    Ball,
    /// Particle–particle openings too.
    All,
}

/// `[breakage]`: Vogel–Peukert probability and the fitted breakage function.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BreakageCfg {
    /// f_Mat (kg/(J·m))
    pub f_mat: f64,
    /// d·W_min (J·m/kg)
    pub d_w_min: f64,
    /// α = A·ln(d·W_m) + B: [A, B]
    pub alpha: [f64; 2],
    /// Sub-sieves as fractions of the feed diameter, largest first.
    #[serde(default = "default_sieves")]
    pub sieves: Vec<f64>,
    /// d_feed (m); defaults to the bed's diameter.
    pub feed_diameter: Option<f64>,
    /// `breakage.events`: `ball` or `all`.
    #[serde(default)]
    pub events: BreakageEvents,
    /// When a particle the draw breaks is replaced (docs/physics.md, "Breakage").
    #[serde(default)]
    pub replace_at: ReplaceAt,
    /// Crush spheres pressed deeper than their own radius (docs/physics.md, "Breakage").
    #[serde(default = "default_true")]
    pub crush: bool,
    /// How S is read (docs/physics.md, "Strength"): a draw per strike event, or a strength
    /// quantile each sphere draws once. Left out of written scenes at its default, so that the
    /// scenes of earlier members read the same.
    #[serde(default, skip_serializing_if = "Strength::is_event")]
    pub strength: Strength,
    /// What becomes of the mass passing the smallest sieve (docs/physics.md, "Fines"): the
    /// fines ledger, or spheres of the smallest class diameter.
    #[serde(default, skip_serializing_if = "Fines::is_ledger")]
    pub fines: Fines,
}

/// `breakage.fines`: where the mass below the smallest sieve class goes.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Fines {
    /// It leaves the simulation: its mass and momentum join the fines ledger.
    #[default]
    Ledger,
    /// It stays in play as spheres of the smallest class diameter, placed as the other
    /// fragments are; a remainder smaller than one such sphere goes to the ledger.
    Spheres,
}

impl Fines {
    /// The default, to the ledger.
    pub fn is_ledger(&self) -> bool {
        *self == Fines::Ledger
    }
}

/// `breakage.strength`: how the breakage probability S(W_m) decides a strike event.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Strength {
    /// A fresh uniform u from the run's stream at every strike event; it breaks if u < S. A
    /// sphere that survived is as breakable at the next event as before.
    #[default]
    Event,
    /// Each sphere draws its strength quantile u once, when it is born (feed or fragment); a
    /// strike event breaks it when S(W_m) ≥ u, with no draw. The weakest break first.
    Sphere,
}

impl Strength {
    /// The default, a draw per event.
    pub fn is_event(&self) -> bool {
        *self == Strength::Event
    }
}

fn default_true() -> bool {
    true
}

/// When a struck particle that the draw breaks is replaced by its fragments (docs/physics.md, "Breakage").
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum ReplaceAt {
    /// At peak compression: the particle is *doomed* at the strike event and replaced at the
    /// end of the first step in which its geometric ball overlap does not grow, or its ball
    /// contact closes. Until then it takes the ball's load like any sphere.
    #[default]
    Peak,
    /// In the step the ball contact opens (the particle carries no load before it breaks).
    Opening,
}

fn default_sieves() -> Vec<f64> {
    vec![0.5, 0.25, 0.16, 0.1]
}

/// `[[particles]]`: one explicit sphere.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParticleCfg {
    /// Material name.
    pub material: String,
    /// d (m).
    pub diameter: f64,
    /// Centre (m).
    pub position: [f64; 3],
    /// Velocity (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Angular velocity (rad/s).
    #[serde(default)]
    pub angular_velocity: [f64; 3],
}

/// `[time]`: `step_factor` × Rayleigh time of the smallest sphere, or a fixed `step` (s).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct TimeCfg {
    /// `time.step_factor`: dt over the smallest Rayleigh time present.
    pub step_factor: Option<f64>,
    /// `time.step`: a fixed dt (s).
    pub step: Option<f64>,
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RunCfg {
    /// What happens to a sphere pushed entirely below the floor: the guard stops the run
    /// (`error`, the default) or the sphere joins the fines (`drop`).
    #[serde(default)]
    pub lost: LostPolicy,
    /// Number of strikes (scenes with a ball).
    pub impacts: Option<u64>,
    /// Simulated time (s) for scenes without a ball.
    pub duration: Option<f64>,
    /// Write `checkpoints/impact-NNNNNN.h5` every this many strikes.
    pub checkpoint_every: Option<u64>,
    /// Seed of the run's RNG (ball positions, breakage draws).
    #[serde(default)]
    pub seed: u64,
}

/// `run.lost`: a sphere found entirely below the floor.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum LostPolicy {
    /// The guard stops the run (exit 1, `diagnostic.h5`).
    #[default]
    Error,
    /// The sphere leaves the simulation: its mass, momentum and energy join the fines (as
    /// LAMMPS's `thermo_modify lost warn` drops atoms that leave the box), counted in the
    /// cycle's `lost` stat and reported. For timing against peers that do the same.
    Drop,
}

/// The default `time.step_factor` (fraction of the smallest sphere's Rayleigh time).
pub const DEFAULT_STEP_FACTOR: f64 = 0.1;

/// How dt is chosen: the one rule for the scene's first step and every step after a change of
/// the particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepRule {
    /// `factor` × the smallest Rayleigh time present (follows breakage).
    Rayleigh(f64),
    /// A fixed dt (s).
    Fixed(f64),
}

impl StepRule {
    /// dt for spheres with these Rayleigh times (s); infinite for none under `Rayleigh`.
    pub fn dt(self, rayleigh_times: impl Iterator<Item = f64>) -> f64 {
        match self {
            StepRule::Fixed(dt) => dt,
            StepRule::Rayleigh(f) => f * rayleigh_times.fold(f64::INFINITY, f64::min),
        }
    }
}

/// Parse TOML text whose first line is line `first + 1` of `file`.
fn parse_table(text: &str, first: usize, file: &Path) -> Result<toml::Table, InputError> {
    text.parse().map_err(|e: toml::de::Error| {
        let line = e.span().map(|s| first + 1 + text[..s.start.min(text.len())].matches('\n').count());
        let key = line.map(|l| format!("line {l}")).unwrap_or_default();
        InputError::new(file, key, e.message().to_string())
    })
}

/// Deserialize a table of `file` at key `prefix` (empty for the document), errors naming the key.
fn deserialize<T: serde::de::DeserializeOwned>(table: toml::Table, file: &Path, prefix: &str) -> Result<T, InputError> {
    serde_path_to_error::deserialize(table).map_err(|e| {
        let path = e.path().to_string();
        let key = match (prefix, path.as_str()) {
            (p, ".") => p.to_string(),
            ("", _) => path,
            (p, _) => format!("{p}.{path}"),
        };
        InputError::new(file, key, e.inner().message().to_string())
    })
}

impl Scene {
    /// Parse and validate scene text. `file` names the source in error messages.
    ///
    /// The `[[particles]]` blocks are parsed one at a time ([`split`]), so a scene of many
    /// explicit spheres costs the memory of one block to parse, not several times its text.
    pub fn from_toml(text: &str, file: &Path) -> Result<Scene, InputError> {
        let scene = Scene::parse(text, file)?;
        scene.validate(file)?;
        Ok(scene)
    }

    /// Parse scene text, block by block where it can ([`split`]), without validating.
    fn parse(text: &str, file: &Path) -> Result<Scene, InputError> {
        Ok(match split::split(text) {
            Some((head, blocks)) => {
                let table = parse_table(&head, 0, file)?;
                if table.contains_key("particles") {
                    // `particles` also given in the head: the whole text says what is wrong.
                    Scene::parse_whole(text, file)?
                } else {
                    let mut scene: Scene = deserialize(table, file, "")?;
                    scene.particles = blocks
                        .iter()
                        .enumerate()
                        .map(|(k, b)| {
                            deserialize(parse_table(b.body, b.line + 1, file)?, file, &format!("particles[{k}]"))
                        })
                        .collect::<Result<_, _>>()?;
                    scene
                }
            }
            None => Scene::parse_whole(text, file)?,
        })
    }

    /// Parse scene text as one document, without validating.
    fn parse_whole(text: &str, file: &Path) -> Result<Scene, InputError> {
        deserialize(parse_table(text, 0, file)?, file, "")
    }

    /// Read, parse and validate a scene file.
    pub fn load(path: &Path) -> Result<Scene, InputError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read scene: {e}")))?;
        Scene::from_toml(&text, path)
    }

    /// Material names in index order (the order of `/particles/material` indices).
    pub fn material_names(&self) -> Vec<String> {
        self.materials.keys().cloned().collect()
    }

    /// Index of a material by name.
    pub fn material_index(&self, name: &str) -> Option<u32> {
        self.materials.keys().position(|k| k == name).map(|i| i as u32)
    }

    /// The pair entry for two materials, in either order.
    pub fn pair(&self, a: &str, b: &str) -> Option<&PairCfg> {
        self.pairs
            .iter()
            .find(|p| (p.materials[0] == a && p.materials[1] == b) || (p.materials[0] == b && p.materials[1] == a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Block by block or whole, a scene parses to the same value or the same error.
    fn same(text: &str) {
        let file = Path::new("t.toml");
        let (a, b) = (Scene::parse(text, file), Scene::parse_whole(text, file));
        match (a, b) {
            (Ok(a), Ok(b)) => assert_eq!(a, b),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            (a, b) => panic!("block by block {a:?}, whole {b:?}"),
        }
    }

    #[test]
    fn block_by_block_parse_is_the_whole_parse() {
        let mut n = 0;
        for dir in ["data/scenes", "data/bad"] {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
            for e in std::fs::read_dir(&dir).unwrap() {
                let path = e.unwrap().path();
                if path.extension().is_some_and(|x| x == "toml") {
                    same(&std::fs::read_to_string(&path).unwrap());
                    n += 1;
                }
            }
        }
        assert!(n > 20, "{n} scene files");
        let text =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/bad/particles-overlap.toml"))
                .unwrap();
        assert!(split::split(&text).is_some(), "the fixture has particle blocks");
        // Errors inside blocks: a syntax error (its line), an unknown key, a wrong type, a
        // missing key, each in the second of three spheres; and particles given twice.
        let sphere = "[[particles]]\nmaterial = \"m\"\ndiameter = 0.01\nposition = [0.1, 0.1, 0.1]\n";
        let head = "name = \"t\"\n[materials.m]\ndensity = 2500.0\nyoungs_modulus = 1e7\npoisson_ratio = 0.3\n";
        for bad in ["diameter = = 1\n", "colour = 1\n", "velocity = \"fast\"\n", ""] {
            let second =
                if bad.is_empty() { "[[particles]]\nmaterial = \"m\"\n".to_string() } else { format!("{sphere}{bad}") };
            let text = format!("{head}{sphere}{second}[time]\nstep = 1e-6\n{sphere}");
            assert!(split::split(&text).is_some());
            same(&text);
        }
        same(&format!("{head}particles = []\n{sphere}"));
        same(&format!("{head}{sphere}velocity = [\n  1.0,\n  2.0, 3.0]\n{sphere}"));
    }
}
