//! The accuracy–cost study's in-process workloads (`scripts/accuracy-cost.sh` runs it and adds
//! the breakage runs): error against the finest setting, and cost, as `time.step_factor` (dt
//! as a fraction of the smallest sphere's Rayleigh time) grows.
//!
//! - `binary`: head-on elastic impacts of two of the study's smallest fragments (2.54 mm
//!   limestone, E = 10 MPa, ν = 0.4) at 1, 3 and 10 m/s against the closed forms of Hertz
//!   theory: the maximum overlap, the contact time and the rebound speed. The worst relative
//!   error of the three is reported. Cost: steps per contact.
//! - `strike`: one strike of the study's run 1 (ball at 10.8 m/s, no breakage) on one bed,
//!   settled once at the finest factor: the ball's rebound speed, the mean W_m and count of
//!   the strike events, and the deepest overlap, against the finest factor. Cost: the
//!   cycle's wall time on one thread.
//!
//! Usage: `cargo bench --bench accuracy_cost -- --out DIR [--factors 0.05,0.1,...]`; writes
//! `DIR/binary.csv` and `DIR/strike.csv`. Without `--out` (as under a plain `cargo bench`) it
//! prints this usage and does nothing.

use dembreak::contact::{hertz, PairParams};
use dembreak::progress::Reporter;
use dembreak::run::{settle, simulation_from_toml};
use dembreak::sim::Simulation;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

const FINEST: f64 = 0.025;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| args.iter().position(|a| a == name).and_then(|k| args.get(k + 1)).cloned();
    let Some(out) = arg("--out").map(PathBuf::from) else {
        eprintln!("accuracy_cost: run as `cargo bench --bench accuracy_cost -- --out DIR [--factors a,b,...]` (scripts/accuracy-cost.sh)");
        return;
    };
    let factors: Vec<f64> = arg("--factors")
        .unwrap_or_else(|| "0.05,0.1,0.15,0.2,0.25,0.3,0.4,0.5".into())
        .split(',')
        .map(|s| s.parse().expect("--factors: numbers"))
        .collect();
    std::fs::create_dir_all(&out).expect("create the output folder");
    dembreak::analysis::plot::register_fonts();
    let b = binary(&out, &factors);
    let s = strike(&out, &factors);
    plot(
        &out.join("accuracy-cost.png"),
        &[("binary impacts (worst of 1, 3, 10 m/s)", b), ("one strike (worst of 4 measures)", s)],
    )
    .expect("accuracy-cost.png");
    eprintln!("accuracy_cost: wrote {}", out.join("accuracy-cost.png").display());
}

