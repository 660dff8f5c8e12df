//! `dembreak analyze DIR... [--out OUT]`: breakage kinetics, energy spectra, size
//! distributions, a population-balance check and the study's figures, from run folders.
//!
//! Folders whose scenes are equal apart from their seeds (`bed.seed`, `run.seed`) and run
//! lengths (`run.impacts`, `run.checkpoint_every`) form an *ensemble*; one call may hold several
//! (the study's four runs). Per ensemble (SPEC §7):
//!
//! * the top-size series `y = ln(m₁/m₁(0))` against grinding time `t = strikes × period`,
//!   where `m₁(0)` is the feed mass (the feed is top size); points with `m₁ = 0` are dropped
//!   and counted;
//! * the first-order fit over the early part ([`fit::early_points`]: the first third of each
//!   seed's points, at least two) and the Bilgili–Scarlett fit over all points, on the pooled
//!   points of the seeds, with 95 % intervals from a bootstrap over seeds ([`fit::bootstrap`]);
//! * collision-energy densities per strike (log bins), cumulative size distributions per
//!   strike, and across ensembles λ against the strike energy `E = ½V²` with an exponential fit;
//! * the batch-grinding PBM ([`pbm`]) with selection rates from the first strikes' observed
//!   breakage and the breakage matrix from the observed fragments, integrated forward and set
//!   against the DEM's class masses strike by strike.
//!
//! Outputs in OUT: `kinetics.csv`, `kinetics.md`, `runs.csv`, `study.md`, `energy_pdf.csv`,
//! `psd.csv`, `pbm.csv`, `lambda_energy.csv` and PNG plots. A run too degenerate to fit (top size
//! gone after one strike, fewer than three usable points, no breakage) gets a one-line warning
//! and empty fit fields; a folder that is not a run, or a call with no usable run, is bad input.

pub mod fit;
pub mod pbm;
pub mod plot;

use crate::error::InputError;
use crate::io::csv::SizeClasses;
use crate::scene::Scene;
use anyhow::Context;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Strikes whose breakage gives the PBM's selection rates: the first third, at least 3.
pub fn pbm_window(strikes: usize) -> usize {
    strikes.div_ceil(3).max(3).min(strikes)
}

/// One strike's row of `impacts.csv`, the columns analyze reads.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StrikeRow {
    /// Strikes completed (`impact`).
    pub impact: u64,
    /// Particles present (`particles`).
    pub particles: f64,
    /// Breakages in the strike (`breakages`).
    pub breakages: f64,
    /// Top-size mass (kg, `top_mass`).
    pub top_mass: f64,
    /// Fines mass (kg, `fines_mass`).
    pub fines_mass: f64,
    /// Particles + fines (kg, `total_mass`).
    pub total_mass: f64,
    /// Mass per size class (kg), top first, the smallest class last.
    pub class_mass: Vec<f64>,
    /// Optional columns (absent in older runs: NaN).
    pub airborne: f64,
    /// Largest particle speed (m/s, `max_speed`).
    pub max_speed: f64,
    /// The ball's kinetic energy when placed (J, `ball_energy_in`).
    pub ball_energy_in: f64,
    /// The ball's kinetic energy when it left play (J, `ball_energy_out`).
    pub ball_energy_out: f64,
    /// Fracture sink of the strike's breakages (J, `breakage_energy`).
    pub breakage_energy: f64,
    /// Strike energy E_c of the broken particles (J, `collision_energy`).
    pub collision_energy: f64,
}

/// One strike event of `collisions.csv`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EventRow {
    /// Strike the event belongs to (`impact`).
    pub impact: u64,
    /// Diameter of the struck particle (m).
    pub diameter: f64,
    /// W_m = ½ V_n² (J/kg).
    pub specific_energy: f64,
    /// E_c = W_m m (J).
    pub energy: f64,
    /// The particle broke.
    pub broke: bool,
    /// Fragments per sieve (empty in older runs).
    pub fragments_by_sieve: Vec<f64>,
}

/// A run folder, read.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run folder.
    pub dir: PathBuf,
    /// Its name in the outputs (the folder name).
    pub label: String,
    /// The run's scene (its `scene.toml`).
    pub scene: Scene,
    /// The scene with seeds and run lengths removed: equal keys form an ensemble.
    pub ensemble_key: String,
    /// The ensemble key without the strike speed: ensembles that differ only in it are compared
    /// in λ against energy.
    pub series_key: String,
    /// `bed.seed`.
    pub seed: u64,
    /// `ball.period` (s).
    pub period: f64,
    /// `ball.impact_speed` (m/s).
    pub impact_speed: f64,
    /// The scene's size classes.
    pub classes: SizeClasses,
    /// `impacts.csv`, one row per strike.
    pub strikes: Vec<StrikeRow>,
    /// `collisions.csv`, one row per strike event.
    pub events: Vec<EventRow>,
    /// Wall time (s) and outcome, from `study.txt` (scripts/study.sh) or `run.json`.
    pub wall_s: Option<f64>,
    /// How the run ended (`finished`, or the reason it stopped).
    pub outcome: String,
}

