//! The run driver behind `dembreak run` and `dembreak extend`: build the scene (or restore a
//! checkpoint), settle the bed, run (a duration, or strike cycles), and write the outputs:
//! `impacts.csv` and `collisions.csv` per strike, `checkpoints/impact-NNNNNN.h5` every
//! `run.checkpoint_every` strikes, `final.h5`, `particles.xdmf` and `run.json`.
//!
//! SIGINT and SIGTERM set a flag ([`request_stop`]); the loops finish the current step, write
//! `interrupted.h5` and return [`Interrupted`] (exit 130). `extend` continues from it exactly.

use crate::error::{InputError, Interrupted, SimError};
use crate::io::checkpoint;
use crate::io::csv::{CsvOut, ImpactRow, SizeClasses};
use crate::io::xdmf;
use crate::progress::Reporter;
use crate::scene::Scene;
use crate::setup::{build, Setup};
use crate::sim::Simulation;
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

static STOP: AtomicBool = AtomicBool::new(false);

/// Ask the running loops to stop after the current step (signal handlers call this).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Has a stop been asked for (SIGINT, SIGTERM)?
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Options of `dembreak run` / `extend`.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Strikes to run (overrides `run.impacts`; for `extend`, strikes to add).
    pub impacts: Option<u64>,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// No progress output.
    pub quiet: bool,
    /// Run even when more than [`MAX_STEPS`] steps are expected (`--allow-long`).
    pub allow_long: bool,
}

/// Runs expected to need more steps than this are refused (exit 2) unless `--allow-long` is
/// given: at this engine's 1e7–3e7 particle-steps/s, 1e10 steps of even one sphere are hours.
pub const MAX_STEPS: f64 = 1e10;

/// The steps a run is expected to take: its strikes (or duration) at the step it starts with
/// (`low`, certain) and once fragments of the smallest sieve class set the step (`high`), and
/// at most `settle` steps of settling (a bound: settling stops once the bed is at rest).
pub struct Expected {
    /// Steps of the strikes or the duration at the starting dt.
    pub low: f64,
    /// The same at the smallest fragment's dt.
    pub high: f64,
    /// Settling steps at most (`bed.settle_time` / dt), for a bed not yet settled.
    pub settle: f64,
    /// The scene key that sets `low` (for the refusal).
    pub key: &'static str,
    /// How `low` was found, in words.
    pub how: String,
}

/// The steps `sim` will take for `strikes` more strikes (a ball scene) or `duration` s, and
/// its settling for a bed not yet settled.
pub fn expected_steps(sim: &Simulation, strikes: Option<u64>) -> Expected {
    let scene = &sim.setup.scene;
    let dt = sim.state.dt.max(f64::MIN_POSITIVE);
    // The Rayleigh time is linear in the radius: the smallest class's fragments scale dt down.
    let smallest_now = sim.state.particles.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let classes = &sim.setup.classes;
    let fragment = scene.breakage.as_ref().and_then(|_| Some(0.5 * classes.sieves.last()? * classes.feed_diameter));
    let shrink = match (scene.step_rule(), fragment) {
        (crate::scene::StepRule::Rayleigh(_), Some(r)) if smallest_now.is_finite() && r < smallest_now => {
            smallest_now / r
        }
        _ => 1.0,
    };
    let settle = match (&scene.bed, sim.state.settled) {
        (Some(b), false) => b.settle_time / dt,
        _ => 0.0,
    };
    let (low, key, how) = match (strikes, &scene.ball) {
        (Some(n), Some(b)) => {
            let per = b.period / dt;
            let key = if per > MAX_STEPS { "ball.period" } else { "run.impacts" };
            (n as f64 * per, key, format!("{n} strikes × period {} s / dt {dt:.3e} s", b.period))
        }
        _ => {
            let d = scene.run.duration.unwrap_or(0.0);
            (d / dt, "run.duration", format!("duration {d} s / dt {dt:.3e} s"))
        }
    };
    Expected { low, high: low * shrink, settle, key, how }
}

