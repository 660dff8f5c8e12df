//! HDF5 checkpoints, format `dembreak-checkpoint` version 1 (layout: `schemas/checkpoint-v1.md`).
//!
//! A checkpoint is the whole restartable state: the scene text, every particle field of the
//! field list, contact histories keyed by particle id, the RNG words, the clock, the id
//! counter, the fines ledger, the ball and the strike cycle's phase, with the records and
//! diagnostics of a cycle in progress (so an interrupted strike can be finished exactly).
//! Writes are atomic: a temporary file in the same folder, strong close, fsync, rename,
//! fsync of the folder. A reader refuses foreign, truncated and newer-version files with an
//! [`InputError`] (exit 2).

use crate::error::InputError;
use crate::h5::{self, H5Field};
use crate::state::{Ball, Contacts, Stats};
use crate::state::{
    Doomed, FieldValue, FieldVisitor, FieldVisitorMut, Ledger, Particles, RunRng, State, OPTIONAL_FIELDS,
};
use crate::state::{StrikeEvent, MAX_SIEVES};
use anyhow::Context;
use glam::DVec3;
use std::path::Path;

/// The `format` attribute of a checkpoint.
pub const FORMAT: &str = "dembreak-checkpoint";
/// The checkpoint layout's version (schemas/checkpoint-v1.md).
pub const VERSION: u32 = 1;

use crate::state::HistoryEntry;

/// Everything a checkpoint holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The scene text the run was started from.
    pub scene_toml: String,
    /// The restartable state (the pair contacts' touching slots are stored, keyed by id).
    pub state: State,
    /// Size class of each particle (0 = top size), for viewing; derived, not read back.
    pub size_class: Vec<u8>,
}

impl Checkpoint {
    /// The touching contacts' histories keyed by particle id, as the file stores them.
    pub fn history(&self) -> Vec<HistoryEntry> {
        self.view().history()
    }

    /// The checkpoint borrowed, as [`write`] takes it.
    pub fn view(&self) -> View<'_> {
        View { scene_toml: &self.scene_toml, state: &self.state, size_class: &self.size_class }
    }
}

/// What [`write`] stores, borrowed from a running simulation: a snapshot copies neither the
/// state nor the scene text (at 81,600 spheres, 33 MB and 24 MB) before it builds the file.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The scene text the run was started from.
    pub scene_toml: &'a str,
    /// The restartable state.
    pub state: &'a State,
    /// Size class of each particle (0 = top size), for viewing.
    pub size_class: &'a [u8],
}

impl View<'_> {
    /// The touching contacts' histories keyed by particle id, as the file stores them.
    pub fn history(&self) -> Vec<HistoryEntry> {
        self.state.contacts.by_id(&self.state.particles.id)
    }
}

impl<'a> From<&'a Checkpoint> for View<'a> {
    fn from(ck: &'a Checkpoint) -> View<'a> {
        ck.view()
    }
}

struct Writer<'a>(&'a hdf5::Group, Option<hdf5::Error>);
impl FieldVisitor for Writer<'_> {
    fn visit<T: FieldValue + H5Field>(&mut self, name: &'static str, unit: &'static str, data: &[T]) {
        if self.1.is_some() {
            return;
        }
        let r = T::write(self.0, name, data).and_then(|_| h5::attr_str(&*self.0.dataset(name)?, "unit", unit));
        if let Err(e) = r {
            self.1 = Some(e);
        }
    }
}

/// Reads the particle fields; a field of [`OPTIONAL_FIELDS`] missing from the file is filled
/// with `n` zeros.
struct Reader<'a>(&'a hdf5::Group, Option<(String, String)>, usize);
impl FieldVisitorMut for Reader<'_> {
    fn visit<T: FieldValue + H5Field>(&mut self, name: &'static str, data: &mut Vec<T>) {
        if self.1.is_some() {
            return;
        }
        if OPTIONAL_FIELDS.contains(&name) && !self.0.link_exists(name) {
            *data = vec![T::default(); self.2];
            return;
        }
        match T::read(self.0, name) {
            Ok(v) => *data = v,
            Err(e) => self.1 = Some((format!("/particles/{name}"), e.to_string())),
        }
    }
}