/// A parsed CSV: header names and rows of fields.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn read(path: &Path) -> Result<Table, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read: {e}")))?;
        let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty());
        let header: Vec<String> =
            lines.next().ok_or_else(|| InputError::new(path, "", "empty file"))?.split(',').map(String::from).collect();
        let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
        if let Some((k, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != header.len()) {
            return Err(InputError::new(
                path,
                format!("line {}", k + 2),
                format!("{} fields, header has {}", r.len(), header.len()),
            ));
        }
        Ok(Table { header, rows })
    }

    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Column `name` as numbers; NaN for every row when the column is absent (optional ones).
    fn numbers(&self, path: &Path, name: &str, required: bool) -> Result<Vec<f64>, InputError> {
        match self.col(name) {
            Some(c) => self
                .rows
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    r[c].trim().parse::<f64>().map_err(|_| {
                        InputError::new(
                            path,
                            format!("line {} column {name}", k + 2),
                            format!("not a number: {:?}", r[c]),
                        )
                    })
                })
                .collect(),
            None if required => Err(InputError::new(path, name, "missing column")),
            None => Ok(vec![f64::NAN; self.rows.len()]),
        }
    }
}

/// The scene of a run folder: `scene.toml`, or the scene stored in its newest snapshot.
fn scene_text(dir: &Path) -> Result<String, InputError> {
    let file = dir.join("scene.toml");
    if file.exists() {
        return std::fs::read_to_string(&file).map_err(|e| InputError::new(&file, "", format!("cannot read: {e}")));
    }
    let mut snaps: Vec<PathBuf> =
        ["final.h5", "interrupted.h5"].iter().map(|n| dir.join(n)).filter(|p| p.exists()).collect();
    if let Ok(rd) = std::fs::read_dir(dir.join("checkpoints")) {
        let mut c: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        c.sort();
        snaps.extend(c.into_iter().rev());
    }
    let snap = snaps
        .first()
        .ok_or_else(|| InputError::new(dir, "scene.toml", "not a run folder: no scene.toml and no snapshot"))?;
    crate::io::checkpoint::read_scene_toml(snap)
}

/// The scene text with the named keys removed, as a canonical string.
fn key_without(table: &toml::Table, remove: &[(&str, &str)]) -> String {
    let mut t = table.clone();
    for (section, key) in remove {
        if section.is_empty() {
            t.remove(*key);
        } else if let Some(toml::Value::Table(s)) = t.get_mut(*section) {
            s.remove(*key);
        }
    }
    toml::to_string(&t).unwrap_or_default()
}

