//! `dembreak analyze` end to end on synthetic ensembles: run folders like the λ campaign's (8
//! seeds × 50 spheres of the study's run 3, 40 strikes or until the top size is gone, each
//! remaining sphere breaking in strike k with probability 1 − exp(−H_k), H_k the integral of
//! S₁init · max(0, 1 + λt) over the strike), written to disk, analysed in one call.
//! - A first-order process (λ = 0): the likelihood fit's reported λ interval (`mle_lambda_lo`,
//!   `mle_lambda_hi` in kinetics.csv) covers the true λ = 0 about 95 % of the time, while the
//!   least-squares fit's bootstrap interval does not.
//! - A deceleration whose rate reaches zero at 15 s, inside the 20 s window (S₁init = 0.47 s⁻¹,
//!   λ = −0.065 s⁻¹, the size the study reports for its run 2): the intervals cover the true λ
//!   and S₁init, and kinetics.csv and kinetics.md say where the rate reaches zero.

use dembreak::state::RunRng;
use std::path::Path;
use std::process::Command;

const SEEDS: u64 = 8;
const SPHERES: u32 = 50;

/// One member folder: scene `name` (seeds set), impacts.csv of a top size breaking at the rate
/// S₁init · max(0, 1 + λt).
fn member(dir: &Path, name: &str, seed: u64, (s1, lambda): (f64, f64), rng: &mut RunRng) {
    let d = dir.join(format!("{name}-seed{seed}"));
    std::fs::create_dir_all(&d).unwrap();
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/scenes/paper-run3.toml")).unwrap();
    let scene = base.replacen("name = \"paper-run3\"", &format!("name = \"{name}\""), 1);
    let mut table: toml::Table = scene.parse().unwrap();
    table["bed"].as_table_mut().unwrap().insert("seed".into(), toml::Value::Integer(seed as i64));
    std::fs::write(d.join("scene.toml"), toml::to_string(&table).unwrap()).unwrap();
    let sphere = 2580.0 * std::f64::consts::PI / 6.0 * 0.0254f64.powi(3);
    let feed = SPHERES as f64 * sphere;
    let mut csv = String::from(
        "impact,time,particles,collisions,breakages,total_mass,fines_mass,top_mass,max_overlap_ratio,kinetic_energy,mass_0.5,mass_0.25,mass_0.16,mass_0.1,mass_0,top_struck\n",
    );
    let mut n = SPHERES;
    for k in 1..=40u32 {
        let t0 = 0.5 * (k - 1) as f64;
        let p = 1.0 - (-s1 * dembreak::analysis::mle::integral(lambda, t0, t0 + 0.5).0).exp();
        let d_k = (0..n).filter(|_| rng.uniform() < p).count() as u32;
        n -= d_k;
        let m1 = n as f64 * sphere;
        csv += &format!(
            "{k},{},50,3,{d_k},{feed:e},{:e},{m1:e},0.1,0.5,{m1:e},0,0,0,0,{d_k}\n",
            0.5 * k as f64,
            feed - m1
        );
        if n == 0 {
            break;
        }
    }
    std::fs::write(d.join("impacts.csv"), csv).unwrap();
}