/// Error against cost (steps per simulated second relative to step factor 0.1), log–log.
fn plot(path: &Path, series: &[(&str, Vec<(f64, f64)>)]) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts: Vec<(f64, f64)> = series.iter().flat_map(|s| s.1.iter().copied()).filter(|p| p.1 > 0.0).collect();
    let (x0, x1) = pts.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (y0, y1) = pts.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption("Accuracy against cost: time.step_factor from 0.5 (left) to 0.05 (right)", ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((0.8 * x0..1.25 * x1).log_scale(), (0.5 * y0..2.0 * y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("cost: steps per simulated second, relative to step_factor 0.1 (= 0.1 / step_factor)")
        .y_desc("relative error against step_factor 0.025")
        .label_style(("sans-serif", 16))
        .draw()?;
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
    for (k, (label, pts)) in series.iter().enumerate() {
        let c = colours[k % 2];
        let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.1 > 0.0).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 18))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Rayleigh time of a sphere (s): πR√(ρ/G)/(0.1631ν + 0.8766).
fn rayleigh(r: f64, rho: f64, e: f64, nu: f64) -> f64 {
    let g = e / (2.0 * (1.0 + nu));
    std::f64::consts::PI * r * (rho / g).sqrt() / (0.1631 * nu + 0.8766)
}

fn binary(out: &Path, factors: &[f64]) -> Vec<(f64, f64)> {
    let mut worst = Vec::new();
    let (rho, y, nu, d) = (2580.0, 1.0e7, 0.4, 0.00254);
    let r = 0.5 * d;
    let m = rho * std::f64::consts::PI / 6.0 * d * d * d;
    let (m_eff, r_eff) = (0.5 * m, 0.5 * r);
    let e_star = PairParams::mix([y, y], [nu, nu], 0.0, 0.0, 0.0).e_star;
    let mut csv = std::fs::File::create(out.join("binary.csv")).expect("binary.csv");
    writeln!(csv, "step_factor,speed,steps_per_contact,overlap_error,contact_time_error,rebound_error,error").unwrap();
    for &f in factors {
        for v in [1.0, 3.0, 10.0] {
            let dt = f * rayleigh(r, rho, y, nu);
            let t_c = hertz::contact_time(m_eff, r_eff, e_star, v);
            let delta_max = hertz::max_overlap(m_eff, r_eff, e_star, v);
            // Start apart by a fraction of a step's travel, at an offset no step size favours.
            let gap = 0.37 * v * dt;
            let text = format!(
                "name = \"binary\"\n[domain]\ngravity = [0.0, 0.0, 0.0]\n\
                 [materials.rock]\ndensity = {rho:e}\nyoungs_modulus = {y:e}\npoisson_ratio = {nu}\n\
                 [[pairs]]\nmaterials = [\"rock\", \"rock\"]\nfriction = 0.0\nrolling_friction = 0.0\nnormal_damping = 0.0\n\
                 [[particles]]\nmaterial = \"rock\"\ndiameter = {d:e}\nposition = [0.0, 0.0, 0.0]\nvelocity = [{:e}, 0.0, 0.0]\n\
                 [[particles]]\nmaterial = \"rock\"\ndiameter = {d:e}\nposition = [{:e}, 0.0, 0.0]\nvelocity = [{:e}, 0.0, 0.0]\n\
                 [time]\nstep = {dt:e}\n",
                0.5 * v,
                d + gap,
                -0.5 * v
            );
            let mut s = simulation_from_toml(&text, Path::new("binary"), 1).expect("binary scene");
            let overlap = |s: &Simulation| {
                let p = &s.state.particles;
                p.radius[0] + p.radius[1] - (p.position[1] - p.position[0]).length()
            };
            let (mut t_in, mut t_out, mut deepest, mut prev) = (None, None, 0.0f64, overlap(&s));
            for _ in 0..(4.0 * t_c / dt) as usize + 10 {
                s.step().expect("step");
                let now = overlap(&s);
                let t = s.state.time;
                if prev <= 0.0 && now > 0.0 && t_in.is_none() {
                    t_in = Some(t - dt * now / (now - prev));
                }
                if prev > 0.0 && now <= 0.0 && t_out.is_none() {
                    t_out = Some(t - dt * now / (now - prev));
                }
                deepest = deepest.max(now);
                prev = now;
            }
            let p = &s.state.particles;
            let rebound = (p.velocity[0] - p.velocity[1]).x.abs();
            let rel = |a: f64, b: f64| (a - b).abs() / b;
            let e_o = rel(deepest, delta_max);
            let e_t = rel(t_out.expect("parted") - t_in.expect("met"), t_c);
            let e_v = rel(rebound, v);
            let steps = t_c / dt;
            writeln!(csv, "{f},{v},{steps:.2},{e_o:.3e},{e_t:.3e},{e_v:.3e},{:.3e}", e_o.max(e_t).max(e_v)).unwrap();
            match worst.last_mut() {
                Some((x, e)) if *x == 0.1 / f => *e = f64::max(*e, e_o.max(e_t).max(e_v)),
                _ => worst.push((0.1 / f, e_o.max(e_t).max(e_v))),
            }
        }
    }
    eprintln!("accuracy_cost: wrote {}", out.join("binary.csv").display());
    worst
}

/// The study's run 1 scene without breakage, at a step factor.
fn strike_scene(f: f64) -> String {
    let text = std::fs::read_to_string("data/scenes/paper-run1.toml").expect("data/scenes/paper-run1.toml");
    let cut = text.find("[breakage]").expect("a [breakage] table");
    let rest = &text[cut..];
    let end = rest[1..].find("\n[").map_or(rest.len(), |k| k + 1);
    format!("{}{}\n[time]\nstep_factor = {f}\n", &text[..cut], &rest[end..])
}

fn strike(out: &Path, factors: &[f64]) -> Vec<(f64, f64)> {
    let mut worst_of = Vec::new();
    // The bed, settled once at the finest factor.
    let mut bed = simulation_from_toml(&strike_scene(FINEST), Path::new("strike"), 1).expect("strike scene");
    settle(&mut bed, &mut Reporter::new(true)).expect("settle");
    let ck = bed.checkpoint(Vec::new());
    let mut rows = Vec::new();
    for &f in std::iter::once(&FINEST).chain(factors) {
        let fresh = simulation_from_toml(&strike_scene(f), Path::new("strike"), 1).expect("strike scene");
        let mut state = ck.state.clone();
        state.dt = fresh.setup.dt_for(&state.particles.radius, &state.particles.material);
        let mut s = Simulation::restore(fresh.setup, state, 1).expect("restore");
        let wall = Instant::now();
        let steps0 = s.state.step;
        let cycle = |s: &mut Simulation| -> Result<(), dembreak::error::SimError> {
            s.start_cycle()?;
            let end = s.state.cycle_start + s.setup.scene.ball.as_ref().expect("ball").period;
            while s.state.time < end - 0.5 * s.state.dt {
                s.step()?;
            }
            s.end_cycle()
        };
        if let Err(e) = cycle(&mut s) {
            // Unstable at this step: no error to measure.
            eprintln!("accuracy_cost: step factor {f}: unstable ({})", e.0);
            rows.push((f, f64::NAN, s.state.step - steps0, f64::NAN, f64::NAN, 0, f64::NAN));
            continue;
        }
        let wall = wall.elapsed().as_secs_f64();
        let ball_mass = s.state.ball.as_ref().map_or(0.0, |b| b.mass);
        let rebound = (2.0 * s.state.stats.ball_energy_out / ball_mass).sqrt();
        let w: Vec<f64> = s.state.events.iter().map(|e| e.specific_energy).collect();
        let mean_w = w.iter().sum::<f64>() / w.len().max(1) as f64;
        rows.push((f, wall, s.state.step - steps0, rebound, mean_w, w.len(), s.state.stats.max_overlap_ratio));
    }
    let mut csv = std::fs::File::create(out.join("strike.csv")).expect("strike.csv");
    writeln!(
        csv,
        "step_factor,wall_s,steps,rebound_speed,mean_w_m,events,max_overlap_ratio,rebound_error,mean_w_m_error,events_error,overlap_error,error"
    )
    .unwrap();
    let reference = rows[0];
    for &(f, wall, steps, rebound, mean_w, events, overlap) in &rows[1..] {
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let errs = [
            rel(rebound, reference.3),
            rel(mean_w, reference.4),
            rel(events as f64, reference.5 as f64),
            rel(overlap, reference.6),
        ];
        let worst = if wall.is_nan() { f64::NAN } else { errs.iter().copied().fold(0.0, f64::max) };
        if worst.is_finite() {
            worst_of.push((0.1 / f, worst));
        }
        writeln!(
            csv,
            "{f},{wall:.3},{steps},{rebound:.5},{mean_w:.4},{events},{overlap:.4},{:.3e},{:.3e},{:.3e},{:.3e},{worst:.3e}",
            errs[0], errs[1], errs[2], errs[3]
        )
        .unwrap();
    }
    eprintln!(
        "accuracy_cost: wrote {} (reference: step factor {FINEST}, {:.1} s)",
        out.join("strike.csv").display(),
        reference.1
    );
    worst_of
}