impl RunData {
    /// Read a run folder. Not a run (no `impacts.csv`, no scene, no ball): bad input.
    pub fn read(dir: &Path) -> Result<RunData, InputError> {
        let impacts_path = dir.join("impacts.csv");
        if !impacts_path.exists() {
            return Err(InputError::new(dir, "impacts.csv", "not a run folder (no impacts.csv)"));
        }
        let text = scene_text(dir)?;
        let label_path = dir.join("scene.toml");
        let scene = Scene::from_toml(&text, &label_path)?;
        let ball = scene
            .ball
            .as_ref()
            .ok_or_else(|| InputError::new(dir, "ball", "the run's scene has no [ball]: nothing to analyse"))?;
        let (period, impact_speed) = (ball.period, ball.impact_speed);
        let table: toml::Table = text.parse().map_err(|_| InputError::new(&label_path, "", "cannot parse"))?;
        let seeds = [("bed", "seed"), ("run", "seed"), ("run", "impacts"), ("run", "checkpoint_every")];
        let ensemble_key = key_without(&table, &seeds);
        let mut series = seeds.to_vec();
        series.extend([("", "name"), ("ball", "impact_speed")]);
        let series_key = key_without(&table, &series);
        let seed = scene.bed.as_ref().map_or(scene.run.seed, |b| b.seed);
        let classes = crate::io::csv::SizeClasses::of_scene(&scene);

        let t = Table::read(&impacts_path)?;
        let p = &impacts_path;
        let impact = t.numbers(p, "impact", true)?;
        let particles = t.numbers(p, "particles", true)?;
        let breakages = t.numbers(p, "breakages", true)?;
        let top = t.numbers(p, "top_mass", true)?;
        let fines = t.numbers(p, "fines_mass", true)?;
        let total = t.numbers(p, "total_mass", true)?;
        let class_cols: Vec<Vec<f64>> =
            classes.columns().iter().map(|c| t.numbers(p, c, true)).collect::<Result<_, _>>()?;
        let opt = |n: &str| t.numbers(p, n, false);
        let (air, speed, e_in, e_out, sink, ec) = (
            opt("airborne")?,
            opt("max_speed")?,
            opt("ball_energy_in")?,
            opt("ball_energy_out")?,
            opt("breakage_energy")?,
            opt("collision_energy")?,
        );
        let strikes = (0..t.rows.len())
            .map(|k| StrikeRow {
                impact: impact[k] as u64,
                particles: particles[k],
                breakages: breakages[k],
                top_mass: top[k],
                fines_mass: fines[k],
                total_mass: total[k],
                class_mass: class_cols.iter().map(|c| c[k]).collect(),
                airborne: air[k],
                max_speed: speed[k],
                ball_energy_in: e_in[k],
                ball_energy_out: e_out[k],
                breakage_energy: sink[k],
                collision_energy: ec[k],
            })
            .collect();

        let cpath = dir.join("collisions.csv");
        let events = if cpath.exists() {
            let c = Table::read(&cpath)?;
            let (imp, dia, wm, en, broke) = (
                c.numbers(&cpath, "impact", true)?,
                c.numbers(&cpath, "diameter", true)?,
                c.numbers(&cpath, "specific_energy", true)?,
                c.numbers(&cpath, "energy", true)?,
                c.numbers(&cpath, "broke", true)?,
            );
            let frag_cols: Vec<Vec<f64>> = classes
                .sieves
                .iter()
                .map(|s| c.numbers(&cpath, &format!("fragments_{s}"), false))
                .collect::<Result<_, _>>()?;
            (0..c.rows.len())
                .map(|k| EventRow {
                    impact: imp[k] as u64,
                    diameter: dia[k],
                    specific_energy: wm[k],
                    energy: en[k],
                    broke: broke[k] != 0.0,
                    fragments_by_sieve: frag_cols.iter().map(|f| f[k]).filter(|v| v.is_finite()).collect(),
                })
                .collect()
        } else {
            Vec::new()
        };

        let (mut wall_s, mut outcome) = (None, String::from("complete"));
        if let Ok(s) = std::fs::read_to_string(dir.join("study.txt")) {
            for part in s.trim().splitn(3, ' ') {
                if let Some(v) = part.strip_prefix("wall_s=") {
                    wall_s = v.parse().ok();
                }
            }
            if let Some(o) = s.trim().split("outcome=").nth(1) {
                outcome = o.to_string();
            }
        } else if let Ok(j) = std::fs::read_to_string(dir.join("run.json")) {
            wall_s = serde_json::from_str::<serde_json::Value>(&j).ok().and_then(|v| v["wall_time_s"].as_f64());
        } else if dir.join("interrupted.h5").exists() {
            outcome = "interrupted".into();
        }
        let label =
            dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| dir.display().to_string());
        Ok(RunData {
            dir: dir.to_path_buf(),
            label,
            scene,
            ensemble_key,
            series_key,
            seed,
            period,
            impact_speed,
            classes,
            strikes,
            events,
            wall_s,
            outcome,
        })
    }

    /// Feed mass m₁(0) (kg): the conserved total mass (the feed is all top size).
    pub fn feed_mass(&self) -> f64 {
        self.strikes.first().map_or(0.0, |r| r.total_mass)
    }

    /// Top-size points (t, ln(m₁/m₁(0))) with m₁ > 0, and the number dropped (m₁ = 0).
    pub fn top_points(&self) -> (Vec<(f64, f64)>, usize) {
        let m0 = self.feed_mass();
        let mut pts = Vec::new();
        let mut dropped = 0;
        for r in &self.strikes {
            if r.top_mass > 0.0 && m0 > 0.0 {
                pts.push((r.impact as f64 * self.period, (r.top_mass / m0).ln()));
            } else {
                dropped += 1;
            }
        }
        (pts, dropped)
    }

    /// Why this run cannot be fitted, if it cannot.
    pub fn degenerate(&self) -> Option<String> {
        let (pts, _) = self.top_points();
        if self.strikes.iter().all(|r| r.breakages == 0.0)
            && self.strikes.iter().all(|r| r.top_mass >= self.feed_mass())
        {
            Some("no breakage at all".into())
        } else if self.strikes.first().is_some_and(|r| r.top_mass <= 0.0) {
            Some("the top size is fully broken after one strike".into())
        } else if pts.len() < 3 {
            Some(format!("only {} usable points (m₁ > 0), 3 are needed", pts.len()))
        } else {
            None
        }
    }

    /// Fraction of the remaining top size broken in strike k (1-based), if recorded.
    pub fn broken_fraction(&self, k: u64) -> Option<f64> {
        let before = if k == 1 { self.feed_mass() } else { self.strikes.iter().find(|r| r.impact == k - 1)?.top_mass };
        let after = self.strikes.iter().find(|r| r.impact == k)?.top_mass;
        (before > 0.0).then(|| 1.0 - after / before)
    }

    fn row(&self, k: u64) -> Option<&StrikeRow> {
        self.strikes.iter().find(|r| r.impact == k)
    }
}

/// Fits of one run or one ensemble; `None` fields are empty in the outputs.
#[derive(Debug, Clone, Default)]
pub struct Kinetics {
    /// The first-order fit of ln(m₁/m₁(0)) against time.
    pub first_order: Option<fit::FirstOrder>,
    /// Bilgili's fit of S₁init and λ.
    pub bilgili: Option<fit::Bilgili>,
    /// Bootstrap interval of S₁init (1/s).
    pub s1_init_ci: Option<fit::Interval>,
    /// Bootstrap interval of λ (1/s).
    pub lambda_ci: Option<fit::Interval>,
    /// Points fitted.
    pub points: usize,
    /// Points dropped (top-size mass 0).
    pub dropped: usize,
}