/// `dembreak analyze` on every folder in `runs`, into `tmp/analysis`.
fn analyze(runs: &Path, tmp: &Path) -> std::path::PathBuf {
    let mut dirs: Vec<_> = std::fs::read_dir(runs).unwrap().map(|e| e.unwrap().path()).collect();
    dirs.sort();
    let out = tmp.join("analysis");
    let o = Command::new(env!("CARGO_BIN_EXE_dembreak"))
        .arg("analyze")
        .args(&dirs)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn a_rate_that_reaches_zero_inside_the_window_is_covered_and_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let mut rng = RunRng::seeded(2027);
    let (s1, lambda, ensembles) = (0.47, -0.065, 100);
    for e in 0..ensembles {
        for seed in 0..SEEDS {
            member(&runs, &format!("plateau-{e:03}"), 11 + seed, (s1, lambda), &mut rng);
        }
    }
    let out = analyze(&runs, tmp.path());
    let text = std::fs::read_to_string(out.join("kinetics.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let cols = ["mle_lambda_lo", "mle_lambda_hi", "mle_s1_init_lo", "mle_s1_init_hi", "mle_rate_zero"].map(col);
    let (mut n, mut lambda_in, mut s_in, mut zero) = (0, 0, 0, 0);
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        n += 1;
        lambda_in += (v[cols[0]] <= lambda && lambda <= v[cols[1]]) as usize;
        s_in += (v[cols[2]] <= s1 && s1 <= v[cols[3]]) as usize;
        zero += (v[cols[4]] > 0.0 && v[cols[4]] < 20.0) as usize;
    }
    let (c_l, c_s) = (lambda_in as f64 / n as f64, s_in as f64 / n as f64);
    eprintln!("rate zero at 15 s: λ covered in {lambda_in} of {n} ({c_l:.3}), S₁init in {s_in} ({c_s:.3}); zero reported in {zero}");
    assert_eq!(n, ensembles);
    // About 95 % (the fit's own tests, 300 ensembles: 0.93 and 0.91); 100 ensembles: ≥ 0.88 is
    // within three binomial standard errors of 0.95, as for λ = 0 below.
    assert!(c_l >= 0.88 && c_s >= 0.88, "coverage λ {c_l}, S₁init {c_s}");
    // The true zero (15.4 s) lies inside every ensemble's 20 s window.
    assert!(zero as f64 >= 0.95 * n as f64, "zero inside the data reported in {zero} of {n}");
    let md = std::fs::read_to_string(out.join("kinetics.md")).unwrap();
    assert!(md.contains("reaches zero at t =") && md.contains("outside the model"), "{md}");
}

#[test]
fn the_reported_likelihood_interval_covers_first_order_lambda() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let mut rng = RunRng::seeded(2026);
    let (per_rate, rates) = (50, [0.25, 0.5]);
    for (r, s1) in rates.iter().enumerate() {
        for e in 0..per_rate {
            for seed in 0..SEEDS {
                member(&runs, &format!("synthetic-{r}-{e}"), 11 + seed, (*s1, 0.0), &mut rng);
            }
        }
    }
    let out = analyze(&runs, tmp.path());
    let text = std::fs::read_to_string(out.join("kinetics.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (lo, hi, ls_lo, ls_hi) = (col("mle_lambda_lo"), col("mle_lambda_hi"), col("lambda_lo"), col("lambda_hi"));
    let (mut n, mut covered, mut ls_n, mut ls_covered) = (0, 0, 0, 0);
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        if let (Ok(a), Ok(b)) = (v[lo].parse::<f64>(), v[hi].parse::<f64>()) {
            n += 1;
            covered += (a <= 0.0 && 0.0 <= b) as usize;
        }
        if let (Ok(a), Ok(b)) = (v[ls_lo].parse::<f64>(), v[ls_hi].parse::<f64>()) {
            ls_n += 1;
            ls_covered += (a <= 0.0 && 0.0 <= b) as usize;
        }
    }
    let (c, ls) = (covered as f64 / n as f64, ls_covered as f64 / ls_n.max(1) as f64);
    eprintln!("likelihood interval covers λ = 0 in {covered} of {n} ensembles ({c:.3}); least squares {ls_covered} of {ls_n} ({ls:.3})");
    assert_eq!(n, per_rate * rates.len(), "every ensemble has a likelihood fit");
    // About 95 %: with 100 ensembles the binomial standard error is 2.2 %, so 0.88–1.0 is
    // within three of them.
    assert!(c >= 0.88, "coverage {c}");
    assert!(ls < c, "the least-squares interval covers less ({ls}) than the likelihood's ({c})");
}