/// Write a checkpoint atomically to `path`.
pub fn write<'a>(path: &Path, ck: impl Into<View<'a>>) -> anyhow::Result<()> {
    let ck = ck.into();
    let bytes = h5::image(|file| write_contents(file, &ck))
        .with_context(|| format!("cannot build checkpoint {} in memory", path.display()))?;
    crate::io::atomic::write_atomic(path, &bytes).with_context(|| format!("cannot write checkpoint {}", path.display()))
}

fn write_contents(file: &hdf5::File, ck: &View) -> anyhow::Result<()> {
    let s = &ck.state;
    h5::attr_str(file, "format", FORMAT)?;
    h5::attr(file, "version", VERSION)?;
    for (n, v) in state_f64(s) {
        h5::attr(file, n, v)?;
    }
    for (n, v) in state_u64(s) {
        h5::attr(file, n, v)?;
    }
    for (n, v) in state_flags(s) {
        h5::attr(file, n, v as u8)?;
    }
    h5::attr(file, "particle_count", s.particles.len() as u64)?;
    let scene = file.create_group("scene")?;
    h5::attr_str(&scene, "toml", ck.scene_toml)?;
    let pg = file.create_group("particles")?;
    let mut w = Writer(&pg, None);
    s.particles.visit(&mut w);
    if let Some(e) = w.1 {
        return Err(e.into());
    }
    let bg = file.create_group("breakage")?;
    bg.new_dataset::<f64>().create("fines_mass")?.write_scalar(&s.fines_mass)?;
    h5::write_vec3(&bg, "fines_momentum", &[s.fines_momentum])?;
    let rg = file.create_group("rng")?;
    rg.new_dataset::<u64>().shape(4).create("state")?.write_raw(&s.rng.words())?;
    write_contacts(file, ck)?;
    if let Some(b) = &s.ball {
        let bg = file.create_group("ball")?;
        h5::attr(&bg, "material", b.material)?;
        for (n, v) in ball_f64(b) {
            h5::attr(&bg, n, v)?;
        }
        for (n, v) in ball_flags(b) {
            h5::attr(&bg, n, v as u8)?;
        }
        h5::attr(&bg, "floor_touch", b.floor_touch)?;
        h5::attr(&bg, "hold_z", b.hold_z)?;
        for (n, v) in ball_vectors(b) {
            bg.new_attr::<f64>().shape(3).create(n)?.write_raw(&v.to_array())?;
        }
    }
    let run = file.create_group("run")?;
    let st = &s.stats;
    for (n, v) in stats_f64(st).into_iter().chain(stats_f64_late(st)) {
        h5::attr(&run, n, v)?;
    }
    for (n, v) in stats_u64(st).into_iter().chain(stats_u64_late(st)) {
        h5::attr(&run, n, v)?;
    }
    h5::attr(&run, "ball_left", st.ball_left as u8)?;
    let lg = file.create_group("ledger")?;
    h5::attr(&lg, "started", s.ledger.started as u8)?;
    for (name, value) in ledger_f64(&s.ledger) {
        h5::attr(&lg, name, value)?;
    }
    u64::write(&run, "bed", &s.bed)?;
    u64::write(&run, "losses_count", &s.losses.count)?;
    f64::write(&run, "losses_mass", &s.losses.mass)?;
    let dg = run.create_group("doomed")?;
    let dm = &s.doomed;
    u64::write(&dg, "id", &dm.iter().map(|d| d.id).collect::<Vec<_>>())?;
    f64::write(&dg, "w_m", &dm.iter().map(|d| d.w_m).collect::<Vec<_>>())?;
    u64::write(&dg, "event", &dm.iter().map(|d| d.event).collect::<Vec<_>>())?;
    f64::write(&dg, "delta", &dm.iter().map(|d| d.delta).collect::<Vec<_>>())?;
    let eg = run.create_group("strike_events")?;
    let ev = &ck.state.events;
    for (i, (n, _)) in event_u64(&StrikeEvent::default()).into_iter().enumerate() {
        u64::write(&eg, n, &ev.iter().map(|e| event_u64(e)[i].1).collect::<Vec<_>>())?;
    }
    for (i, (n, _)) in event_f64(&StrikeEvent::default()).into_iter().enumerate() {
        f64::write(&eg, n, &ev.iter().map(|e| event_f64(e)[i].1).collect::<Vec<_>>())?;
    }
    u8::write(&eg, "broke", &ev.iter().map(|e| e.broke as u8).collect::<Vec<_>>())?;
    u32::write(&eg, "fragments", &ev.iter().map(|e| e.fragments).collect::<Vec<_>>())?;
    let by_sieve: Vec<u32> = ev.iter().flat_map(|e| e.fragments_by_sieve).collect();
    let ds = eg.new_dataset::<u32>().shape((ev.len(), MAX_SIEVES)).create("fragments_by_sieve")?;
    if !by_sieve.is_empty() {
        ds.write_raw(&by_sieve)?;
    }
    let view = file.create_group("view")?;
    u8::write(&view, "size_class", ck.size_class)?;
    if let Some(b) = &s.ball {
        crate::io::xdmf::write_ball_view(file, b)?;
    }
    Ok(())
}

