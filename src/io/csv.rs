//! `impacts.csv` (one row per strike) and `collisions.csv` (one row per strike event).
//! Columns and units: README, "What run writes".

use crate::scene::Scene;
use crate::state::StrikeEvent;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Size classes by sieve (README, "Analysis"): class k holds `s_k d_feed < d ≤ s_{k−1} d_feed`
/// (s_0 = ∞); a last class holds `d ≤ s_last d_feed` (the smallest fragments).
#[derive(Debug, Clone, PartialEq)]
pub struct SizeClasses {
    /// Sieve sizes as fractions of d_feed, largest first.
    pub sieves: Vec<f64>,
    /// d_feed (m).
    pub feed_diameter: f64,
}

impl SizeClasses {
    /// Size classes of a scene (sieves of `[breakage]`, or the default sieves, times d_feed).
    pub fn of_scene(scene: &Scene) -> SizeClasses {
        let (sieves, feed) = match &scene.breakage {
            Some(b) => (b.sieves.clone(), b.feed_diameter.or(scene.bed.as_ref().map(|b| b.diameter))),
            None => (vec![0.5, 0.25, 0.16, 0.1], scene.bed.as_ref().map(|b| b.diameter)),
        };
        let feed = feed.unwrap_or_else(|| scene.particles.iter().map(|p| p.diameter).fold(0.0, f64::max));
        SizeClasses { sieves, feed_diameter: feed }
    }

    /// Column names: `mass_<lower sieve>`, then `mass_0` for the smallest class.
    pub fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = self.sieves.iter().map(|s| format!("mass_{s}")).collect();
        c.push("mass_0".into());
        c
    }

    /// Class index of a diameter (0 = top size). Edges carry a 1e-9 relative tolerance so a
    /// fragment of exactly `s_k d_feed` falls in the class below sieve k.
    pub fn class_of(&self, d: f64) -> usize {
        crate::breakage::size_class(&self.sieves, self.feed_diameter, d)
    }

    /// Mass per class (kg).
    pub fn masses(&self, diameter: impl Iterator<Item = f64>, mass: &[f64]) -> Vec<f64> {
        let mut m = vec![0.0; self.sieves.len() + 1];
        for (d, mk) in diameter.zip(mass) {
            m[self.class_of(d)] += mk;
        }
        m
    }
}

/// One `impacts.csv` row.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpactRow {
    /// Strikes completed.
    pub impact: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Particles present.
    pub particles: usize,
    /// Strike events in the strike.
    pub collisions: usize,
    /// Breakages in the strike.
    pub breakages: usize,
    /// Particles + fines (kg).
    pub total_mass: f64,
    /// Fines (kg).
    pub fines_mass: f64,
    /// Top-size mass (kg).
    pub top_mass: f64,
    /// Deepest overlap over the smaller radius in the strike.
    pub max_overlap_ratio: f64,
    /// Kinetic energy of the particles at the strike's end (J).
    pub kinetic_energy: f64,
    /// Mass per size class (kg), top first.
    pub class_mass: Vec<f64>,
    /// The ball's kinetic energy at the strike's start (J).
    pub ball_energy_in: f64,
    /// The ball's kinetic energy when it left play, or at the cycle's end if it did not (J).
    pub ball_energy_out: f64,
    /// Σ `released_energy` over the strike's breakages: the fracture sink (J).
    pub breakage_energy: f64,
    /// Σ E_c over the strike's breakages (J).
    pub collision_energy: f64,
    /// Particles touching nothing and above the bed top at the cycle's end.
    pub airborne: usize,
    /// Largest particle speed at the cycle's end (m/s).
    pub max_speed: f64,
    /// Breakages placed by the crushed-parent fallback (neighbours as relatives).
    pub crushed_placements: u64,
    /// Breakages placed with offsets against the ball or the floor too.
    pub offset_placements: u64,
    /// Breakages not applied (no place for a fragment).
    pub placement_skips: u64,
    /// Height the ball was raised at placement to clear spheres in flight (m).
    pub ball_raised: f64,
    /// Spheres crushed in the strike, and their contacts' elastic energy (J).
    pub crushed: u64,
    /// Elastic energy of the crushed spheres' contacts (J).
    pub crush_energy: f64,
    /// Most spheres engulfed at once in the strike.
    pub engulfed: u64,
    /// Breakages where fragments without a place joined the fines.
    pub fines_placements: u64,
    /// Highest sphere top in the bed at the cycle's start (m).
    pub bed_top: f64,
    /// The ball's speed when it first touched a bed sphere (m/s); `None` if it touched none.
    pub ball_speed_at_bed: Option<f64>,
    /// The ball's kinetic energy then (J).
    pub ball_energy_at_bed: Option<f64>,
    /// Strike events on spheres outside the bed before the ball reached it.
    pub flier_strikes: u64,
    /// Share of the particle mass outside the bed at the cycle's start.
    pub flier_mass_share: f64,
    /// The ball was held to reach the bed at `impact_speed` (0 or 1).
    pub ball_held: u64,
    /// Top-size spheres that left the class by channel: struck, crushed, to fines, lost.
    pub top_losses: [u64; 4],
    /// The energy ledger at the cycle's end, in [`LEDGER_COLUMNS`] order (J).
    pub ledger: Vec<f64>,
    /// Size-class changes by channel in the strike (`losses.csv`).
    pub losses: crate::state::Losses,
}

