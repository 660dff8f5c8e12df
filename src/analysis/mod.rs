//! `dembreak analyze DIR... [--out OUT]`: breakage kinetics, energy spectra, size
//! distributions, a population-balance check and the study's figures, from run folders.
//!
//! Folders whose scenes are equal apart from their seeds (`bed.seed`, `run.seed`) and run
//! lengths (`run.impacts`, `run.checkpoint_every`) form an *ensemble*; one call may hold several
//! (the study's four runs). Per ensemble (README, "Analysis"):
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
//!   losses by every channel the DEM's classes lose mass through (`losses.csv`: struck, crushed,
//!   lost; runs without it: strike events only) and the breakage matrix from the observed
//!   fragments of strike-event breakages, integrated forward and set against the DEM's class
//!   masses strike by strike.
//!
//! Outputs in OUT: `kinetics.csv`, `kinetics.md`, `runs.csv`, `study.md`, `energy_pdf.csv`,
//! `psd.csv`, `pbm.csv`, `lambda_energy.csv`, `lambda_sensitivity.csv` and `.md` (λ refitted on
//! parts of the data) and PNG plots. A run too degenerate to fit (top size
//! gone after one strike, fewer than three usable points, no breakage) gets a one-line warning
//! and empty fit fields; a folder that is not a run, or a call with no usable run, is bad input.

pub mod data;
pub mod fit;
pub mod mle;
pub mod pbm;
pub mod plot;

pub use data::{
    energy_pdf, pbm_check, pbm_window, psd, EnergyPdf, Ensemble, EventRow, Kinetics, LambdaFit, PbmCheck, Report,
    RunData, StrikeRow, ENERGY_BINS,
};
use data::{kinetics, lambda_sensitivity, opt, short, short_outcome, study_s1_init};

use crate::error::InputError;
use anyhow::Context;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The run folders of `dirs`: a campaign folder (with `campaign.json`) stands for its finished
/// members, in the manifest's order (a member still running would weigh its early strikes
/// only); the unfinished ones are named in `skipped`.
pub fn expand_campaigns(dirs: &[PathBuf], skipped: &mut Vec<String>) -> Result<Vec<PathBuf>, InputError> {
    let mut out = Vec::new();
    for d in dirs {
        if d.join(crate::campaign::MANIFEST).exists() {
            let manifest = crate::campaign::Manifest::read(d)?;
            for m in &manifest.members {
                let mdir = d.join(&m.name);
                if crate::campaign::finished(&mdir, m) {
                    out.push(mdir);
                } else {
                    skipped.push(m.name.clone());
                }
            }
        } else {
            out.push(d.clone());
        }
    }
    Ok(out)
}

/// `dembreak analyze DIR... --out OUT`.
pub fn analyze(dirs: &[PathBuf], out: &Path) -> anyhow::Result<Report> {
    if dirs.is_empty() {
        return Err(InputError::new("analyze", "DIR", "give at least one run folder").into());
    }
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for d in expand_campaigns(dirs, &mut skipped)? {
        runs.push(RunData::read(&d)?);
    }
    let mut report = Report::default();
    if !skipped.is_empty() {
        report.warnings.push(format!(
            "note: {} unfinished campaign member(s) left out: {}",
            skipped.len(),
            skipped.join(", ")
        ));
    }
    if runs.is_empty() {
        return Err(InputError::new(&dirs[0], "", "no finished run to analyse").into());
    }
    report.runs = runs.len();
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
    write_lambda_sensitivity(&ensembles, out, &mut report)?;
    plot::all(&ensembles, &pbm, &lambda_fits, out, &mut report)?;
    Ok(report)
}