/// `/contacts`: the touching pairs' histories keyed by id (read back by [`read_contacts`]).
fn write_contacts(file: &hdf5::File, ck: &View) -> anyhow::Result<()> {
    let cg = file.create_group("contacts")?;
    let history = ck.history();
    let ids: Vec<u64> = history.iter().flat_map(|h| [h.id_i, h.id_j]).collect();
    let ds = cg.new_dataset::<u64>().shape((history.len(), 2)).create("ids")?;
    if !ids.is_empty() {
        ds.write_raw(&ids)?;
    }
    let xi: Vec<DVec3> = history.iter().map(|h| h.xi).collect();
    h5::write_vec3(&cg, "xi", &xi)?;
    let offset: Vec<f64> = history.iter().map(|h| h.offset).collect();
    let ds = cg.new_dataset::<f64>().shape(offset.len()).create("offset")?;
    if !offset.is_empty() {
        ds.write_raw(&offset)?;
    }
    Ok(())
}

/// A verified snapshot's integrity, in words (for `inspect`).
pub fn describe_integrity(i: h5::Integrity) -> String {
    match i {
        h5::Integrity::Verified(n) => format!("all {n} datasets match their CRC-32 checksums"),
        h5::Integrity::Unsigned => "no checksums (written before snapshots carried them)".into(),
    }
}

/// Whether a snapshot's datasets carry checksums, and whether they match, in words, without
/// reading the state.
pub fn integrity(path: &Path) -> String {
    hdf5::silence_errors(true);
    match h5::open(path).map_err(|e| h5::open_failure(path, &e)) {
        Err(e) => e,
        Ok(file) => match h5::verify(&file) {
            Ok(i) => describe_integrity(i),
            Err((ds, reason)) => format!("{ds}: {reason}"),
        },
    }
}

/// The scene text stored in a checkpoint (`/scene` attribute `toml`), without reading the rest.
pub fn read_scene_toml(path: &Path) -> Result<String, InputError> {
    hdf5::silence_errors(true);
    let file = h5::open(path).map_err(|e| InputError::new(path, "", h5::open_failure(path, &e)))?;
    file.group("scene")
        .and_then(|g| h5::read_attr_str(&g, "toml"))
        .map_err(|e| InputError::new(path, "/scene toml", e.to_string()))
}

/// Read and check a checkpoint. Any problem is an [`InputError`] naming the file and path.
pub fn read(path: &Path) -> Result<Checkpoint, InputError> {
    read_verified(path).map(|(ck, _)| ck)
}

