//! What `analyze` reads and derives: run folders ([`RunData`]), ensembles over seeds
//! ([`Ensemble`]) with their kinetics fits, energy densities, size distributions, the PBM check
//! and λ against energy. The writers and plots ([`super::plot`]) take these.

use super::{fit, pbm};
use crate::error::InputError;
use crate::io::csv::SizeClasses;
use crate::scene::Scene;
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
    /// Top-size spheres broken at strike events (`top_struck`; NaN in older runs).
    pub top_struck: f64,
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
    /// From `losses.csv` (absent in older runs): per strike, the mass each size class lost by
    /// breaking at strike events, crushing or being dropped (kg; fragments that found no place
    /// are part of the breakage function, not a loss).
    pub class_losses: Option<Vec<(u64, Vec<f64>)>>,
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
    /// Read a CSV file; a `.gz` file is read through gzip.
    fn read(path: &Path) -> Result<Table, InputError> {
        let cannot = |e: std::io::Error| InputError::new(path, "", format!("cannot read: {e}"));
        let text = if path.extension().is_some_and(|e| e == "gz") {
            use std::io::Read;
            let mut s = String::new();
            flate2::read::GzDecoder::new(std::fs::File::open(path).map_err(cannot)?)
                .read_to_string(&mut s)
                .map_err(cannot)?;
            s
        } else {
            std::fs::read_to_string(path).map_err(cannot)?
        };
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

/// A run's strike events from `collisions.csv` (or `collisions.csv.gz`); none when absent.
fn read_events(dir: &Path, classes: &crate::io::csv::SizeClasses) -> Result<Vec<EventRow>, InputError> {
    // Committed results keep collisions.csv gzipped (collisions.csv.gz): read either.
    let mut cpath = dir.join("collisions.csv");
    if !cpath.exists() {
        cpath = dir.join("collisions.csv.gz");
    }
    if !cpath.exists() {
        return Ok(Vec::new());
    }
    let c = Table::read(&cpath)?;
    let (imp, dia, wm, en, broke) = (
        c.numbers(&cpath, "impact", true)?,
        c.numbers(&cpath, "diameter", true)?,
        c.numbers(&cpath, "specific_energy", true)?,
        c.numbers(&cpath, "energy", true)?,
        c.numbers(&cpath, "broke", true)?,
    );
    let frag_cols: Vec<Vec<f64>> =
        classes.sieves.iter().map(|s| c.numbers(&cpath, &format!("fragments_{s}"), false)).collect::<Result<_, _>>()?;
    Ok((0..c.rows.len())
        .map(|k| EventRow {
            impact: imp[k] as u64,
            diameter: dia[k],
            specific_energy: wm[k],
            energy: en[k],
            broke: broke[k] != 0.0,
            fragments_by_sieve: frag_cols.iter().map(|f| f[k]).filter(|v| v.is_finite()).collect(),
        })
        .collect())
}

/// The mass each size class lost per strike (struck, crushed and lost channels of `losses.csv`);
/// `None` for a run without one.
#[allow(clippy::type_complexity)]
fn read_class_losses(
    dir: &Path,
    classes: &crate::io::csv::SizeClasses,
) -> Result<Option<Vec<(u64, Vec<f64>)>>, InputError> {
    let lpath = dir.join("losses.csv");
    if !lpath.exists() {
        return Ok(None);
    }
    let l = Table::read(&lpath)?;
    let (imp, count) = (l.numbers(&lpath, "impact", true)?, l.numbers(&lpath, "count", true)?);
    let mass = l.numbers(&lpath, "mass", true)?;
    let (ci, hi) = (l.col("class"), l.col("channel"));
    let names = classes.columns();
    let mut out: Vec<(u64, Vec<f64>)> = Vec::new();
    for (k, row) in l.rows.iter().enumerate() {
        let (Some(ci), Some(hi)) = (ci, hi) else { break };
        let Some(class) = names.iter().position(|n| n.trim_start_matches("mass_") == row[ci]) else { continue };
        if !["struck", "crushed", "lost"].contains(&row[hi].as_str()) || count[k] == 0.0 {
            continue;
        }
        let impact = imp[k] as u64;
        if out.last().is_none_or(|(i, _)| *i != impact) {
            out.push((impact, vec![0.0; names.len()]));
        }
        out.last_mut().expect("a row").1[class] += mass[k];
    }
    Ok(Some(out))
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
        let (air, speed, e_in, e_out, sink, ec, top_struck) = (
            opt("airborne")?,
            opt("max_speed")?,
            opt("ball_energy_in")?,
            opt("ball_energy_out")?,
            opt("breakage_energy")?,
            opt("collision_energy")?,
            opt("top_struck")?,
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
                top_struck: top_struck[k],
            })
            .collect();

        let events = read_events(dir, &classes)?;

        let class_losses = read_class_losses(dir, &classes)?;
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
        // A campaign member continued after a stop: run.json holds the last invocation's wall
        // time, member.json the total over all of them.
        let member = std::fs::read_to_string(dir.join("member.json")).ok();
        if let Some(total) = member
            .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
            .and_then(|v| v["wall_time_s"].as_f64())
        {
            wall_s = Some(total);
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
            class_losses,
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

    /// The top size in whole spheres, for the likelihood fits: spheres present before each
    /// strike, spheres that left in it (all channels), and of those the ones broken at strike
    /// events (`None` for runs without `top_struck`). `None` without a `[bed]` (the feed sphere's
    /// mass is the feed mass over `bed.count`).
    pub fn top_counts(&self) -> Option<TopCounts> {
        let n0 = self.scene.bed.as_ref()?.count as f64;
        let m0 = self.feed_mass();
        if n0 <= 0.0 || m0 <= 0.0 {
            return None;
        }
        let sphere = m0 / n0;
        let mut before = Vec::new();
        let mut left = Vec::new();
        let mut prev = n0;
        for r in &self.strikes {
            let n = (r.top_mass / sphere).round();
            before.push(prev);
            left.push(prev - n);
            prev = n;
        }
        let struck = self
            .strikes
            .iter()
            .all(|r| r.top_struck.is_finite())
            .then(|| self.strikes.iter().map(|r| r.top_struck).collect::<Vec<f64>>());
        Some((before, left, struck))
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

    pub(super) fn row(&self, k: u64) -> Option<&StrikeRow> {
        self.strikes.iter().find(|r| r.impact == k)
    }
}

/// A run's top size in whole spheres ([`RunData::top_counts`]): present before each strike,
/// left in it by any channel, and left at strike events (when recorded).
pub type TopCounts = (Vec<f64>, Vec<f64>, Option<Vec<f64>>);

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
    /// Likelihood fit of S₁init and λ on the top size's counts, all loss channels (primary).
    pub mle: Option<super::mle::MleFit>,
    /// Likelihood first-order S₁ (λ = 0), all loss channels.
    pub mle_first_order: Option<super::mle::MleFit>,
    /// The same two fits from strike events alone (other channels censored).
    pub mle_struck: Option<super::mle::MleFit>,
    /// First-order S₁ from strike events alone.
    pub mle_first_order_struck: Option<super::mle::MleFit>,
}

/// Pooled fits over the given runs (one run: its own fits).
pub(super) fn kinetics(runs: &[&RunData], bootstrap_seed: u64) -> Kinetics {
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
    let (mut all_c, mut struck_c, mut have_struck) =
        (super::mle::Counts::new(runs[0].period), super::mle::Counts::new(runs[0].period), true);
    let mut have_counts = true;
    for r in runs {
        match r.top_counts() {
            Some((before, left, struck)) => {
                all_c.add(&before, &left);
                match struck {
                    Some(s) => struck_c.add(&before, &s),
                    None => have_struck = false,
                }
            }
            None => have_counts = false,
        }
    }
    let (all_c, struck_c) = (have_counts.then_some(all_c), (have_counts && have_struck).then_some(struck_c));
    Kinetics {
        mle: all_c.as_ref().and_then(super::mle::bilgili),
        mle_first_order: all_c.as_ref().and_then(super::mle::first_order),
        mle_struck: struck_c.as_ref().and_then(super::mle::bilgili),
        mle_first_order_struck: struck_c.as_ref().and_then(super::mle::first_order),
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

/// One refit of [`lambda_sensitivity`]: what data it uses, the strikes with spheres at risk,
/// and the likelihood fit (all loss channels).
pub struct Refit {
    /// The data used ("all data", "from strike 2", "seeds 11–14", …; no commas: a CSV field).
    pub label: String,
    /// Strikes with spheres at risk.
    pub strikes: usize,
    /// The fit, `None` when the data cannot be fitted.
    pub fit: Option<super::mle::MleFit>,
}

/// What λ hangs on: the primary likelihood fit (all loss channels) refitted on parts of an
/// ensemble's data. On all of it (the primary fit again); from strike 2 on and from strike 3
/// on (strike 1 is the one strike that meets the bed at the nominal speed); and on each half
/// of the seeds, by bed seed (with fewer than 2 runs, no halves). Empty without whole-sphere
/// counts.
pub fn lambda_sensitivity(e: &Ensemble) -> Vec<Refit> {
    let counts = |runs: &[&RunData], first: usize| -> Option<super::mle::Counts> {
        let mut c = super::mle::Counts::new(e.period());
        for r in runs {
            let (mut before, mut left, _) = r.top_counts()?;
            // Strikes before `first` carry no weight: nobody is at risk in them.
            for k in 0..(first - 1).min(before.len()) {
                (before[k], left[k]) = (0.0, 0.0);
            }
            c.add(&before, &left);
        }
        Some(c)
    };
    let mut by_seed = e.runs.clone();
    by_seed.sort_by_key(|r| r.seed);
    let half = by_seed.len() / 2;
    let seeds = |runs: &[&RunData]| format!("seeds {}–{}", runs[0].seed, runs[runs.len() - 1].seed);
    let mut parts = vec![
        ("all data".to_string(), &by_seed[..], 1),
        ("from strike 2".to_string(), &by_seed[..], 2),
        ("from strike 3".to_string(), &by_seed[..], 3),
    ];
    if half >= 1 {
        parts.push((seeds(&by_seed[..half]), &by_seed[..half], 1));
        parts.push((seeds(&by_seed[half..]), &by_seed[half..], 1));
    }
    let mut refits = Vec::new();
    for (label, runs, first) in parts {
        let Some(c) = counts(runs, first) else { return Vec::new() };
        let strikes = c.at_risk.iter().filter(|&&n| n > 0.0).count();
        refits.push(Refit { label, strikes, fit: super::mle::bilgili(&c) });
    }
    refits
}

/// The study's reported S₁init for a strike speed (docs/study/README.md, printed as min⁻¹), for the table.
pub(super) fn study_s1_init(speed: f64) -> Option<f64> {
    [(10.8, 1.1), (7.7, 0.47), (4.7, 0.26), (3.5, 0.17)].iter().find(|(v, _)| (v - speed).abs() < 1e-9).map(|p| p.1)
}

/// An outcome for a table cell: a guard's message cut to its reason ("stopped by a guard in
/// strike 2: particle 364 lies entirely below the floor").
pub(super) fn short_outcome(o: &str) -> String {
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
pub(super) fn opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.6e}"),
        _ => String::new(),
    }
}

/// Short form for tables.
pub(super) fn short(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// What `analyze` did: warnings and the files written.
#[derive(Debug, Default)]
pub struct Report {
    /// Run folders read.
    pub runs: usize,
    /// Warnings (one line each).
    pub warnings: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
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
        if let Some(losses) = &r.class_losses {
            // Every loss channel, as the DEM's classes lose mass (like for like).
            for (_, m) in losses.iter().filter(|(i, _)| *i <= window) {
                for (b, lost) in broken.iter_mut().zip(m) {
                    *b += lost;
                }
            }
        }
        for x in r.events.iter().filter(|x| x.broke && x.specific_energy > 0.0) {
            let j = c.class_of(x.diameter);
            let m_p = x.energy / x.specific_energy;
            if x.impact <= window && r.class_losses.is_none() {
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
/// λ against strike energy: per series (ensembles differing only in strike speed), the
/// exponential fit λ = A exp(B E).
pub struct LambdaFit {
    /// The series' name (its ensembles joined by +).
    pub label: String,
    /// Per ensemble: strike energy (J/kg), the study's least-squares λ (1/s), its bootstrap
    /// interval, name.
    pub points: Vec<(f64, f64, Option<fit::Interval>, String)>,
    /// Per ensemble: strike energy (J/kg), the likelihood λ (1/s, all losses) and its 95 %
    /// profile interval.
    pub likelihood: Vec<(f64, f64, (f64, f64))>,
    /// The fit (A (1/s), B (kg/J), R² of ln|λ|), when λ keeps one sign.
    pub fit: Option<(f64, f64, f64)>,
}