/// Pooled fits over the given runs (one run: its own fits).
fn kinetics(runs: &[&RunData], bootstrap_seed: u64) -> Kinetics {
    let series: Vec<(Vec<(f64, f64)>, usize)> = runs.iter().map(|r| r.top_points()).collect();
    let early = |idx: &[usize]| -> Vec<(f64, f64)> {
        idx.iter().flat_map(|&i| series[i].0[..fit::early_points(series[i].0.len())].to_vec()).collect()
    };
    let all = |idx: &[usize]| -> Vec<(f64, f64)> { idx.iter().flat_map(|&i| series[i].0.clone()).collect() };
    let every: Vec<usize> = (0..runs.len()).collect();
    let bilgili = fit::bilgili(&all(&every));
    let (s1_init_ci, lambda_ci) = match bilgili {
        Some(b) if runs.len() >= 2 => (
            fit::bootstrap(runs.len(), b.s_init, bootstrap_seed, |idx| fit::bilgili(&all(idx)).map(|f| f.s_init)),
            fit::bootstrap(runs.len(), b.lambda, bootstrap_seed + 1, |idx| fit::bilgili(&all(idx)).map(|f| f.lambda)),
        ),
        _ => (None, None),
    };
    Kinetics {
        first_order: fit::first_order(&early(&every)),
        bilgili,
        s1_init_ci,
        lambda_ci,
        points: series.iter().map(|s| s.0.len()).sum(),
        dropped: series.iter().map(|s| s.1).sum(),
    }
}

/// An ensemble: runs of one scene over seeds.
pub struct Ensemble<'a> {
    /// Ensemble name (the first run's name without its seed).
    pub name: String,
    /// Its runs.
    pub runs: Vec<&'a RunData>,
    /// Fits of the pooled runs.
    pub kinetics: Kinetics,
}

impl Ensemble<'_> {
    /// Strike speed (m/s).
    pub fn impact_speed(&self) -> f64 {
        self.runs[0].impact_speed
    }
    /// Strike energy E = ½V² (J/kg).
    pub fn strike_energy(&self) -> f64 {
        0.5 * self.impact_speed().powi(2)
    }
    /// Strike period (s).
    pub fn period(&self) -> f64 {
        self.runs[0].period
    }
    /// Size classes.
    pub fn classes(&self) -> &SizeClasses {
        &self.runs[0].classes
    }
    /// Strikes recorded by the shortest run.
    pub fn strikes(&self) -> usize {
        self.runs.iter().map(|r| r.strikes.len()).min().unwrap_or(0)
    }
}

/// The study's reported S₁init for a strike speed (SPEC §8, printed as min⁻¹), for the table.
fn study_s1_init(speed: f64) -> Option<f64> {
    [(10.8, 1.1), (7.7, 0.47), (4.7, 0.26), (3.5, 0.17)].iter().find(|(v, _)| (v - speed).abs() < 1e-9).map(|p| p.1)
}

/// An outcome for a table cell: a guard's message cut to its reason ("stopped by a guard in
/// strike 2: particle 364 lies entirely below the floor").
fn short_outcome(o: &str) -> String {
    match (o.split(": dembreak:").next(), o.split("diagnostic.h5: ").nth(1)) {
        (Some(head), Some(why)) => {
            let why = why.split(" (top at").next().unwrap_or(why);
            let why = why.split(" at step").next().unwrap_or(why);
            format!("{head}: {why}")
        }
        _ => o.to_string(),
    }
}

/// Format an optional number (empty when absent or not finite).
fn opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.6e}"),
        _ => String::new(),
    }
}