/// Say how many steps the run expects; refuse it (exit 2) above [`MAX_STEPS`] unless asked.
fn check_expected(
    sim: &Simulation,
    strikes: Option<u64>,
    label: &Path,
    opts: &RunOptions,
    reporter: &Reporter,
) -> anyhow::Result<()> {
    let e = expected_steps(sim, strikes);
    if (e.low > MAX_STEPS && !opts.allow_long) || !e.low.is_finite() {
        return Err(InputError::new(
            label,
            e.key,
            format!(
                "the run needs about {:.2e} steps ({}), more than it could finish (limit {MAX_STEPS:e}; \
                 pass --allow-long to run it anyway)",
                e.low, e.how
            ),
        )
        .into());
    }
    let later = if e.high > 1.01 * e.low {
        format!(", up to {:.2e} once fragments of the smallest class set dt", e.high)
    } else {
        String::new()
    };
    let settle = if e.settle > 0.0 { format!("; settling first, at most {:.2e}", e.settle) } else { String::new() };
    reporter.line(&format!("expected steps: {:.2e} ({}){later}{settle}", e.low, e.how));
    Ok(())
}

/// What `run.json` records.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    /// dembreak's version.
    pub version: &'static str,
    /// The scene file.
    pub scene: String,
    /// Worker threads.
    pub threads: usize,
    /// Particles at the end.
    pub particles: usize,
    /// Strikes completed.
    pub impacts: u64,
    /// Steps taken.
    pub steps: u64,
    /// Time step at the end (s).
    pub dt: f64,
    /// Simulated time (s).
    pub simulated_time: f64,
    /// Steps of the settling.
    pub settle_steps: u64,
    /// Simulated settling time (s).
    pub settle_time: f64,
    /// Wall time of this invocation (s).
    pub wall_time_s: f64,
    /// Particle-steps per second of wall time over this invocation's steps.
    pub particle_steps_per_s: f64,
    /// Full pair-list builds.
    pub neighbour_builds: u64,
    /// Partial pair-list updates (a few movers re-listed).
    pub neighbour_updates: u64,
    /// Breakage commits that broke or crushed something (each a full pair-list build).
    pub breakage_commits: u64,
    /// Wall time of each stage of the step over this invocation, settling included (s).
    pub stage_seconds: crate::sim::StageTimes,
    /// Which version of the hot loops ran: `avx2` or `baseline` ([`crate::simd`]; the same
    /// bits either way).
    pub vector_path: &'static str,
}

/// Build a scene's simulation (bed placed, not yet settled).
pub fn build_simulation(scene_path: &Path, threads: usize) -> anyhow::Result<Simulation> {
    let text = std::fs::read_to_string(scene_path)
        .map_err(|e| InputError::new(scene_path, "", format!("cannot read scene: {e}")))?;
    simulation_from_text(text, scene_path, threads)
}

/// Build a simulation from scene text; `label` names the source in error messages.
pub fn simulation_from_toml(text: &str, label: &Path, threads: usize) -> anyhow::Result<Simulation> {
    simulation_from_text(text.to_string(), label, threads)
}

/// [`simulation_from_toml`] keeping the text it is given (the run's one copy, for snapshots).
fn simulation_from_text(text: String, label: &Path, threads: usize) -> anyhow::Result<Simulation> {
    let scene = Scene::from_toml(&text, label)?;
    let setup = Setup::from_scene(scene, text);
    let state = build::initial_state(&setup.scene, &setup, label)?;
    Ok(Simulation::new(setup, state, threads)?)
}

/// Size class of each particle (0 = top size).
fn size_class_view(sim: &Simulation) -> Vec<u8> {
    let classes = &sim.setup.classes;
    sim.state.particles.radius.iter().map(|r| classes.class_of(2.0 * r) as u8).collect()
}