/// `lambda_sensitivity.csv` and `.md`: the likelihood λ refitted on parts of each ensemble's
/// data ([`data::lambda_sensitivity`]).
fn write_lambda_sensitivity(ens: &[Ensemble], out: &Path, report: &mut Report) -> anyhow::Result<()> {
    let mut csv = String::from(
        "# the primary likelihood fit (all loss channels, Firth-penalised, 95 % profile intervals) refitted on parts of \
         the data; rates in 1/s; strike 1 is the one strike that meets the bed at the nominal speed\n\
         run,data,strikes,exposures,leavers,s1_init,s1_init_lo,s1_init_hi,lambda,lambda_lo,lambda_hi\n",
    );
    let mut md = String::from(
        "The primary likelihood fit (all loss channels) refitted on parts of the data, 95 % profile intervals. \
         Strike 1 is the one strike that meets the bed at the nominal speed.\n\n\
         | run | data | strikes with spheres at risk | sphere-strikes | leavers | S₁init (s⁻¹) [95 %] | λ (s⁻¹) [95 %] |\n\
         | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for e in ens {
        for r in lambda_sensitivity(e) {
            let f = r.fit.as_ref();
            let v = |g: fn(&mle::MleFit) -> f64| opt(f.map(g));
            writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{}",
                e.name,
                r.label,
                r.strikes,
                v(|m| m.exposures),
                v(|m| m.events),
                v(|m| m.s_init),
                v(|m| m.s_init_ci.0),
                v(|m| m.s_init_ci.1),
                v(|m| m.lambda),
                v(|m| m.lambda_ci.0),
                v(|m| m.lambda_ci.1)
            )?;
            let cells = match f {
                Some(m) => format!(
                    "{:.0} | {:.0} | {:.3} [{:.3}, {:.3}] | {:+.3} [{:+.3}, {:+.3}]",
                    m.exposures,
                    m.events,
                    m.s_init,
                    m.s_init_ci.0,
                    m.s_init_ci.1,
                    m.lambda,
                    m.lambda_ci.0,
                    m.lambda_ci.1
                ),
                None => "– | – | – | –".into(),
            };
            writeln!(md, "| {} | {} | {} | {cells} |", e.name, r.label, r.strikes)?;
        }
    }
    put(out.join("lambda_sensitivity.csv"), &csv, report)?;
    put(out.join("lambda_sensitivity.md"), &md, report)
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
         strike_energy = impact_speed²/2 in J/kg; mle_*: the primary fit, maximum likelihood on the top \
         size's whole-sphere counts (all loss channels; *_struck: strike events alone, other channels \
         censored), lo/hi its 95 % profile-likelihood interval; the unprefixed s1, s1_init, lambda: the \
         study's least-squares fit of ln m1 (biased on 50 spheres: docs/study), lo/hi a 95 % bootstrap \
         interval over seeds; mle_rate_zero: when the likelihood fit's rate S1_init max(0, 1 + lambda t) \
         reaches zero (s), if inside the data (spheres that survive past it are outside the model)\n\
         run,impact_speed,strike_energy,seeds,points,dropped_points,s1,s1_init,s1_init_se,s1_init_lo,s1_init_hi,\
         lambda,lambda_se,lambda_lo,lambda_hi,r2,s1_per_min,s1_init_per_min,lambda_per_min,\
         mle_s1,mle_s1_lo,mle_s1_hi,mle_s1_init,mle_s1_init_lo,mle_s1_init_hi,mle_lambda,mle_lambda_lo,mle_lambda_hi,\
         mle_s1_struck,mle_s1_struck_lo,mle_s1_struck_hi,mle_s1_init_struck,mle_s1_init_struck_lo,mle_s1_init_struck_hi,\
         mle_lambda_struck,mle_lambda_struck_lo,mle_lambda_struck_hi,top_exposures,top_losses,top_struck,\
         mle_rate_zero\n",
    );
    let mut md = String::from(
        "Primary fit: maximum likelihood on the top size's whole-sphere counts (all loss channels, and \
         strike events alone), 95 % profile intervals. Beside it the study's least-squares fit of ln m₁, \
         which on a 50-sphere top size turns depletion into deceleration (docs/study).\n\n\
         | run | V (m/s) | E (J/kg) | seeds × strikes | S₁ likelihood (s⁻¹) [95 %] | S₁init likelihood (s⁻¹) [95 %] | λ likelihood (s⁻¹) [95 %] | λ strike events only (s⁻¹) [95 %] | S₁ least squares (s⁻¹) | S₁init least squares (s⁻¹) [95 %] | λ least squares (s⁻¹) [95 %] | R² | S₁init likelihood (min⁻¹) | study's S₁init (printed min⁻¹) |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for e in ens {
        let k = &e.kinetics;
        let b = k.bilgili;
        let ci = |c: Option<fit::Interval>| (c.map(|c| c.lo), c.map(|c| c.hi));
        let (sl, sh) = ci(k.s1_init_ci);
        let (ll, lh) = ci(k.lambda_ci);
        let s1 = k.first_order.map(|f| f.s);
        write!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},",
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
        let triple = |v: Option<f64>, ci: Option<(f64, f64)>| {
            format!("{},{},{}", opt(v), opt(ci.map(|c| c.0)), opt(ci.map(|c| c.1)))
        };
        let fits = |first: Option<mle::MleFit>, full: Option<mle::MleFit>| {
            [
                triple(first.map(|f| f.s_init), first.map(|f| f.s_init_ci)),
                triple(full.map(|f| f.s_init), full.map(|f| f.s_init_ci)),
                triple(full.map(|f| f.lambda), full.map(|f| f.lambda_ci)),
            ]
            .join(",")
        };
        writeln!(
            csv,
            "{},{},{},{},{},{}",
            fits(k.mle_first_order, k.mle),
            fits(k.mle_first_order_struck, k.mle_struck),
            opt(k.mle_first_order.map(|f| f.exposures)),
            opt(k.mle_first_order.map(|f| f.events)),
            opt(k.mle_first_order_struck.map(|f| f.events)),
            opt(k.mle.and_then(|f| f.rate_zero)),
        )?;
        let bracket = |v: Option<f64>, lo: Option<f64>, hi: Option<f64>| match (lo, hi) {
            (Some(l), Some(h)) => format!("{} [{}, {}]", short(v, 3), short(Some(l), 3), short(Some(h), 3)),
            _ => short(v, 3),
        };
        let mle_b = |f: Option<mle::MleFit>, lambda: bool| match f {
            Some(f) if lambda => bracket(Some(f.lambda), Some(f.lambda_ci.0), Some(f.lambda_ci.1)),
            Some(f) => bracket(Some(f.s_init), Some(f.s_init_ci.0), Some(f.s_init_ci.1)),
            None => "–".into(),
        };
        writeln!(
            md,
            "| {} | {} | {:.1} | {} × {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            e.name,
            e.impact_speed(),
            e.strike_energy(),
            e.runs.len(),
            e.strikes(),
            mle_b(k.mle_first_order, false),
            mle_b(k.mle, false),
            mle_b(k.mle, true),
            mle_b(k.mle_struck, true),
            short(s1, 3),
            bracket(b.map(|b| b.s_init), sl, sh),
            bracket(b.map(|b| b.lambda), ll, lh),
            short(b.map(|b| b.r2), 3),
            short(k.mle.map(|f| 60.0 * f.s_init), 1),
            short(study_s1_init(e.impact_speed()), 2),
        )?;
    }
    let dropped: usize = ens.iter().map(|e| e.kinetics.dropped).sum();
    writeln!(md, "\nPoints with m₁ = 0 left out of the fits: {dropped}.")?;
    for e in ens {
        let fits = [("all loss channels", e.kinetics.mle), ("strike events only", e.kinetics.mle_struck)];
        for (which, f) in fits {
            if let Some(t) = f.and_then(|f| f.rate_zero) {
                writeln!(
                    md,
                    "\n{}: the likelihood fit's rate ({which}) reaches zero at t = {t:.1} s, inside the data: \
                     spheres that survive past it are outside the model (S(t) = S₁init · max(0, 1 + λt)).",
                    e.name
                )?;
            }
        }
    }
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
        let broken = [1, 5, 10].map(|n| r.broken_fraction(n));
        let (air, speed) = ([air(5), air(10)], [speed(5), speed(10)]);
        let ball = [mean(|x| x.ball_energy_in), mean(|x| x.ball_energy_out)];
        let fits = [s1, b.map(|b| b.s_init), b.map(|b| b.lambda), b.map(|b| b.r2), Some(max_ec)];
        let numbers: Vec<String> = std::iter::once(r.wall_s)
            .chain(broken)
            .chain(fits)
            .chain(air)
            .chain(speed)
            .chain(ball)
            .chain([Some(sink), Some(ec)])
            .map(opt)
            .collect();
        let outcome = r.outcome.replace([',', '\n'], ";");
        writeln!(csv, "{},{},{},{},{},{}", r.label, r.scene.name, r.seed, r.strikes.len(), outcome, numbers.join(","))?;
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
            pct(broken[0]),
            pct(broken[1]),
            pct(broken[2]),
            both(fits[0]),
            both(fits[1]),
            both(fits[2]),
            short(fits[4], 2),
            pct(air[0]),
            pct(air[1]),
            short(speed[0], 1),
            short(speed[1], 1),
            short(ball[0], 1),
            short(ball[1], 1),
            short(Some(sink / ec), 2),
            short(r.wall_s.map(|s| s / 60.0), 1),
        )?;
    }
    put(out.join("runs.csv"), &csv, report)?;
    put(out.join("study.md"), &md, report)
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
        let likelihood =
            members.iter().filter_map(|e| e.kinetics.mle.map(|m| (e.strike_energy(), m.lambda, m.lambda_ci))).collect();
        fits.push(LambdaFit { label, points, likelihood, fit: f });
    }
    put(out.join("lambda_energy.csv"), &csv, report)?;
    Ok(fits)
}