/// [`read`], and what the checksums said.
pub fn read_verified(path: &Path) -> Result<(Checkpoint, h5::Integrity), InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    if !path.exists() {
        return Err(bad("", "no such file".into()));
    }
    hdf5::silence_errors(true);
    let file = h5::open(path).map_err(|e| bad("", h5::open_failure(path, &e)))?;
    let format = h5::read_attr_str(&file, "format")
        .map_err(|_| bad("/ format", "not a dembreak checkpoint (no format attribute)".into()))?;
    if format != FORMAT {
        return Err(bad("/ format", format!("not a dembreak checkpoint (format \"{format}\")")));
    }
    let version: u32 = h5::read_attr(&file, "version").map_err(|e| bad("/ version", e.to_string()))?;
    if version > VERSION {
        return Err(bad(
            "/ version",
            format!("written by a newer dembreak (format version {version}; this one reads up to {VERSION})"),
        ));
    }
    if version < 1 {
        return Err(bad("/ version", format!("unknown format version {version}")));
    }
    let integrity = h5::verify(&file).map_err(|(dataset, reason)| bad(&dataset, reason))?;
    let ra = |name: &str| -> Result<f64, InputError> {
        h5::read_attr(&file, name).map_err(|e| bad(&format!("/ {name}"), e.to_string()))
    };
    let ru = |name: &str| -> Result<u64, InputError> {
        h5::read_attr(&file, name).map_err(|e| bad(&format!("/ {name}"), e.to_string()))
    };
    let scene_toml = file
        .group("scene")
        .and_then(|g| h5::read_attr_str(&g, "toml"))
        .map_err(|e| bad("/scene toml", e.to_string()))?;
    let pg = file.group("particles").map_err(|e| bad("/particles", e.to_string()))?;
    let mut particles = Particles::default();
    let mut r = Reader(&pg, None, ru("particle_count").unwrap_or(0) as usize);
    particles.visit_mut(&mut r);
    if let Some((key, e)) = r.1 {
        return Err(bad(&key, e));
    }
    if !particles.is_consistent() {
        return Err(bad("/particles", "datasets have different lengths".into()));
    }
    if ru("particle_count")? != particles.len() as u64 {
        return Err(bad("/particles", "particle count disagrees with the root attribute particle_count".into()));
    }
    let fines_mass = file
        .dataset("breakage/fines_mass")
        .and_then(|d| d.read_scalar::<f64>())
        .map_err(|e| bad("/breakage/fines_mass", e.to_string()))?;
    let fines_momentum = file
        .group("breakage")
        .and_then(|g| h5::read_vec3(&g, "fines_momentum"))
        .map_err(|e| bad("/breakage/fines_momentum", e.to_string()))?;
    let words =
        file.dataset("rng/state").and_then(|d| d.read_raw::<u64>()).map_err(|e| bad("/rng/state", e.to_string()))?;
    let words: [u64; 4] = words.try_into().map_err(|_| bad("/rng/state", "expected 4 words".into()))?;
    let flag = |n: &str| -> Result<bool, InputError> {
        h5::read_attr::<u8>(&file, n).map(|v| v != 0).map_err(|e| bad(&format!("/ {n}"), e.to_string()))
    };
    let history = read_contacts(path, &file)?;
    let (stats, bed, losses, doomed) = read_run(path, &file)?;
    let events = read_events(path, &file)?;
    let ball = read_ball(path, &file)?;
    let ledger = read_ledger(path, &file)?;
    if doomed.iter().any(|d: &Doomed| d.event >= events.len() as u64) {
        return Err(bad("/run/doomed/event", "names a strike event the file does not hold".into()));
    }
    let mut state = State::new(particles, 0.0, 0);
    for (n, v) in state_f64_mut(&mut state) {
        *v = ra(n)?;
    }
    for (n, v) in state_u64_mut(&mut state) {
        *v = ru(n)?;
    }
    for (n, v) in state_flags_mut(&mut state) {
        *v = flag(n)?;
    }
    state.rng = RunRng::from_words(words);
    state.fines_mass = fines_mass;
    state.fines_momentum = fines_momentum.first().copied().unwrap_or_default();
    (state.ledger, state.doomed, state.ball, state.events, state.stats) = (ledger, doomed, ball, events, stats);
    state.bed = bed;
    state.losses = losses;
    state.contacts = Contacts::from_ids(&history, &state.particles.id)
        .map_err(|(a, b)| bad("/contacts/ids", format!("names particles {a} and {b}, not both in /particles")))?;
    if integrity == h5::Integrity::Unsigned {
        // Said once the file has read, so that a refusal stays one line.
        eprintln!(
            "dembreak: {}: note: written before snapshots carried checksums; read without an integrity check",
            path.display()
        );
    }
    Ok((Checkpoint { scene_toml, state, size_class: Vec::new() }, integrity))
}