/// Write a light frame `frames/frame-KKKKKKKK.h5` (K = time / interval) and refresh
/// `frames.xdmf`.
fn light_frame(sim: &Simulation, out: &Path, k: u64) -> anyhow::Result<()> {
    let path = out.join(format!("frames/frame-{k:08}.h5"));
    xdmf::write_frame(&path, sim.state.time, &sim.state.particles, &size_class_view(sim), sim.state.ball.as_ref())
        .with_context(|| format!("cannot write {}", path.display()))?;
    xdmf::update_frames(out).with_context(|| format!("cannot write {}", out.join("frames.xdmf").display()))
}

/// Write a snapshot (a full checkpoint plus the size-class view) and refresh the XDMF.
fn snapshot(sim: &Simulation, out: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let view = size_class_view(sim);
    let path = out.join(name);
    checkpoint::write(&path, sim.snapshot(&view))?;
    xdmf::update(out).with_context(|| format!("cannot write {}", out.join("particles.xdmf").display()))?;
    Ok(path)
}

/// Stop now: write `interrupted.h5` and return the [`Interrupted`] error.
fn interrupt(sim: &Simulation, out: &Path) -> anyhow::Error {
    let path = out.join("interrupted.h5");
    match checkpoint::write(&path, sim.snapshot(&size_class_view(sim))) {
        Ok(()) => Interrupted { checkpoint: path.display().to_string() }.into(),
        Err(e) => e.context("interrupted, and the checkpoint could not be written"),
    }
}

/// Settle the bed under gravity: step until every sphere's surface speed |v| + R|ω| is below
/// `bed.settle_speed` at two checks 0.01 s apart, no earlier than the free-fall time of the
/// loose column. Returns the number of steps taken.
pub fn settle(sim: &mut Simulation, reporter: &mut Reporter) -> Result<u64, SimError> {
    let Some(bed) = sim.setup.scene.bed.clone() else {
        return Ok(0);
    };
    let g = sim.setup.domain.gravity.length();
    let top = sim.state.particles.position.iter().map(|x| x.z).fold(0.0, f64::max);
    let t_fall = (2.0 * top / g).sqrt();
    let t0 = sim.state.time;
    let s0 = sim.state.step;
    let check_every = ((0.01 / sim.state.dt).ceil() as u64).max(1);
    let mut calm_checks = 0;
    reporter.start("settling the bed", None);
    loop {
        for _ in 0..check_every {
            sim.step()?;
            if stop_requested() {
                return Err(SimError("interrupted".into()));
            }
        }
        let t = sim.state.time - t0;
        let speed = sim.max_surface_speed();
        reporter.message(&format!("t = {t:.3} s, max speed {speed:.2e} m/s"));
        if t >= t_fall && speed < bed.settle_speed {
            calm_checks += 1;
            if calm_checks >= 2 {
                break;
            }
        } else {
            calm_checks = 0;
        }
        if t > bed.settle_time {
            return Err(SimError(format!(
                "the bed did not settle within bed.settle_time = {} s (max speed {speed:.3e} m/s)",
                bed.settle_time
            )));
        }
    }
    sim.state.settled = true;
    reporter.finish(&format!("bed settled after {:.3} s ({} steps)", sim.state.time - t0, sim.state.step - s0));
    Ok(sim.state.step - s0)
}

/// Run a scene without a ball for `duration` seconds.
fn run_duration(sim: &mut Simulation, duration: f64, out: &Path, reporter: &mut Reporter) -> anyhow::Result<()> {
    let t_end = sim.state.time + duration;
    let steps = (duration / sim.state.dt).round() as u64;
    reporter.start("running", Some(steps));
    let mut done = 0u64;
    while sim.state.time < t_end - 0.5 * sim.state.dt {
        sim.step()?;
        if stop_requested() {
            return Err(interrupt(sim, out));
        }
        done += 1;
        if done.is_multiple_of(256) {
            reporter.set(done);
        }
    }
    sim.check_residual()?;
    reporter.finish(&format!("ran {done} steps"));
    warn_lost(sim, reporter, "the run");
    Ok(())
}

