//! What a run derives from its scene once (not saved: rebuilt from the scene text): the
//! [`Setup`] (domain, pair table, materials, time-step rule, breakage law and options) and,
//! in [`build`], the initial state.

pub mod build;

use crate::breakage::BreakageLaw;
use crate::contact::{rayleigh_time, Features, MaterialProps, PairParams, PairTable};
use crate::domain::Domain;
use crate::scene::{BreakageEvents, ReplaceAt, Scene};
use glam::DVec3;

/// Default skin of the pair list, as a fraction of the smallest full radius present: every
/// sphere's margin is at least half of it.
pub const SKIN_FACTOR: f64 = 0.5;
use crate::scene::StepRule;

/// Everything derived from the scene once: not saved, rebuilt from the scene text.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The scene, parsed and validated.
    pub scene: Scene,
    /// The scene text as given (saved in checkpoints).
    pub scene_toml: String,
    /// The box, floor and gravity.
    pub domain: Domain,
    /// Contact coefficients by material pair.
    pub table: PairTable,
    /// Contact slots in use.
    pub features: Features,
    /// Materials by index.
    pub materials: Vec<MaterialProps>,
    /// How dt is chosen.
    pub step_rule: StepRule,
    /// Pair-list skin as a fraction of the smallest full radius ([`SKIN_FACTOR`]).
    pub skin_factor: f64,
    /// Breakage law, for scenes with `[breakage]`.
    pub breakage: Option<BreakageLaw>,
    /// Particle–particle contact openings are tested for breakage (`breakage.events = "all"`).
    pub contact_events: bool,
    /// When struck particles that break are replaced (`breakage.replace_at`).
    pub replace_at: ReplaceAt,
    /// Crush spheres pressed deeper than their radius (`breakage.crush`).
    pub crush: bool,
    /// The size classes of the outputs (sieves and feed diameter).
    pub classes: crate::io::csv::SizeClasses,
}

impl Setup {
    /// Drop the scene's parsed particle list once the state holds the particles: nothing reads
    /// it again (the size classes and the feed diameter were derived in [`Setup::from_scene`];
    /// snapshots store the scene's text). At 81,600 spheres it held 14 MB.
    pub(crate) fn forget_particles(&mut self) {
        self.scene.particles = Vec::new();
    }

    /// Derive everything from a valid scene and its text.
    pub fn from_scene(scene: Scene, scene_toml: String) -> Setup {
        let table = pair_table(&scene);
        let features = table.features();
        let domain = Domain {
            size: scene.domain.size,
            floor: scene.domain.floor.as_deref().and_then(|f| scene.material_index(f)),
            gravity: DVec3::from_array(scene.domain.gravity),
        };
        let materials = scene
            .materials
            .values()
            .map(|m| MaterialProps {
                density: m.density,
                youngs_modulus: m.youngs_modulus,
                poisson_ratio: m.poisson_ratio,
                breakable: m.breakable,
            })
            .collect();
        let step_rule = scene.step_rule();
        let feed = scene.bed.as_ref().map(|b| b.diameter).unwrap_or(0.0);
        let breakage = scene.breakage.as_ref().map(|b| BreakageLaw::from_cfg(b, feed));
        let contact_events = scene.breakage.as_ref().is_some_and(|b| b.events == BreakageEvents::All);
        let replace_at = scene.breakage.as_ref().map_or(ReplaceAt::Opening, |b| b.replace_at);
        let crush = scene.breakage.as_ref().is_some_and(|b| b.crush);
        let classes = crate::io::csv::SizeClasses::of_scene(&scene);
        Setup {
            classes,
            scene,
            scene_toml,
            domain,
            table,
            features,
            materials,
            step_rule,
            skin_factor: SKIN_FACTOR,
            breakage,
            contact_events,
            replace_at,
            crush,
        }
    }

    /// The kernels' switches for this scene: its contact slots, particle–particle openings
    /// (`contact_events`), sibling offsets (a scene that breaks particles) and the floor.
    pub fn switches(&self) -> crate::contact::Switches {
        crate::contact::Switches {
            features: self.features,
            openings: self.contact_events,
            offsets: self.breakage.is_some(),
            floor: self.domain.floor.is_some(),
        }
    }

    /// dt for the particles present (docs/physics.md, "The physics").
    pub fn dt_for(&self, radius: &[f64], material: &[u32]) -> f64 {
        self.step_rule.dt(radius.iter().zip(material).map(|(&r, &m)| {
            let mp = &self.materials[m as usize];
            rayleigh_time(r, mp.density, mp.youngs_modulus, mp.poisson_ratio)
        }))
    }
}

/// Mix every pair of the scene's materials. Pairs without a `[[pairs]]` entry (which
/// validation allows only for materials that never meet) get zero coefficients.
pub fn pair_table(scene: &Scene) -> PairTable {
    let mats: Vec<_> = scene.materials.iter().collect();
    let n = mats.len();
    let mut table = vec![PairParams::default(); n * n];
    for (a, (na, ma)) in mats.iter().enumerate() {
        for (b, (nb, mb)) in mats.iter().enumerate() {
            let (mu, mu_r, gamma) = scene
                .pair(na, nb)
                .map(|p| (p.friction, p.rolling_friction, p.normal_damping))
                .unwrap_or((0.0, 0.0, 0.0));
            table[a * n + b] = PairParams::mix(
                [ma.youngs_modulus, mb.youngs_modulus],
                [ma.poisson_ratio, mb.poisson_ratio],
                mu,
                mu_r,
                gamma,
            );
        }
    }
    PairTable::from_entries(n, table)
}