/// `/contacts`: the touching pairs' histories, keyed by id.
fn read_contacts(path: &Path, file: &hdf5::File) -> Result<Vec<HistoryEntry>, InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    let cg = file.group("contacts").map_err(|e| bad("/contacts", e.to_string()))?;
    let ids_ds = cg.dataset("ids").map_err(|e| bad("/contacts/ids", e.to_string()))?;
    let ids: Vec<u64> = if ids_ds.size() == 0 {
        Vec::new()
    } else {
        ids_ds.read_raw().map_err(|e| bad("/contacts/ids", e.to_string()))?
    };
    let xi = h5::read_vec3(&cg, "xi").map_err(|e| bad("/contacts/xi", e.to_string()))?;
    let off_ds = cg.dataset("offset").map_err(|e| bad("/contacts/offset", e.to_string()))?;
    let offset: Vec<f64> = if off_ds.size() == 0 {
        Vec::new()
    } else {
        off_ds.read_raw().map_err(|e| bad("/contacts/offset", e.to_string()))?
    };
    if ids.len() != 2 * xi.len() || offset.len() != xi.len() {
        return Err(bad("/contacts", "ids, xi and offset disagree in length".into()));
    }
    if offset.iter().any(|o| !o.is_finite() || *o < 0.0) {
        return Err(bad("/contacts/offset", "offsets must be finite and non-negative".into()));
    }
    let history: Vec<HistoryEntry> = xi
        .iter()
        .zip(&offset)
        .enumerate()
        .map(|(k, (&xi, &offset))| HistoryEntry { id_i: ids[2 * k], id_j: ids[2 * k + 1], xi, offset })
        .collect();
    Ok(history)
}

/// `/run`: the cycle's stats, the bed's ids, the loss channels and the doomed spheres.
fn read_run(
    path: &Path,
    file: &hdf5::File,
) -> Result<(Stats, Vec<u64>, crate::state::Losses, Vec<Doomed>), InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    let run = file.group("run").map_err(|e| bad("/run", e.to_string()))?;
    let run_bad = |n: &str, e: hdf5::Error| bad(&format!("/run {n}"), e.to_string());
    let mut stats = Stats::default();
    for (n, v) in stats_f64_mut(&mut stats) {
        *v = h5::read_attr(&run, n).map_err(|e| run_bad(n, e))?;
    }
    for (n, v) in stats_u64_mut(&mut stats) {
        *v = h5::read_attr(&run, n).map_err(|e| run_bad(n, e))?;
    }
    for (n, v) in stats_f64_late_mut(&mut stats) {
        *v = h5::read_attr(&run, n).unwrap_or(0.0);
    }
    for (n, v) in stats_u64_late_mut(&mut stats) {
        *v = h5::read_attr(&run, n).unwrap_or(0);
    }
    stats.ball_left = h5::read_attr::<u8>(&run, "ball_left").map(|v| v != 0).unwrap_or(false);
    // Added to version 1 with the bed and the loss channels: older files lack them (empty).
    let optional_u64 = |n: &str| -> Result<Vec<u64>, InputError> {
        if !run.link_exists(n) {
            return Ok(Vec::new());
        }
        u64::read(&run, n).map_err(|e| bad(&format!("/run/{n}"), e.to_string()))
    };
    let bed = optional_u64("bed")?;
    let losses_count = optional_u64("losses_count")?;
    let losses_mass = if run.link_exists("losses_mass") {
        f64::read(&run, "losses_mass").map_err(|e| bad("/run/losses_mass", e.to_string()))?
    } else {
        Vec::new()
    };
    if losses_mass.len() != losses_count.len() || losses_count.len() % crate::state::CHANNELS.len() != 0 {
        return Err(bad("/run/losses_mass", "losses_count and losses_mass disagree in length".into()));
    }
    if bed.windows(2).any(|w| w[0] >= w[1]) {
        return Err(bad("/run/bed", "bed ids must be sorted and distinct".into()));
    }
    let doomed = if run.link_exists("doomed") {
        let dg = run.group("doomed").map_err(|e| bad("/run/doomed", e.to_string()))?;
        let u = |n: &str| u64::read(&dg, n).map_err(|e| bad(&format!("/run/doomed/{n}"), e.to_string()));
        let f = |n: &str| f64::read(&dg, n).map_err(|e| bad(&format!("/run/doomed/{n}"), e.to_string()));
        let (id, w_m, event, delta) = (u("id")?, f("w_m")?, u("event")?, f("delta")?);
        if [w_m.len(), event.len(), delta.len()].iter().any(|&l| l != id.len()) {
            return Err(bad("/run/doomed", "columns differ in length".into()));
        }
        (0..id.len()).map(|k| Doomed { id: id[k], w_m: w_m[k], event: event[k], delta: delta[k] }).collect()
    } else {
        Vec::new()
    };
    Ok((stats, bed, crate::state::Losses { count: losses_count, mass: losses_mass }, doomed))
}