/// The warning for spheres dropped below the floor (`run.lost = "drop"`), if any.
fn warn_lost(sim: &Simulation, reporter: &mut Reporter, when: &str) {
    if sim.state.stats.lost > 0 {
        reporter.line(&format!(
            "warning: {when}: {} spheres fell entirely below the floor and were dropped (run.lost = \"drop\"); \
             their mass is in the fines",
            sim.state.stats.lost
        ));
    }
}

/// What a strike run does after a strike's outputs are written ([`run_strikes_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AfterStrike {
    /// Go on.
    Continue,
    /// Stop here, with a checkpoint of this strike boundary (written if the schedule did not).
    Stop,
}

/// Run strike cycles until `target` strikes are complete (finishing a cycle in progress
/// first), writing one `impacts.csv` row per strike (and its events to `collisions.csv`) when
/// its cycle ends, and a snapshot every `run.checkpoint_every` strikes.
pub fn run_strikes(
    sim: &mut Simulation,
    target: u64,
    out: &Path,
    append: bool,
    reporter: &mut Reporter,
) -> anyhow::Result<()> {
    run_strikes_with(sim, target, out, append, reporter, &mut |_: &Simulation, _: &Path| AfterStrike::Continue)
}

/// [`run_strikes`], asking `after` at each strike boundary (once the strike's rows and
/// scheduled snapshot are written) whether to go on. Returns when `target` is reached or
/// `after` said stop.
pub fn run_strikes_with(
    sim: &mut Simulation,
    target: u64,
    out: &Path,
    append: bool,
    reporter: &mut Reporter,
    after: &mut (dyn FnMut(&Simulation, &Path) -> AfterStrike + Send),
) -> anyhow::Result<()> {
    let classes = sim.setup.classes.clone();
    let mut csv = CsvOut::open(out, &classes, append)?;
    let period = sim.setup.scene.ball.as_ref().expect("scene has a ball").period;
    let every = sim.setup.scene.run.checkpoint_every;
    let frame_dt = sim.setup.scene.output.as_ref().and_then(|o| o.frame_interval);
    let first = sim.state.impact;
    reporter.start("striking", Some(target.saturating_sub(first)));
    while sim.state.impact < target {
        if !sim.state.in_cycle {
            sim.start_cycle()?;
        }
        let end = sim.state.cycle_start + period;
        while sim.state.time < end - 0.5 * sim.state.dt {
            let before = sim.state.time;
            sim.step()?;
            if stop_requested() {
                return Err(interrupt(sim, out));
            }
            // Light frames at multiples of the interval, while the ball is in play.
            if let Some(f) = frame_dt {
                let k = (sim.state.time / f).floor() as u64;
                if k > (before / f).floor() as u64 && sim.state.ball.is_some_and(|b| b.active) {
                    light_frame(sim, out, k)?;
                }
            }
        }
        sim.end_cycle()?;
        warn_lost(sim, reporter, &format!("strike {}", sim.state.impact));
        if sim.state.stats.engulfed > 0 {
            reporter.line(&format!(
                "warning: strike {}: up to {} spheres at once had their centre inside another body (engulfed){}; \
                 if they come with fast spheres, a smaller time.step_factor may help",
                sim.state.impact,
                sim.state.stats.engulfed,
                if sim.setup.crush { "" } else { " (breakage.crush = false keeps them)" }
            ));
        }
        if sim.state.stats.alpha_clamps > 0 {
            reporter.line(&format!(
                "warning: strike {}: α = A ln(d W_m) + B fell below {} in {} breakages and was clamped",
                sim.state.impact,
                crate::breakage::ALPHA_MIN,
                sim.state.stats.alpha_clamps
            ));
        }
        if sim.state.stats.crushed_placements > 0 {
            reporter.line(&format!(
                "note: strike {}: {} breakages of crushed parents placed with offsets to the neighbours crushing them",
                sim.state.impact, sim.state.stats.crushed_placements
            ));
        }
        if sim.state.stats.placement_skips > 0 {
            reporter.line(&format!(
                "warning: strike {}: {} breakages not applied: no room for a fragment inside the crushed parent",
                sim.state.impact, sim.state.stats.placement_skips
            ));
        }
        let row = impact_row(sim, &classes);
        let rows = csv.format_strike(&row, &sim.state.events);
        if let Some(what) = csv.first_non_finite(&rows) {
            // The books are guarded like the particles: never a finished run with inf or NaN.
            let reason = format!("strike {}: {what}: the strike's books are not finite", row.impact);
            sim.guard_tripped = Some(reason.clone());
            return Err(SimError(reason).into());
        }
        csv.write_strike(&rows)?;
        sim.state.events.clear();
        let scheduled = every.is_some_and(|n| sim.state.impact.is_multiple_of(n));
        if scheduled {
            snapshot(sim, out, &checkpoint_name(sim.state.impact))?;
        }
        reporter.set(sim.state.impact - first);
        reporter.line(&format!(
            "strike {}: {} collisions, {} breakages, {} particles, top mass {:.4e} kg",
            row.impact, row.collisions, row.breakages, row.particles, row.top_mass
        ));
        if after(sim, out) == AfterStrike::Stop {
            if !scheduled && sim.state.impact < target {
                snapshot(sim, out, &checkpoint_name(sim.state.impact))?;
            }
            break;
        }
    }
    reporter.finish(&format!("ran strikes {}–{}", first + 1, sim.state.impact));
    Ok(())
}

