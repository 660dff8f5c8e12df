//! The stress suite (long: every case is `#[ignore]`; `scripts/stress.sh` runs them and writes
//! `docs/stability.md`). Each case runs the engine's command line with a wall-clock budget and
//! writes one table row to `target/stress/CASE.md`: outcome, strikes, particles, worst overlap
//! ratio, most spheres engulfed at once, worst |energy residual| over the energy in play,
//! injected energy, airborne share and largest speed at the end, placement skips, wall time.
//! Every case asserts what it exists for ([`check`]): nothing non-finite; the ledger residual
//! within 1e-3 of the energy in play at every strike's end (the guard stops at 1e-2); particles +
//! fines equal to the feed mass to 1e-12; |`injected_energy`| of the breakages (docs/physics.md, "Breakage") at most
//! 1e-3 of E_c at the 99th percentile and never above 5 %; breakages against Σ S with |z| < 3
//! where breakable spheres are struck; no placement skips. The step-factor bisection asserts
//! that the stable bound is at least twice the default and holds the default step's run to the
//! checks above (the bound itself only to stability: the guards did not stop it).
//!
//! Cases: strikes at 2× and 3× the study's fastest speed (the 3× case on 60 feed spheres, with
//! the breakage count checked against the Vogel–Peukert draws, |z| < 3); a bed of the smallest
//! fragments only (2.54 mm, 30:1 to the ball), struck; fragments inserted into the tightly
//! packed settled bed (ten spheres broken in place at once); the largest stable `step_factor`
//! on the study scene over 3 strikes, by bisection; a long run of run 1 (40 minutes).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_dembreak")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn work() -> PathBuf {
    let d = root().join("target/stress");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The study's run 1 scene with replacements applied.
fn run1_with(edits: &[(&str, &str)]) -> String {
    let mut s = std::fs::read_to_string(root().join("data/scenes/paper-run1.toml")).unwrap();
    for (a, b) in edits {
        assert!(s.contains(a), "{a}");
        s = s.replacen(a, b, 1);
    }
    s
}

struct Outcome {
    status: Option<i32>,
    stderr: String,
    wall: Duration,
    dir: PathBuf,
}