/// The energy ledger's `impacts.csv` columns (J): current kinetic, potential and elastic
/// energy; cumulative dissipation by normal damping, tangential friction and damping, rolling
/// resistance; energy removed with fines; fracture sink; crush energy; injected by commits;
/// ball energy added and removed; the residual.
pub const LEDGER_COLUMNS: &str = "e_kinetic,e_potential,e_elastic,e_damping,e_friction,e_rolling,e_fines,e_sink,e_crush,e_injected,e_ball_added,e_ball_removed,energy_residual";

/// `impacts.csv` columns after the per-class masses.
pub const IMPACT_EXTRA: &str = "ball_energy_in,ball_energy_out,breakage_energy,collision_energy,airborne,max_speed,crushed_placements,offset_placements,placement_skips,ball_raised,crushed,crush_energy,engulfed,fines_placements,bed_top,ball_speed_at_bed,ball_energy_at_bed,flier_strikes,flier_mass_share,ball_held,top_struck,top_crushed,top_to_fines,top_lost";

/// `losses.csv` columns.
pub const LOSSES_HEADER: &str = "impact,class,channel,count,mass";

/// The run's open CSV files, `impacts.csv`, `collisions.csv` and `losses.csv`.
pub struct CsvOut {
    impacts: BufWriter<File>,
    collisions: BufWriter<File>,
    losses: BufWriter<File>,
    /// Class names for `losses.csv` (the `mass_` columns' suffixes).
    class_names: Vec<String>,
    /// Number of sieves (per-sieve fragment columns).
    sieves: usize,
}

impl CsvOut {
    /// Create both files with headers, or (append = true) open them to add rows.
    pub fn open(dir: &Path, classes: &SizeClasses, append: bool) -> std::io::Result<CsvOut> {
        let open = |name: &str| -> std::io::Result<(BufWriter<File>, bool)> {
            let path = dir.join(name);
            let fresh = !append || !path.exists();
            let f = std::fs::OpenOptions::new().create(true).append(!fresh).write(true).truncate(fresh).open(path)?;
            Ok((BufWriter::new(f), fresh))
        };
        let (mut impacts, fresh_i) = open("impacts.csv")?;
        let (mut collisions, fresh_c) = open("collisions.csv")?;
        let (mut losses, fresh_l) = open("losses.csv")?;
        if fresh_l {
            writeln!(losses, "{LOSSES_HEADER}")?;
        }
        if fresh_i {
            writeln!(
                impacts,
                "impact,time,particles,collisions,breakages,total_mass,fines_mass,top_mass,max_overlap_ratio,kinetic_energy,{},{IMPACT_EXTRA},{LEDGER_COLUMNS}",
                classes.columns().join(",")
            )?;
        }
        if fresh_c {
            writeln!(
                collisions,
                "impact,time,particle_id,diameter,normal_speed,specific_energy,energy,broke,fragments,injected_energy,released_energy,{}",
                classes.sieves.iter().map(|s| format!("fragments_{s}")).collect::<Vec<_>>().join(",")
            )?;
        }
        let class_names = classes.columns().iter().map(|c| c.trim_start_matches("mass_").to_string()).collect();
        Ok(CsvOut { impacts, collisions, losses, class_names, sieves: classes.sieves.len() })
    }

    /// Write one strike's rows and flush both files.
    pub fn write_strike(&mut self, row: &ImpactRow, events: &[StrikeEvent]) -> std::io::Result<()> {
        let masses: Vec<String> = row.class_mass.iter().map(|m| format!("{m:e}")).collect();
        writeln!(
            self.impacts,
            "{},{:e},{},{},{},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{:e},{},{:e},{},{},{},{:e},{},{:e},{},{},{:e},{},{},{},{:e},{},{},{}",
            row.impact,
            row.time,
            row.particles,
            row.collisions,
            row.breakages,
            row.total_mass,
            row.fines_mass,
            row.top_mass,
            row.max_overlap_ratio,
            row.kinetic_energy,
            masses.join(","),
            row.ball_energy_in,
            row.ball_energy_out,
            row.breakage_energy,
            row.collision_energy,
            row.airborne,
            row.max_speed,
            row.crushed_placements,
            row.offset_placements,
            row.placement_skips,
            row.ball_raised,
            row.crushed,
            row.crush_energy,
            row.engulfed,
            row.fines_placements,
            row.bed_top,
            row.ball_speed_at_bed.map(|v| format!("{v:e}")).unwrap_or_default(),
            row.ball_energy_at_bed.map(|v| format!("{v:e}")).unwrap_or_default(),
            row.flier_strikes,
            row.flier_mass_share,
            row.ball_held,
            row.top_losses.map(|n| n.to_string()).join(","),
            row.ledger.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(","),
        )?;
        for e in events {
            let by_sieve: Vec<String> = e.fragments_by_sieve[..self.sieves].iter().map(|n| n.to_string()).collect();
            writeln!(
                self.collisions,
                "{},{:e},{},{:e},{:e},{:e},{:e},{},{},{:e},{:e},{}",
                e.impact,
                e.time,
                e.particle_id,
                e.diameter,
                e.normal_speed,
                e.specific_energy,
                e.energy,
                e.broke as u8,
                e.fragments,
                e.injected_energy,
                e.released_energy,
                by_sieve.join(",")
            )?;
        }
        for (class, name) in self.class_names.iter().enumerate() {
            for (channel, channel_name) in crate::state::CHANNELS {
                let (count, mass) = row.losses.get(class, channel);
                writeln!(self.losses, "{},{name},{channel_name},{count},{mass:e}", row.impact)?;
            }
        }
        self.impacts.flush()?;
        self.collisions.flush()?;
        self.losses.flush()
    }
}