/// The checkpoint file of strike boundary `impact`, relative to the run folder.
pub fn checkpoint_name(impact: u64) -> String {
    format!("checkpoints/impact-{impact:06}.h5")
}

fn impact_row(sim: &Simulation, classes: &SizeClasses) -> ImpactRow {
    use crate::state::Channel;
    let p = &sim.state.particles;
    let st = &sim.state.stats;
    let class_mass = classes.masses(p.radius.iter().map(|r| 2.0 * r), &p.mass);
    ImpactRow {
        impact: sim.state.impact,
        time: sim.state.time,
        particles: p.len(),
        collisions: sim.state.events.len(),
        breakages: sim.state.events.iter().filter(|e| e.broke).count() + sim.state.stats.contact_breakages as usize,
        total_mass: p.total_mass() + sim.state.fines_mass,
        fines_mass: sim.state.fines_mass,
        top_mass: class_mass[0],
        max_overlap_ratio: sim.state.stats.max_overlap_ratio,
        kinetic_energy: p.kinetic_energy(),
        class_mass,
        ball_energy_in: sim.state.stats.ball_energy_in,
        ball_energy_out: sim.state.stats.ball_energy_out,
        breakage_energy: sim.state.events.iter().filter(|e| e.broke).map(|e| e.released_energy).sum(),
        collision_energy: sim.state.events.iter().filter(|e| e.broke).map(|e| e.energy).sum(),
        airborne: sim.airborne(),
        max_speed: sim.max_speed(),
        crushed_placements: sim.state.stats.crushed_placements,
        offset_placements: sim.state.stats.offset_placements,
        placement_skips: sim.state.stats.placement_skips,
        ball_raised: sim.state.stats.ball_raised,
        crushed: sim.state.stats.crushed,
        crush_energy: sim.state.stats.crush_energy,
        engulfed: sim.state.stats.engulfed,
        fines_placements: sim.state.stats.fines_placements,
        bed_top: st.bed_top,
        ball_speed_at_bed: (st.ball_speed_at_bed >= 0.0).then_some(st.ball_speed_at_bed),
        ball_energy_at_bed: (st.ball_speed_at_bed >= 0.0).then_some(st.ball_energy_at_bed),
        flier_strikes: st.flier_strikes,
        flier_mass_share: st.flier_mass_share,
        ball_held: st.ball_held,
        top_losses: [Channel::Struck, Channel::Crushed, Channel::ToFines, Channel::Lost]
            .map(|c| sim.state.losses.get(0, c).0),
        ledger: ledger_row(sim),
        losses: sim.state.losses.clone(),
    }
}

