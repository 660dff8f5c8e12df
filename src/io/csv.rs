//! `impacts.csv` (one row per strike) and `collisions.csv` (one row per strike event).
//! Columns and units: README, "What run writes".

use crate::scene::Scene;
use crate::state::StrikeEvent;
use std::fs::File;
use std::io::Write;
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

/// The three CSV outputs of a run, in the order a strike's rows are appended (`impacts.csv`
/// last: a strike counts as written once its row there is complete).
pub const FILES: [&str; 3] = ["collisions.csv", "losses.csv", "impacts.csv"];

/// Cut a CSV back to its header and the complete rows whose first column (the strike) is
/// ≤ `impact`; a last line without its newline, or a row with another number of fields than
/// the header, is a half-written row and goes too. Returns the rows removed. A missing file
/// is left missing.
pub fn cut(path: &Path, impact: u64) -> std::io::Result<usize> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let Some((header, rows)) = complete_rows(&text) else { return Ok(0) };
    let mut out = format!("{header}\n");
    let mut kept = 0;
    for line in rows.filter(|l| l.split(',').next().and_then(|v| v.parse::<u64>().ok()).is_some_and(|n| n <= impact)) {
        out.push_str(line);
        out.push('\n');
        kept += 1;
    }
    if out.len() != text.len() {
        crate::io::atomic::write_atomic(path, out.as_bytes())?;
    }
    Ok(text.lines().count() - 1 - kept)
}

/// A CSV's header and its complete rows: a row cut short by a kill (a last line without its
/// newline, or a row with another number of fields than the header) is not one. `None` for an
/// empty text.
pub fn complete_rows(text: &str) -> Option<(&str, impl Iterator<Item = &str>)> {
    let mut lines = text.split_inclusive('\n');
    let header = lines.next()?.trim_end();
    let width = header.split(',').count();
    let rows = lines.filter(move |l| l.ends_with('\n') && l.trim_end().split(',').count() == width).map(str::trim_end);
    Some((header, rows))
}

/// The run's open CSV files, `impacts.csv`, `collisions.csv` and `losses.csv` (in [`FILES`]
/// order).
pub struct CsvOut {
    files: [(File, std::path::PathBuf); 3],
    /// Each file's column names (for naming a non-finite value).
    columns: [Vec<String>; 3],
    /// Class names for `losses.csv` (the `mass_` columns' suffixes).
    class_names: Vec<String>,
    /// Number of sieves (per-sieve fragment columns).
    sieves: usize,
}

impl CsvOut {
    /// Create the files with headers, or (append = true) open them to add rows.
    pub fn open(dir: &Path, classes: &SizeClasses, append: bool) -> anyhow::Result<CsvOut> {
        use anyhow::Context;
        let headers = [
            format!(
                "impact,time,particle_id,diameter,normal_speed,specific_energy,energy,broke,fragments,injected_energy,released_energy,{}\n",
                classes.sieves.iter().map(|s| format!("fragments_{s}")).collect::<Vec<_>>().join(",")
            ),
            format!("{LOSSES_HEADER}\n"),
            format!(
                "impact,time,particles,collisions,breakages,total_mass,fines_mass,top_mass,max_overlap_ratio,kinetic_energy,{},{IMPACT_EXTRA},{LEDGER_COLUMNS}\n",
                classes.columns().join(",")
            ),
        ];
        let open = |name: &str, header: &str| -> anyhow::Result<(File, std::path::PathBuf)> {
            let path = dir.join(name);
            let fresh = !append || !path.exists();
            if fresh {
                crate::io::atomic::write_atomic(&path, header.as_bytes())
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            let f = std::fs::OpenOptions::new()
                .append(true)
                .open(&path)
                .with_context(|| format!("cannot open {}", path.display()))?;
            Ok((f, path))
        };
        let files = [open(FILES[0], &headers[0])?, open(FILES[1], &headers[1])?, open(FILES[2], &headers[2])?];
        let columns = headers.map(|h| h.trim_end().split(',').map(str::to_string).collect());
        let class_names = classes.columns().iter().map(|c| c.trim_start_matches("mass_").to_string()).collect();
        Ok(CsvOut { files, columns, class_names, sieves: classes.sieves.len() })
    }

    /// One strike's rows, formatted, in [`FILES`] order.
    pub fn format_strike(&self, row: &ImpactRow, events: &[StrikeEvent]) -> StrikeRows {
        StrikeRows([self.collision_rows(events), self.loss_rows(row), impact_row_text(row)])
    }

    /// The first value of a strike's rows that is not finite (`inf`, `NaN`), named by file and
    /// column: the strike's books went wrong even if every particle is finite.
    pub fn first_non_finite(&self, rows: &StrikeRows) -> Option<String> {
        for ((text, columns), file) in rows.0.iter().zip(&self.columns).zip(FILES) {
            for line in text.lines() {
                for (cell, column) in line.split(',').zip(columns) {
                    if cell.parse::<f64>().is_ok_and(|v| !v.is_finite()) {
                        return Some(format!("{file} column {column} = {cell}"));
                    }
                }
            }
        }
        None
    }

    /// Append one strike's rows to the three files. Each file's rows go in one write; if any
    /// write fails (a full disk), every file is cut back to its length before the strike, so
    /// no half row is left, and the error names the file.
    pub fn write_strike(&mut self, rows: &StrikeRows) -> anyhow::Result<()> {
        let texts = &rows.0;
        let mut lengths = [0u64; 3];
        for (k, (f, path)) in self.files.iter().enumerate() {
            lengths[k] = f.metadata().map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?.len();
        }
        for (k, text) in texts.iter().enumerate() {
            if let Err(e) = append(&mut self.files[k], text) {
                for (j, (f, _)) in self.files.iter().enumerate().take(k + 1) {
                    let _ = f.set_len(lengths[j]);
                }
                return Err(anyhow::anyhow!("cannot write {}: {e}", self.files[k].1.display()));
            }
        }
        Ok(())
    }

    fn collision_rows(&self, events: &[StrikeEvent]) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        for e in events {
            let by_sieve: Vec<String> = e.fragments_by_sieve[..self.sieves].iter().map(|n| n.to_string()).collect();
            let _ = writeln!(
                t,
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
            );
        }
        t
    }

    fn loss_rows(&self, row: &ImpactRow) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        for (class, name) in self.class_names.iter().enumerate() {
            for (channel, channel_name) in crate::state::CHANNELS {
                let (count, mass) = row.losses.get(class, channel);
                let _ = writeln!(t, "{},{name},{channel_name},{count},{mass:e}", row.impact);
            }
        }
        t
    }
}

/// One strike's formatted rows, in [`FILES`] order ([`CsvOut::format_strike`]).
pub struct StrikeRows([String; 3]);

/// Append `text` to an open CSV in one write (the test hook of [`crate::io::fault`] can kill
/// the process half-way through).
fn append((f, path): &mut (File, std::path::PathBuf), text: &str) -> std::io::Result<()> {
    let (head, tail) = text.as_bytes().split_at(text.len() / 2);
    f.write_all(head)?;
    crate::io::fault::hit("csv", path);
    f.write_all(tail)
}

/// One strike's `impacts.csv` row, with its newline.
fn impact_row_text(row: &ImpactRow) -> String {
    let masses: Vec<String> = row.class_mass.iter().map(|m| format!("{m:e}")).collect();
    format!(
        "{},{:e},{},{},{},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{:e},{},{:e},{},{},{},{:e},{},{:e},{},{},{:e},{},{},{},{:e},{},{},{}\n",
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
    )
}