/// `/run/strike_events`: the cycle's strike events.
fn read_events(path: &Path, file: &hdf5::File) -> Result<Vec<StrikeEvent>, InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    let run = file.group("run").map_err(|e| bad("/run", e.to_string()))?;
    let eg = run.group("strike_events").map_err(|e| bad("/run/strike_events", e.to_string()))?;
    let ev_bad = |n: &str, e: hdf5::Error| bad(&format!("/run/strike_events/{n}"), e.to_string());
    let u64_cols = event_u64(&StrikeEvent::default()).map(|(n, _)| u64::read(&eg, n).map_err(|e| ev_bad(n, e)));
    let f64_cols = event_f64(&StrikeEvent::default()).map(|(n, _)| f64::read(&eg, n).map_err(|e| ev_bad(n, e)));
    let u64_cols = u64_cols.into_iter().collect::<Result<Vec<_>, _>>()?;
    let f64_cols = f64_cols.into_iter().collect::<Result<Vec<_>, _>>()?;
    let broke = u8::read(&eg, "broke").map_err(|e| ev_bad("broke", e))?;
    let frags = u32::read(&eg, "fragments").map_err(|e| ev_bad("fragments", e))?;
    let n_ev = u64_cols[0].len();
    let lengths = u64_cols.iter().map(Vec::len).chain(f64_cols.iter().map(Vec::len));
    if lengths.chain([broke.len(), frags.len()]).any(|l| l != n_ev) {
        return Err(bad("/run/strike_events", "columns differ in length".into()));
    }
    // Added to version 1 later: older files lack it (no per-sieve counts).
    let by_sieve: Vec<u32> = match eg.dataset("fragments_by_sieve") {
        Ok(ds) if ds.size() > 0 => {
            ds.read_raw().map_err(|e| bad("/run/strike_events/fragments_by_sieve", e.to_string()))?
        }
        _ => vec![0; n_ev * MAX_SIEVES],
    };
    if by_sieve.len() != n_ev * MAX_SIEVES {
        return Err(bad("/run/strike_events/fragments_by_sieve", format!("expected [{n_ev}, {MAX_SIEVES}]")));
    }
    let events: Vec<StrikeEvent> = (0..n_ev)
        .map(|k| {
            let mut e = StrikeEvent {
                broke: broke[k] != 0,
                fragments: frags[k],
                fragments_by_sieve: by_sieve[k * MAX_SIEVES..(k + 1) * MAX_SIEVES].try_into().expect("MAX_SIEVES long"),
                ..Default::default()
            };
            for (col, (_, v)) in u64_cols.iter().zip(event_u64_mut(&mut e)) {
                *v = col[k];
            }
            for (col, (_, v)) in f64_cols.iter().zip(event_f64_mut(&mut e)) {
                *v = col[k];
            }
            e
        })
        .collect();
    Ok(events)
}

/// `/ball`, when the run has a ball.
fn read_ball(path: &Path, file: &hdf5::File) -> Result<Option<Ball>, InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    let ball = if file.link_exists("ball") {
        let bg = file.group("ball").map_err(|e| bad("/ball", e.to_string()))?;
        let f = |n: &str| -> Result<f64, InputError> {
            h5::read_attr(&bg, n).map_err(|e| bad(&format!("/ball {n}"), e.to_string()))
        };
        let u = |n: &str| -> Result<u8, InputError> {
            h5::read_attr(&bg, n).map_err(|e| bad(&format!("/ball {n}"), e.to_string()))
        };
        let v = |n: &str| -> Result<DVec3, InputError> {
            let a: Vec<f64> =
                bg.attr(n).and_then(|a| a.read_raw()).map_err(|e| bad(&format!("/ball {n}"), e.to_string()))?;
            (a.len() == 3)
                .then(|| DVec3::new(a[0], a[1], a[2]))
                .ok_or_else(|| bad(&format!("/ball {n}"), "expected 3 values".into()))
        };
        let mut b = Ball {
            material: h5::read_attr(&bg, "material").map_err(|e| bad("/ball material", e.to_string()))?,
            floor_touch: u("floor_touch")?,
            position: v("position")?,
            velocity: v("velocity")?,
            angular_velocity: v("angular_velocity")?,
            force: v("force")?,
            torque: v("torque")?,
            floor_xi: v("floor_xi")?,
            // Added to version 1 with the energy ledger: older files lack it (zero).
            open_work: if bg.attr("open_work").is_ok() { v("open_work")? } else { DVec3::ZERO },
            // Added to version 1 with the held ball: older files lack it (a free ball).
            hold_z: if bg.attr("hold_z").is_ok() { f("hold_z")? } else { 0.0 },
            ..Default::default()
        };
        for (n, x) in ball_f64_mut(&mut b) {
            *x = f(n)?;
        }
        for (n, x) in ball_flags_mut(&mut b) {
            *x = u(n)? != 0;
        }
        Some(b)
    } else {
        None
    };
    Ok(ball)
}