/// The energy ledger's columns (J), in `crate::io::csv::LEDGER_COLUMNS` order.
fn ledger_row(sim: &Simulation) -> Vec<f64> {
    let now = sim.energy_parts();
    let (d_n, d_t, d_r) = sim.dissipated(&now);
    let l = &sim.state.ledger;
    vec![
        now.kinetic,
        now.potential,
        now.normal + now.tangential,
        d_n,
        d_t,
        d_r,
        l.fines,
        l.sink,
        l.crush,
        l.injected,
        l.ball_added,
        l.ball_removed,
        sim.residual_of(&now),
    ]
}

/// `dembreak run SCENE --out DIR`.
pub fn run_scene(scene_path: &Path, out: &Path, opts: &RunOptions) -> anyhow::Result<RunInfo> {
    let sim = build_simulation(scene_path, opts.threads)?;
    run_built(sim, scene_path, out, opts, &mut |_: &Simulation, _: &Path| AfterStrike::Continue)
}

/// [`run_scene`] of a simulation already built from the scene `scene_path` names, with
/// `after` asked at each strike boundary ([`run_strikes_with`]).
pub fn run_built(
    mut sim: Simulation,
    scene_path: &Path,
    out: &Path,
    opts: &RunOptions,
    after: &mut (dyn FnMut(&Simulation, &Path) -> AfterStrike + Send),
) -> anyhow::Result<RunInfo> {
    let wall = Instant::now();
    let impacts = match &sim.setup.scene.ball {
        Some(_) => Some(opts.impacts.or(sim.setup.scene.run.impacts).ok_or_else(|| {
            InputError::new(scene_path, "run.impacts", "required for a scene with [ball] (or pass --impacts)")
        })?),
        None => None,
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create output folder {}", out.display()))?;
    let scene_copy = out.join("scene.toml");
    std::fs::write(&scene_copy, &sim.setup.scene_toml)
        .with_context(|| format!("cannot write {}", scene_copy.display()))?;
    let mut reporter = Reporter::new(opts.quiet);
    check_expected(&sim, impacts, scene_path, opts, &reporter)?;
    sim.in_pool(|sim| {
        let settle_start = sim.state.time;
        let settle_steps = match settle(sim, &mut reporter) {
            Err(e) if stop_requested() => return Err(interrupt(sim, out).context(e)),
            Err(e) => return Err(diagnose(sim, out, e.into())),
            Ok(n) => n,
        };
        let settle_time = sim.state.time - settle_start;
        sim.canonicalize()?;
        sim.start_ledger();
        let (steps0, wall0) = (sim.state.step, Instant::now());
        let r = match impacts {
            Some(n) => run_strikes_with(sim, n, out, false, &mut reporter, after),
            None => {
                let duration = sim.setup.scene.run.duration.unwrap_or(0.0);
                run_duration(sim, duration, out, &mut reporter)
            }
        };
        r.map_err(|e| diagnose(sim, out, e))?;
        finish(sim, scene_path, out, settle_steps, settle_time, wall, (steps0, wall0))
    })
}

/// `dembreak extend CHECKPOINT.h5 --impacts N --out DIR`: continue a strike run exactly.
pub fn extend(path: &Path, out: &Path, opts: &RunOptions) -> anyhow::Result<RunInfo> {
    let ck = checkpoint::read(path)?;
    extend_from(ck, path, out, opts, &mut |_: &Simulation, _: &Path| AfterStrike::Continue)
}

/// [`extend`] from a checkpoint already read from `path`, with `after` asked at each strike
/// boundary ([`run_strikes_with`]).
pub fn extend_from(
    ck: checkpoint::Checkpoint,
    path: &Path,
    out: &Path,
    opts: &RunOptions,
    after: &mut (dyn FnMut(&Simulation, &Path) -> AfterStrike + Send),
) -> anyhow::Result<RunInfo> {
    let wall = Instant::now();
    let mut sim = Simulation::from_checkpoint(ck, path, opts.threads)?;
    if sim.setup.scene.ball.is_none() {
        return Err(
            InputError::new(path, "/scene toml", "the scene has no [ball]: extend continues strike runs").into()
        );
    }
    if !sim.state.settled {
        return Err(
            InputError::new(path, "/ settled", "written while the bed was settling: run the scene again").into()
        );
    }
    let n = opts.impacts.ok_or_else(|| InputError::new(path, "--impacts", "extend needs --impacts N"))?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create output folder {}", out.display()))?;
    let mut reporter = Reporter::new(opts.quiet);
    check_expected(&sim, Some(n), path, opts, &reporter)?;
    // Rows past the checkpoint (a run stopped after writing them, by a full disk or a kill)
    // would be written again: cut them, and any half-written row.
    for name in crate::io::csv::FILES {
        let csv = out.join(name);
        let removed =
            crate::io::csv::cut(&csv, sim.state.impact).with_context(|| format!("cannot cut {}", csv.display()))?;
        if removed > 0 {
            reporter.line(&format!(
                "note: {}: removed {removed} rows past strike {} (the checkpoint's)",
                csv.display(),
                sim.state.impact
            ));
        }
    }
    sim.in_pool(|sim| {
        let (steps0, wall0) = (sim.state.step, Instant::now());
        let target = sim.state.impact + n;
        let r = run_strikes_with(sim, target, out, true, &mut reporter, after);
        r.map_err(|e| diagnose(sim, out, e))?;
        finish(sim, path, out, 0, 0.0, wall, (steps0, wall0))
    })
}

/// When a guard stopped the run (an unstable step), write `DIR/diagnostic.h5`: the full state
/// at the failing step, for a look in ParaView or `inspect`. The error passes through.
fn diagnose(sim: &Simulation, out: &Path, e: anyhow::Error) -> anyhow::Error {
    if sim.guard_tripped.is_none() {
        return e;
    }
    let path = out.join("diagnostic.h5");
    match checkpoint::write(&path, sim.snapshot(&size_class_view(sim))) {
        Ok(()) => e.context(format!("unstable step; the state is in {}", path.display())),
        Err(w) => e.context(format!("unstable step, and {} could not be written: {w:#}", path.display())),
    }
}

/// Write `final.h5`, the XDMF and `run.json`.
fn finish(
    sim: &mut Simulation,
    source: &Path,
    out: &Path,
    settle_steps: u64,
    settle_time: f64,
    wall: Instant,
    (steps0, wall0): (u64, Instant),
) -> anyhow::Result<RunInfo> {
    // The run is over: the last snapshot needs the state, not the step's workspace (at 81,600
    // spheres the pair list's buffers are a third of the process).
    sim.release_workspace();
    snapshot(sim, out, "final.h5")?;
    let n = sim.state.particles.len();
    let run_s = wall0.elapsed().as_secs_f64().max(1e-9);
    let info = RunInfo {
        version: env!("CARGO_PKG_VERSION"),
        scene: source.display().to_string(),
        threads: sim.threads(),
        particles: n,
        impacts: sim.state.impact,
        steps: sim.state.step,
        dt: sim.state.dt,
        simulated_time: sim.state.time,
        settle_steps,
        settle_time,
        wall_time_s: wall.elapsed().as_secs_f64(),
        particle_steps_per_s: n as f64 * (sim.state.step - steps0) as f64 / run_s,
        neighbour_builds: sim.pairs().builds(),
        neighbour_updates: sim.pairs().updates(),
        breakage_commits: sim.commits,
        stage_seconds: sim.times,
        vector_path: crate::simd::path_name(),
    };
    write_json(&out.join("run.json"), &info)?;
    Ok(info)
}

/// Write a JSON file (pretty, newline-terminated).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let mut s = serde_json::to_string_pretty(value)?;
    s.push('\n');
    crate::io::atomic::write_atomic(path, s.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}