/// Run `dembreak run` on scene text, stopping it with SIGINT (exit 130, strikes kept) after
/// `budget`.
fn run_case(name: &str, scene: &str, impacts: u64, budget: Duration) -> Outcome {
    let dir = work().join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let scene_path = work().join(format!("{name}.toml"));
    std::fs::write(&scene_path, scene).unwrap();
    let t0 = Instant::now();
    let mut child = Command::new(bin())
        .args(["run", scene_path.to_str().unwrap(), "--impacts", &impacts.to_string(), "--threads", "1", "--quiet"])
        .arg("--out")
        .arg(&dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if t0.elapsed() > budget {
            Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
            break child.wait().unwrap().code();
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let mut stderr = String::new();
    use std::io::Read;
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    Outcome { status, stderr, wall: t0.elapsed(), dir }
}

/// impacts.csv as rows of column → value.
fn impacts(dir: &Path) -> Vec<HashMap<String, f64>> {
    csv(&dir.join("impacts.csv"))
}

fn csv(path: &Path) -> Vec<HashMap<String, f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut lines = text.lines();
    let Some(h) = lines.next() else { return Vec::new() };
    let header: Vec<&str> = h.split(',').collect();
    lines
        // An empty field (ball_speed_at_bed when the ball met no bed sphere) is left out.
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter(|(_, v)| !v.is_empty())
                .map(|(k, v)| (k.to_string(), v.parse().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// The table row of a case, checked ([`check`]).
fn row(name: &str, what: &str, o: &Outcome, extra: &str) -> String {
    let text = record(name, what, o, extra);
    check(name, o);
    text
}

/// The table row of a case; asserts nothing non-finite.
fn record(name: &str, what: &str, o: &Outcome, extra: &str) -> String {
    let rows = impacts(&o.dir);
    assert!(!o.stderr.contains("non-finite"), "{name}: {}", o.stderr);
    for r in &rows {
        for (k, v) in r {
            assert!(v.is_finite(), "{name}: impacts.csv {k} = {v}");
        }
    }
    let outcome = match o.status {
        Some(0) => "completed".to_string(),
        Some(130) => format!("stopped by the {:.0}-minute budget", o.wall.as_secs_f64() / 60.0),
        _ => format!("stopped: {}", o.stderr.trim().replace('|', "/").chars().take(160).collect::<String>()),
    };
    let max = |k: &str| rows.iter().map(|r| r[k]).fold(0.0, f64::max);
    let last = rows.last();
    let in_play = last.map_or(1.0, |r| r["e_ball_added"]).max(1e-300);
    let worst_res = rows.iter().map(|r| r["energy_residual"].abs()).fold(0.0, f64::max) / in_play;
    let injected = last.map_or(0.0, |r| r["e_injected"]);
    let airborne = last.map_or(0.0, |r| r["airborne"] / r["particles"].max(1.0));
    let text = format!(
        "| {what} | {outcome} | {} | {} | {:.2} | {} | {:.2e} | {:.2e} J ({:.1e} of the ball's) | {:.0} % | {:.1} | {} | {:.1} min | {extra} |\n",
        rows.len(),
        last.map_or(0.0, |r| r["particles"]),
        max("max_overlap_ratio"),
        max("engulfed"),
        worst_res,
        injected,
        injected / in_play,
        100.0 * airborne,
        last.map_or(0.0, |r| r["max_speed"]),
        rows.iter().map(|r| r["placement_skips"]).sum::<f64>(),
        o.wall.as_secs_f64() / 60.0,
    );
    std::fs::write(work().join(format!("{name}.md")), &text).unwrap();
    eprint!("{text}");
    text
}

/// The assertions every strike case makes (see the module docs).
fn check(name: &str, o: &Outcome) {
    let rows = impacts(&o.dir);
    assert!(!rows.is_empty(), "{name}: no strike completed: {}", o.stderr);
    assert!(matches!(o.status, Some(0) | Some(130)), "{name}: stopped by a guard: {}", o.stderr);
    let feed = rows[0]["total_mass"];
    for r in &rows {
        let in_play = r["e_ball_added"].max(1e-300);
        assert!(
            r["energy_residual"].abs() <= 1e-3 * in_play,
            "{name}: strike {}: residual {} of {in_play} J",
            r["impact"],
            r["energy_residual"]
        );
        assert!(
            (r["total_mass"] - feed).abs() <= 1e-12 * feed,
            "{name}: strike {}: mass {}",
            r["impact"],
            r["total_mass"]
        );
        assert_eq!(r["placement_skips"], 0.0, "{name}: strike {}: placement skips", r["impact"]);
    }
    let mut ratios: Vec<f64> = csv(&o.dir.join("collisions.csv"))
        .iter()
        .filter(|e| e["broke"] == 1.0 && e["energy"] > 0.0)
        .map(|e| e["injected_energy"].abs() / e["energy"])
        .collect();
    if !ratios.is_empty() {
        ratios.sort_by(f64::total_cmp);
        let p99 = ratios[((0.99 * ratios.len() as f64).ceil() as usize).clamp(1, ratios.len()) - 1];
        assert!(p99 <= 1e-3, "{name}: injected energy at the 99th percentile {p99:e} of E_c");
        assert!(ratios.iter().all(|r| *r <= 0.05), "{name}: a breakage injected {:e} of E_c", ratios.last().unwrap());
    }
    let (z, obs, exp) = breakage_z(&o.dir);
    if exp > 0.0 {
        assert!(z.abs() < 3.0, "{name}: breakages {obs} against Σ S = {exp:.1}: z = {z:.2}");
    }
}

/// Breakages against the Vogel–Peukert draws of the strike events in collisions.csv:
/// z = (observed − Σ S) / √(Σ S(1 − S)) over events on breakable sizes.
fn breakage_z(dir: &Path) -> (f64, f64, f64) {
    let (f_mat, d_w_min, feed) = (9.24, 0.0214, 0.0254);
    let (mut obs, mut exp, mut var) = (0.0, 0.0, 0.0);
    for e in csv(&dir.join("collisions.csv")) {
        let d = e["diameter"];
        if d <= 0.1 * feed * (1.0 + 1e-9) {
            continue; // the smallest class cannot break
        }
        let w_min = d_w_min / d;
        let s =
            if e["specific_energy"] <= w_min { 0.0 } else { 1.0 - (-f_mat * d * (e["specific_energy"] - w_min)).exp() };
        obs += e["broke"];
        exp += s;
        var += s * (1.0 - s);
    }
    ((obs - exp) / var.sqrt().max(1e-300), obs, exp)
}

const MIN: u64 = 60;

#[test]
#[ignore]
fn strike_at_twice_the_study_speed() {
    let scene =
        run1_with(&[("impact_speed = 10.8", "impact_speed = 21.6"), ("name = \"paper-run1\"", "name = \"stress-2x\"")]);
    let o = run_case("2x", &scene, 3, Duration::from_secs(20 * MIN));
    row("2x", "strikes at 2× (21.6 m/s), 3 strikes", &o, "");
}

#[test]
#[ignore]
fn strike_at_three_times_the_study_speed() {
    let scene = run1_with(&[
        ("impact_speed = 10.8", "impact_speed = 32.4"),
        ("count = 50", "count = 60"),
        ("name = \"paper-run1\"", "name = \"stress-3x\""),
    ]);
    let o = run_case("3x", &scene, 3, Duration::from_secs(30 * MIN));
    let (z, obs, exp) = breakage_z(&o.dir);
    row(
        "3x",
        "strikes at 3× (32.4 m/s), 60 feed spheres, 3 strikes",
        &o,
        &format!("breakages {obs} vs Σ S = {exp:.1}, z = {z:.2}"),
    );
}

#[test]
#[ignore]
fn bed_of_the_smallest_fragments_struck() {
    let scene = run1_with(&[
        ("count = 50\ndiameter = 0.0254", "count = 1500\ndiameter = 0.00254"),
        ("name = \"paper-run1\"", "name = \"stress-fine-bed\""),
    ]);
    let o = run_case("fine-bed", &scene, 3, Duration::from_secs(25 * MIN));
    row("fine-bed", "bed of 1,500 spheres of 2.54 mm (30:1 to the ball), 3 strikes", &o, "");
}

#[test]
#[ignore]
fn largest_stable_step_factor() {
    // Stable: 3 strikes of run 1 without a guard stopping the run. Bisection on step_factor.
    let trial = |f: f64| -> (bool, Outcome) {
        let scene = run1_with(&[
            ("[run]", &format!("[time]\nstep_factor = {f}\n\n[run]")),
            ("name = \"paper-run1\"", "name = \"stress-step\""),
        ]);
        let o = run_case(&format!("step-{f:.4}"), &scene, 3, Duration::from_secs(20 * MIN));
        (o.status == Some(0), o)
    };
    let (mut lo, mut hi) = (0.1, 0.8);
    let mut log = String::new();
    let (ok_lo, at_default) = trial(lo);
    assert!(ok_lo, "the default step is stable");
    // The default step is held to every accuracy check; the bound found below only to
    // stability (at 2.75× the default step the residual is 1.8e-3 of the energy fed).
    check("step-default", &at_default);
    let (ok_hi, _) = trial(hi);
    if ok_hi {
        lo = hi;
    } else {
        for _ in 0..5 {
            let mid = 0.5 * (lo + hi);
            let (ok, o) = trial(mid);
            log += &format!("{mid:.3}: {}; ", if ok { "stable" } else { "unstable" });
            let _ = o;
            if ok {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    assert!(lo >= 2.0 * 0.1, "the stable bound {lo} is not twice the default step factor 0.1");
    let (_, o) = trial(lo);
    record(
        "step",
        &format!("largest stable step_factor on run 1 over 3 strikes: {lo:.3} (unstable at {hi:.3})"),
        &o,
        &log,
    );
}

#[test]
#[ignore]
fn long_run_of_run_1() {
    let scene = run1_with(&[("name = \"paper-run1\"", "name = \"stress-long\"")]);
    let o = run_case("long", &scene, 100, Duration::from_secs(40 * MIN));
    row("long", "long run of run 1 (peak mode, crush on), 40-minute budget", &o, "");
}

#[test]
#[ignore]
fn fragments_inserted_into_the_packed_bed() {
    use dembreak::breakage::commit::{Candidate, Origin};
    let scene = root().join("data/scenes/paper-run1.toml");
    let t0 = Instant::now();
    let mut sim = dembreak::run::build_simulation(&scene, 1).unwrap();
    dembreak::run::settle(&mut sim, &mut dembreak::progress::Reporter::new(true)).unwrap();
    sim.canonicalize().unwrap();
    sim.start_ledger();
    let e_before = sim.total_energy();
    // Break the ten spheres nearest the bed's centre at once, as at 10.8 m/s (W_m = 58 J/kg).
    let p = &sim.state.particles;
    let centre = glam::DVec3::new(0.0508, 0.0508, 0.02);
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| {
        sim.setup
            .domain
            .separation(p.position[a], centre)
            .length()
            .total_cmp(&sim.setup.domain.separation(p.position[b], centre).length())
    });
    let mut cands: Vec<Candidate> = order[..10]
        .iter()
        .map(|&k| Candidate { index: k, id: p.id[k], w_m: 58.32, origin: Origin::Doomed(None) })
        .collect();
    let broken = sim.commit(&mut cands).unwrap();
    let injected = sim.state.ledger.injected;
    let (mut worst_res, mut deepest) = (0.0f64, 0.0f64);
    let steps = (0.2 / sim.state.dt) as usize;
    for _ in 0..steps {
        sim.step().unwrap();
        worst_res = worst_res.max(sim.energy_residual().abs());
        deepest = deepest.max(sim.state.stats.max_overlap_ratio);
    }
    let speed = sim.max_speed();
    let text = format!(
        "| fragments inserted into the packed settled bed: {broken} spheres broken in place at once, 0.2 s after | completed | – | {} | {deepest:.2} | {} | {:.2e} of the bed's {e_before:.3} J | {injected:.2e} J | {:.0} % | {speed:.3} | {} | {:.1} min | largest speed after 0.2 s |\n",
        sim.state.particles.len(),
        sim.state.stats.engulfed,
        worst_res / e_before.abs(),
        100.0 * sim.airborne() as f64 / sim.state.particles.len() as f64,
        sim.state.stats.placement_skips,
        t0.elapsed().as_secs_f64() / 60.0
    );
    std::fs::write(work().join("inserted.md"), &text).unwrap();
    eprint!("{text}");
    assert_eq!(broken, 10);
    assert!(speed.is_finite());
    assert!(worst_res <= 1e-3 * e_before.abs(), "residual {worst_res:e} of the bed's {e_before} J");
    let total = sim.state.particles.total_mass() + sim.state.fines_mass;
    assert!(
        (total - sim.state.feed_mass).abs() <= 1e-12 * sim.state.feed_mass,
        "mass {total} vs feed {}",
        sim.state.feed_mass
    );
    assert_eq!(sim.state.stats.placement_skips, 0);
}