/// Short form for tables.
fn short(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// What `analyze` did: warnings and the files written.
#[derive(Debug, Default)]
pub struct Report {
    /// Warnings (one line each).
    pub warnings: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// `dembreak analyze DIR... --out OUT`.
pub fn analyze(dirs: &[PathBuf], out: &Path) -> anyhow::Result<Report> {
    if dirs.is_empty() {
        return Err(InputError::new("analyze", "DIR", "give at least one run folder").into());
    }
    let mut runs = Vec::new();
    for d in dirs {
        runs.push(RunData::read(d)?);
    }
    let mut report = Report::default();
    let mut usable = 0;
    for r in &runs {
        match r.degenerate() {
            Some(why) => report.warnings.push(format!("warning: {}: {why}; its fit is left empty", r.dir.display())),
            None => usable += 1,
        }
    }
    if usable == 0 {
        for w in &report.warnings {
            eprintln!("{w}");
        }
        return Err(InputError::new(&dirs[0], "impacts.csv", "no run can be fitted (see the warnings)").into());
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;

    // Ensembles, in order of first appearance; degenerate runs are left out of the fits.
    let mut groups: BTreeMap<usize, (String, Vec<&RunData>)> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for r in &runs {
        let pos = order.iter().position(|k| *k == r.ensemble_key).unwrap_or_else(|| {
            order.push(r.ensemble_key.clone());
            order.len() - 1
        });
        groups.entry(pos).or_insert_with(|| (r.scene.name.clone(), Vec::new())).1.push(r);
    }
    let mut ensembles: Vec<Ensemble> = Vec::new();
    for (k, (name, members)) in groups {
        let fit_runs: Vec<&RunData> = members.iter().copied().filter(|r| r.degenerate().is_none()).collect();
        let kinetics = if fit_runs.is_empty() {
            report.warnings.push(format!("warning: ensemble {name}: no run can be fitted; its row is left empty"));
            Kinetics::default()
        } else {
            kinetics(&fit_runs, 1000 + k as u64)
        };
        let runs = if fit_runs.is_empty() { members } else { fit_runs };
        // Scenes of one name that differ in more than their seeds: tell them apart.
        let clashes = ensembles.iter().filter(|e| e.name == name || e.name.starts_with(&format!("{name} #"))).count();
        let name = if clashes > 0 { format!("{name} #{}", clashes + 1) } else { name };
        ensembles.push(Ensemble { name, runs, kinetics });
    }

    write_kinetics(&ensembles, out, &mut report)?;
    write_runs(&runs, out, &mut report)?;
    write_energy_pdf(&ensembles, out, &mut report)?;
    write_psd(&ensembles, out, &mut report)?;
    let pbm = write_pbm(&ensembles, out, &mut report)?;
    let lambda_fits = write_lambda_energy(&ensembles, out, &mut report)?;
    plot::all(&ensembles, &pbm, &lambda_fits, out, &mut report)?;
    Ok(report)
}

/// Write a text file and note it.
fn put(path: PathBuf, text: &str, report: &mut Report) -> anyhow::Result<()> {
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    report.files.push(path);
    Ok(())
}

fn write_kinetics(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<()> {
    let mut csv = String::from(
        "# rates s1, s1_init, lambda and their se/lo/hi in 1/s (×60 for 1/min: the *_per_min columns); \
         strike_energy = impact_speed²/2 in J/kg; lo/hi: 95 % bootstrap interval over seeds\n\
         run,impact_speed,strike_energy,seeds,points,dropped_points,s1,s1_init,s1_init_se,s1_init_lo,s1_init_hi,\
         lambda,lambda_se,lambda_lo,lambda_hi,r2,s1_per_min,s1_init_per_min,lambda_per_min\n",
    );
    let mut md = String::from(
        "| run | V (m/s) | E (J/kg) | seeds × strikes | S₁ first order (s⁻¹) | S₁init (s⁻¹) [95 %] | λ (s⁻¹) [95 %] | R² | S₁init (min⁻¹) | study's S₁init (printed min⁻¹) |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for e in ens {
        let k = &e.kinetics;
        let b = k.bilgili;
        let ci = |c: Option<fit::Interval>| (c.map(|c| c.lo), c.map(|c| c.hi));
        let (sl, sh) = ci(k.s1_init_ci);
        let (ll, lh) = ci(k.lambda_ci);
        let s1 = k.first_order.map(|f| f.s);
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            e.name,
            e.impact_speed(),
            e.strike_energy(),
            e.runs.len(),
            k.points,
            k.dropped,
            opt(s1),
            opt(b.map(|b| b.s_init)),
            opt(b.map(|b| b.s_init_se)),
            opt(sl),
            opt(sh),
            opt(b.map(|b| b.lambda)),
            opt(b.map(|b| b.lambda_se)),
            opt(ll),
            opt(lh),
            opt(b.map(|b| b.r2)),
            opt(s1.map(|v| 60.0 * v)),
            opt(b.map(|b| 60.0 * b.s_init)),
            opt(b.map(|b| 60.0 * b.lambda)),
        )?;
        let bracket = |v: Option<f64>, lo: Option<f64>, hi: Option<f64>| match (lo, hi) {
            (Some(l), Some(h)) => format!("{} [{}, {}]", short(v, 3), short(Some(l), 3), short(Some(h), 3)),
            _ => short(v, 3),
        };
        writeln!(
            md,
            "| {} | {} | {:.1} | {} × {} | {} | {} | {} | {} | {} | {} |",
            e.name,
            e.impact_speed(),
            e.strike_energy(),
            e.runs.len(),
            e.strikes(),
            short(s1, 3),
            bracket(b.map(|b| b.s_init), sl, sh),
            bracket(b.map(|b| b.lambda), ll, lh),
            short(b.map(|b| b.r2), 3),
            short(b.map(|b| 60.0 * b.s_init), 1),
            short(study_s1_init(e.impact_speed()), 2),
        )?;
    }
    let dropped: usize = ens.iter().map(|e| e.kinetics.dropped).sum();
    writeln!(md, "\nPoints with m₁ = 0 left out of the fits: {dropped}.")?;
    put(out.join("kinetics.csv"), &csv, report)?;
    put(out.join("kinetics.md"), &md, report)
}

/// Per-run table (the study table of the peak-compression issue): `runs.csv` and `study.md`.
fn write_runs(runs: &[RunData], out: &Path, report: &mut Report) -> anyhow::Result<()> {
    let mut csv = String::from(
        "# rates in 1/s; energies in J; speeds in m/s; airborne_k = airborne/particles at strike k\n\
         folder,run,seed,strikes,outcome,wall_s,broken_1,broken_5,broken_10,s1,s1_init,lambda,r2,max_collision_energy,\
         airborne_5,airborne_10,max_speed_5,max_speed_10,ball_energy_in,ball_energy_out,breakage_energy,collision_energy\n",
    );
    let mut md = String::from(
        "| folder | strikes | broken at 1 / 5 / 10 | S₁ (s⁻¹ / min⁻¹) | S₁init (s⁻¹ / min⁻¹) | λ (s⁻¹ / min⁻¹) | max E_c (J) | airborne at 5 / 10 | max speed at 5 / 10 (m/s) | ball in → out (J, mean) | sink / ΣE_c | wall (min) |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in runs {
        let k = if r.degenerate().is_none() { kinetics(&[r], 7) } else { Kinetics::default() };
        let b = k.bilgili;
        let s1 = k.first_order.map(|f| f.s);
        let air = |n: u64| r.row(n).map(|x| x.airborne / x.particles);
        let speed = |n: u64| r.row(n).map(|x| x.max_speed);
        let n = r.strikes.len() as f64;
        let mean = |f: fn(&StrikeRow) -> f64| Some(r.strikes.iter().map(f).sum::<f64>() / n);
        let sink: f64 = r.strikes.iter().map(|x| x.breakage_energy).sum();
        let ec: f64 = r.strikes.iter().map(|x| x.collision_energy).sum();
        let max_ec = r.events.iter().map(|e| e.energy).fold(f64::NAN, f64::max);
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.label,
            r.scene.name,
            r.seed,
            r.strikes.len(),
            r.outcome.replace([',', '\n'], ";"),
            opt(r.wall_s),
            opt(r.broken_fraction(1)),
            opt(r.broken_fraction(5)),
            opt(r.broken_fraction(10)),
            opt(s1),
            opt(b.map(|b| b.s_init)),
            opt(b.map(|b| b.lambda)),
            opt(b.map(|b| b.r2)),
            opt(Some(max_ec)),
            opt(air(5)),
            opt(air(10)),
            opt(speed(5)),
            opt(speed(10)),
            opt(mean(|x| x.ball_energy_in)),
            opt(mean(|x| x.ball_energy_out)),
            opt(Some(sink)),
            opt(Some(ec)),
        )?;
        let pct = |v: Option<f64>| v.map_or("–".into(), |x| format!("{:.0} %", 100.0 * x));
        let both = |v: Option<f64>| match v {
            Some(x) if x.is_finite() => format!("{:.3} / {:.1}", x, 60.0 * x),
            _ => "–".into(),
        };
        let strikes = if r.outcome == "complete" {
            r.strikes.len().to_string()
        } else {
            format!("{} ({})", r.strikes.len(), short_outcome(&r.outcome).replace('|', "/"))
        };
        writeln!(
            md,
            "| {} | {} | {} / {} / {} | {} | {} | {} | {} | {} / {} | {} / {} | {} → {} | {} | {} |",
            r.label,
            strikes,
            pct(r.broken_fraction(1)),
            pct(r.broken_fraction(5)),
            pct(r.broken_fraction(10)),
            both(s1),
            both(b.map(|b| b.s_init)),
            both(b.map(|b| b.lambda)),
            short(Some(max_ec), 2),
            pct(air(5)),
            pct(air(10)),
            short(speed(5), 1),
            short(speed(10), 1),
            short(mean(|x| x.ball_energy_in), 1),
            short(mean(|x| x.ball_energy_out), 1),
            short(Some(sink / ec), 2),
            short(r.wall_s.map(|s| s / 60.0), 1),
        )?;
    }
    put(out.join("runs.csv"), &csv, report)?;
    put(out.join("study.md"), &md, report)
}

/// Log bins for collision energies: 30 bins spanning the ensemble's range.
pub const ENERGY_BINS: usize = 30;

/// Energy densities per strike: (strike, bin edges, counts, density per J) of one ensemble.
pub struct EnergyPdf {
    /// Bin edges (J), logarithmic.
    pub edges: Vec<f64>,
    /// Per strike (1-based index into the vec + 1): counts and density (1/J).
    pub strikes: Vec<(Vec<usize>, Vec<f64>)>,
}

/// The strike-energy densities of an ensemble's events, per strike; `None` without events.
pub fn energy_pdf(e: &Ensemble) -> Option<EnergyPdf> {
    let energies: Vec<f64> =
        e.runs.iter().flat_map(|r| r.events.iter().map(|x| x.energy)).filter(|&x| x > 0.0).collect();
    let lo = energies.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = energies.iter().copied().fold(0.0, f64::max);
    if energies.is_empty() || hi <= lo {
        return None;
    }
    let (l0, l1) = (lo.ln(), hi.ln() * (1.0 + 1e-12) + 1e-12);
    let edges: Vec<f64> = (0..=ENERGY_BINS).map(|k| (l0 + (l1 - l0) * k as f64 / ENERGY_BINS as f64).exp()).collect();
    let strikes = (1..=e.strikes() as u64)
        .map(|k| {
            let mut counts = vec![0usize; ENERGY_BINS];
            for x in e.runs.iter().flat_map(|r| r.events.iter().filter(move |x| x.impact == k)).map(|x| x.energy) {
                if x > 0.0 {
                    let b = (((x.ln() - l0) / (l1 - l0)) * ENERGY_BINS as f64).floor() as usize;
                    counts[b.min(ENERGY_BINS - 1)] += 1;
                }
            }
            let total: usize = counts.iter().sum();
            let density = counts
                .iter()
                .enumerate()
                .map(|(b, &c)| if total > 0 { c as f64 / (total as f64 * (edges[b + 1] - edges[b])) } else { 0.0 })
                .collect();
            (counts, density)
        })
        .collect();
    Some(EnergyPdf { edges, strikes })
}

fn write_energy_pdf(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<()> {
    let mut csv = String::from("run,impact,energy_lo_J,energy_hi_J,count,density_per_J\n");
    for e in ens {
        if let Some(pdf) = energy_pdf(e) {
            for (k, (counts, dens)) in pdf.strikes.iter().enumerate() {
                for b in 0..ENERGY_BINS {
                    writeln!(
                        csv,
                        "{},{},{:.6e},{:.6e},{},{:.6e}",
                        e.name,
                        k + 1,
                        pdf.edges[b],
                        pdf.edges[b + 1],
                        counts[b],
                        dens[b]
                    )?;
                }
            }
        }
    }
    put(out.join("energy_pdf.csv"), &csv, report)
}

/// Cumulative passing fraction per strike (mean over seeds) at the sieve sizes and the feed
/// size, strike 0 (all feed) first: (strike, [(size m, passing)]).
pub fn psd(e: &Ensemble) -> Vec<(u64, Vec<(f64, f64)>)> {
    let c = e.classes();
    let mut sizes: Vec<f64> = c.sieves.iter().rev().map(|s| s * c.feed_diameter).collect();
    sizes.push(c.feed_diameter);
    let n_classes = c.sieves.len() + 1;
    // Passing a size x: the mass finer than x, fines included. Fragments have exactly the
    // sieve sizes and are retained on their own sieve: class c holds (s_c d_feed, s_{c−1} d_feed],
    // so what passes sieve k (size s_k d_feed) is in the classes c ≥ k + 2, and what passes
    // the feed size is in the classes c ≥ 1.
    let passing = |class_mass: &[f64], fines: f64, total: f64| -> Vec<(f64, f64)> {
        sizes
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let from = if i == sizes.len() - 1 { 1 } else { n_classes - i };
                let finer: f64 = class_mass[from.min(n_classes)..].iter().sum();
                (x, ((finer + fines) / total).min(1.0))
            })
            .collect()
    };
    let mut res = Vec::new();
    let mut feed = vec![0.0; n_classes];
    feed[0] = 1.0;
    res.push((0, passing(&feed, 0.0, 1.0)));
    for k in 1..=e.strikes() as u64 {
        let per_run: Vec<Vec<(f64, f64)>> = e
            .runs
            .iter()
            .filter_map(|r| r.row(k))
            .map(|x| passing(&x.class_mass, x.fines_mass, x.total_mass))
            .collect();
        let n = per_run.len() as f64;
        let mean = (0..sizes.len()).map(|i| (sizes[i], per_run.iter().map(|p| p[i].1).sum::<f64>() / n)).collect();
        res.push((k, mean));
    }
    res
}

fn write_psd(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<()> {
    let mut csv = String::from("run,impact,size_m,passing\n");
    for e in ens {
        for (k, pts) in psd(e) {
            for (x, p) in pts {
                writeln!(csv, "{},{},{:.6e},{:.6e}", e.name, k, x, p)?;
            }
        }
    }
    put(out.join("psd.csv"), &csv, report)
}

/// The PBM of one ensemble and its comparison with the DEM.
pub struct PbmCheck {
    /// Ensemble name.
    pub name: String,
    /// The fitted PBM.
    pub model: pbm::Pbm,
    /// Strikes whose breakage gave the selection rates.
    pub window: usize,
    /// Times of the strikes compared (s).
    pub times: Vec<f64>,
    /// Class masses per strike (fraction of the feed): DEM (mean over seeds) and PBM.
    pub dem: Vec<Vec<f64>>,
    /// The PBM's class masses per strike (fraction of the feed).
    pub pbm: Vec<Vec<f64>>,
    /// Class names (`mass_<sieve>`).
    pub class_names: Vec<String>,
    /// The PBM on a fine time grid (20 points a strike), for plotting.
    pub fine_times: Vec<f64>,
    /// The PBM's class masses on `fine_times`.
    pub fine: Vec<Vec<f64>>,
}

/// Build the PBM from an ensemble's breakage records (see the module docs).
pub fn pbm_check(e: &Ensemble) -> Option<PbmCheck> {
    let c = e.classes();
    let k_classes = c.sieves.len() + 1;
    let n = e.strikes();
    if n == 0 || e.runs.iter().any(|r| r.events.iter().any(|x| x.broke && x.fragments_by_sieve.len() != c.sieves.len()))
    {
        return None;
    }
    let window = pbm_window(n) as u64;
    let mut broken = vec![0.0; k_classes];
    let mut exposed = vec![0.0; k_classes];
    let mut frag = vec![vec![0.0; k_classes]; k_classes];
    let mut parent = vec![0.0; k_classes];
    for r in &e.runs {
        let feed = r.feed_mass();
        for k in 1..=window {
            let start: Vec<f64> = if k == 1 {
                let mut m = vec![0.0; k_classes];
                m[0] = feed;
                m
            } else {
                r.row(k - 1)?.class_mass.clone()
            };
            for j in 0..k_classes {
                exposed[j] += start[j];
            }
        }
        for x in r.events.iter().filter(|x| x.broke && x.specific_energy > 0.0) {
            let j = c.class_of(x.diameter);
            let m_p = x.energy / x.specific_energy;
            if x.impact <= window {
                broken[j] += m_p;
            }
            parent[j] += m_p;
            for (s, &count) in x.fragments_by_sieve.iter().enumerate() {
                let size = c.sieves[s] * c.feed_diameter;
                frag[s + 1][j] += count * m_p * (size / x.diameter).powi(3);
            }
        }
    }
    let s: Vec<f64> = (0..k_classes)
        .map(|j| {
            if exposed[j] > 0.0 && broken[j] < exposed[j] {
                -(1.0 - broken[j] / exposed[j]).ln() / e.period() + 0.0
            } else {
                0.0
            }
        })
        .collect();
    let b: Vec<Vec<f64>> = (0..k_classes)
        .map(|i| (0..k_classes).map(|j| if parent[j] > 0.0 && i > j { frag[i][j] / parent[j] } else { 0.0 }).collect())
        .collect();
    let model = pbm::Pbm { s, b };
    let times: Vec<f64> = (0..=n).map(|k| k as f64 * e.period()).collect();
    let mut m0 = vec![0.0; k_classes];
    m0[0] = 1.0;
    let pbm_masses = model.integrate(&m0, &times);
    let mut dem = vec![m0.clone()];
    for k in 1..=n as u64 {
        let rows: Vec<Vec<f64>> = e
            .runs
            .iter()
            .filter_map(|r| r.row(k).map(|x| x.class_mass.iter().map(|m| m / r.feed_mass()).collect()))
            .collect();
        let cnt = rows.len() as f64;
        dem.push((0..k_classes).map(|i| rows.iter().map(|v| v[i]).sum::<f64>() / cnt).collect());
    }
    let mut class_names: Vec<String> = Vec::new();
    for (k, s) in c.sieves.iter().enumerate() {
        class_names.push(if k == 0 { format!("d > {s} d_feed") } else { format!("{s}–{} d_feed", c.sieves[k - 1]) });
    }
    class_names.push(format!("d ≤ {} d_feed", c.sieves.last().copied().unwrap_or(0.0)));
    let fine_times: Vec<f64> = (0..=20 * n).map(|k| k as f64 * e.period() / 20.0).collect();
    let fine = model.integrate(&m0, &fine_times);
    Some(PbmCheck {
        name: e.name.clone(),
        model,
        window: window as usize,
        times,
        dem,
        pbm: pbm_masses,
        class_names,
        fine_times,
        fine,
    })
}

fn write_pbm(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<Vec<PbmCheck>> {
    let mut csv = String::from("# class masses as fractions of the feed; s_per_s: the PBM's selection rate of the class\nrun,impact,time_s,class,s_per_s,dem,pbm\n");
    let mut checks = Vec::new();
    for e in ens {
        match pbm_check(e) {
            Some(p) => {
                for (k, t) in p.times.iter().enumerate() {
                    for i in 0..p.class_names.len() {
                        writeln!(
                            csv,
                            "{},{},{},{},{:.6e},{:.6e},{:.6e}",
                            p.name, k, t, p.class_names[i], p.model.s[i], p.dem[k][i], p.pbm[k][i]
                        )?;
                    }
                }
                checks.push(p);
            }
            None => report.warnings.push(format!(
                "warning: ensemble {}: no PBM (collisions.csv lacks the fragments_<sieve> columns)",
                e.name
            )),
        }
    }
    put(out.join("pbm.csv"), &csv, report)?;
    Ok(checks)
}

/// λ against strike energy: per series (ensembles differing only in strike speed), the
/// exponential fit λ = A exp(B E).
pub struct LambdaFit {
    /// The series' name (its ensembles joined by +).
    pub label: String,
    /// Per ensemble: strike energy (J/kg), λ (1/s), its interval, name.
    pub points: Vec<(f64, f64, Option<fit::Interval>, String)>,
    /// The fit (A (1/s), B (kg/J), R² of ln|λ|), when λ keeps one sign.
    pub fit: Option<(f64, f64, f64)>,
}

fn write_lambda_energy(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<Vec<LambdaFit>> {
    let mut series: Vec<(String, Vec<&Ensemble>)> = Vec::new();
    for e in ens {
        let key = &e.runs[0].series_key;
        match series.iter_mut().find(|(k, _)| k == key) {
            Some((_, v)) => v.push(e),
            None => series.push((key.clone(), vec![e])),
        }
    }
    let mut csv = String::from("# lambda = A exp(B E), E = V²/2 in J/kg, lambda in 1/s; fit by least squares on ln|lambda|\nseries,ensembles,A_per_s,B_kg_per_J,r2_log\n");
    let mut fits = Vec::new();
    for (_, members) in series {
        let label = members.iter().map(|e| e.name.as_str()).collect::<Vec<_>>().join(" + ");
        let points: Vec<(f64, f64, Option<fit::Interval>, String)> = members
            .iter()
            .filter_map(|e| {
                e.kinetics.bilgili.map(|b| (e.strike_energy(), b.lambda, e.kinetics.lambda_ci, e.name.clone()))
            })
            .collect();
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
        let f = fit::exponential(&xy);
        if f.is_none() && xy.len() >= 2 {
            report.warnings.push(format!("note: {label}: λ changes sign across energies; no exponential fit"));
        }
        writeln!(csv, "{label},{},{},{},{}", xy.len(), opt(f.map(|f| f.0)), opt(f.map(|f| f.1)), opt(f.map(|f| f.2)))?;
        fits.push(LambdaFit { label, points, fit: f });
    }
    put(out.join("lambda_energy.csv"), &csv, report)?;
    Ok(fits)
}