/// `/ledger`: the energy ledger (a file older than the ledger restarts without one).
fn read_ledger(path: &Path, file: &hdf5::File) -> Result<Ledger, InputError> {
    let bad = |key: &str, reason: String| InputError::new(path, key, reason);
    // The ledger was added to version 1 later: an older file restarts without one.
    let mut ledger = Ledger::default();
    if let Ok(lg) = file.group("ledger") {
        ledger.started = h5::read_attr::<u8>(&lg, "started").map_err(|e| bad("/ledger started", e.to_string()))? != 0;
        for (n, value) in ledger_fields(&mut ledger) {
            *value = h5::read_attr::<f64>(&lg, n).map_err(|e| bad(&format!("/ledger {n}"), e.to_string()))?;
        }
    }
    Ok(ledger)
}

/// Named scalar fields of a struct, as (attribute or dataset name, value) pairs: the one list
/// that writing and reading follow. `fields!(get, get_mut: S => T { a, b })` makes
/// `get(&S) -> [(&str, T); 2]` and `get_mut(&mut S) -> [(&str, &mut T); 2]`.
macro_rules! fields {
    ($get:ident, $get_mut:ident: $S:ty => $T:ty { $($f:ident),* $(,)? }) => {
        #[allow(dead_code)]
        fn $get(s: &$S) -> [(&'static str, $T); fields!(@count $($f)*)] {
            [$((stringify!($f), s.$f)),*]
        }
        #[allow(dead_code)]
        fn $get_mut(s: &mut $S) -> [(&'static str, &mut $T); fields!(@count $($f)*)] {
            [$((stringify!($f), &mut s.$f)),*]
        }
    };
    (@count) => { 0usize };
    (@count $h:ident $($t:ident)*) => { 1usize + fields!(@count $($t)*) };
}

// The root attributes of the state.
fields!(state_f64, state_f64_mut: State => f64 { time, cycle_start, feed_mass, dt });
fields!(state_u64, state_u64_mut: State => u64 { step, impact, next_id });
fields!(state_flags, state_flags_mut: State => bool { in_cycle, settled });
// `/run` attributes: the cycle's stats. The `_late` ones were added to version 1 with
// peak-compression breakage; older files lack them (read as zeros).
fields!(stats_f64, stats_f64_mut: Stats => f64 { max_overlap_ratio });
fields!(stats_f64_late, stats_f64_late_mut: Stats => f64 {
    ball_energy_in, ball_energy_out, ball_raised, crush_energy, bed_top, ball_speed_at_bed, ball_energy_at_bed,
    flier_mass_share,
});
fields!(stats_u64, stats_u64_mut: Stats => u64 { alpha_clamps, placement_skips, crushed_placements, contact_breakages });
fields!(stats_u64_late, stats_u64_late_mut: Stats => u64 {
    offset_placements, crushed, fines_placements, engulfed, lost, flier_strikes, ball_held,
});
// `/ball` attributes (and `ball_vectors`).
fields!(ball_f64, ball_f64_mut: Ball => f64 { radius, mass });
fields!(ball_flags, ball_flags_mut: Ball => bool { active, descending });
// `/run/strike_events` columns.
fields!(event_f64, event_f64_mut: StrikeEvent => f64 {
    time, diameter, normal_speed, specific_energy, energy, injected_energy, released_energy
});
fields!(event_u64, event_u64_mut: StrikeEvent => u64 { impact, particle_id });

fn ball_vectors(b: &crate::state::Ball) -> [(&'static str, DVec3); 7] {
    [
        ("position", b.position),
        ("velocity", b.velocity),
        ("angular_velocity", b.angular_velocity),
        ("force", b.force),
        ("torque", b.torque),
        ("floor_xi", b.floor_xi),
        ("open_work", b.open_work),
    ]
}

// `/ledger` attributes.
fields!(ledger_f64, ledger_fields: Ledger => f64 {
    e0, spring0, work_damping, work_tangential, work_rolling, fines, sink, crush, injected, ball_added,
    ball_removed, spring_released,
});
