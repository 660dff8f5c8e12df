//! Who touches whom: the multilevel cell [`grid`] and the margin-padded pair list, the
//! workspace that finds the pair contacts ([`Contacts`], part of the state) and indexes them.
//!
//! The pair list holds every pair (i, j), i < j, whose reference positions are closer than
//! `R_i + R_j + s_i + s_j`, sorted by (i, j), where s_i is sphere i's margin (half the skin when
//! uniform). A sphere's reference is where it was listed, or for a sphere in flight a point
//! ahead on its path ([`flight_reference`]). The list is renewed (partly or fully) only when
//! some sphere is farther than its own margin from its reference. The pairs' keys and contact
//! histories (tangential spring ξ, sibling offset and a touching flag) are the state's
//! [`Contacts`], slot by slot; a rebuild carries the history over by merging the old and new
//! sorted lists, O(P). When particle indices change (a reorder, or a breakage commit that
//! removes a few spheres and appends fragments), the list follows them
//! ([`PairList::follow`]): renamed whole, with only the new spheres' pairs searched at the next
//! rebuild; a list that is not valid for the present positions (after a restart) is dropped
//! to its touching slots and built anew. A per-particle index lists each sphere's pair
//! slots in ascending order: the force sums follow it, so they come out the same whatever
//! the number of threads.

pub mod grid;

use crate::contact::ContactOut;
use crate::domain::Domain;
use crate::error::SimError;
use crate::state::Contacts;
use crate::team::Disjoint;
use glam::DVec3;
use grid::Grid;

/// Particles per chunk when building the list.
const BUILD_CHUNK: usize = 64;

/// One flag per sphere that any worker may set ([`PairList`]'s `touched`).
#[derive(Debug, Default)]
pub(crate) struct Flags(pub(crate) Vec<std::sync::atomic::AtomicU8>);

impl Clone for Flags {
    fn clone(&self) -> Flags {
        use std::sync::atomic::{AtomicU8, Ordering::Relaxed};
        Flags(self.0.iter().map(|f| AtomicU8::new(f.load(Relaxed))).collect())
    }
}

/// The workspace of the pair contacts: grid, reference positions and margins, the
/// per-particle index over the slots of [`Contacts`] and the per-slot results.
#[derive(Debug, Default, Clone)]
pub struct PairList {
    /// Per-pair results of the last force evaluation.
    pub out: Vec<ContactOut>,
    /// Normal speed of contacts that opened in the last evaluation, 0 otherwise (only filled
    /// when the scene tests particle–particle openings for breakage).
    pub opened: Vec<f64>,
    /// Per sphere: does one of its slots touch after the last pair pass? Set by the pair pass
    /// (for both sides, from any worker: hence atomic), read and cleared by the particle pass,
    /// which then visits the slots of touching spheres only (workspace).
    pub(crate) touched: Flags,
    /// Deepest overlap ratio of each chunk of the last pair pass (workspace).
    pub(crate) chunk_deepest: Vec<f64>,
    /// The index of each sphere's slots, in two parts (see [`slots_of`](PairList::slots_of)):
    /// the slots where k is the pair's i are `i_start[k]..i_start[k+1]` (the list is sorted by
    /// (i, j), so they are one run), and those where it is j are
    /// `j_slots[j_start[k]..j_start[k+1]]`, ascending. All of k's j-side slots come before its
    /// i-side run (their i is smaller than k).
    pub(crate) i_start: Vec<u32>,
    /// Start of each sphere's run in `j_slots` (see `i_start`).
    j_start: Vec<u32>,
    /// The slots of each sphere as the pair's j (see `i_start`).
    j_slots: Vec<u32>,
    // Workspace.
    grid: Grid,
    chunk_pairs: Vec<Vec<(u32, u32)>>,
    bucket: Vec<u32>,
    new_i: Vec<u32>,
    new_j: Vec<u32>,
    new_xi: Vec<DVec3>,
    new_offset: Vec<f64>,
    new_touch: Vec<u8>,
    /// Margin of each sphere at the last build (m).
    margin: Vec<f64>,
    /// Reach r + s of each sphere (workspace).
    reach: Vec<f64>,
    /// Reference positions (for the skin criterion).
    ref_pos: Vec<DVec3>,
    /// New reference positions of a full build (workspace).
    new_ref: Vec<DVec3>,
    /// Fill pointers of the build's counting sort and of the index (workspace).
    fill: Vec<u32>,
    builds: u64,
    updates: u64,
    /// Movers of the last partial update (workspace).
    movers: Vec<u32>,
    mover_pairs: Vec<(u32, u32)>,
    /// Old pair slots that involve a mover (workspace of a partial update).
    affected: Vec<u32>,
    /// Spheres re-referenced by partial updates since the last full build: the grid still
    /// holds them at their old place, so they are found by a direct scan of this list.
    stale: Vec<bool>,
    stale_list: Vec<u32>,
    /// The stale spheres binned by reference (index into `stale_list`), once they are more
    /// than [`STALE_SCAN`]: a mover's search then costs cells, not the whole stale list (which
    /// grows with N: at 81,600 spheres the direct scan made a partial update as costly as a
    /// full build).
    stale_grid: Grid,
    stale_binned: bool,
    /// References and reaches of the stale spheres, in `stale_list` order (workspace).
    stale_pos: Vec<DVec3>,
    stale_reach: Vec<f64>,
    /// Carried through a renaming ([`PairList::carry`]): the spheres (new indices) that have
    /// no reference and no slot yet, for [`PairList::finish_carry`]; `None` when not carried.
    carried: Option<Vec<u32>>,
}

/// The pair list's reference positions and reaches, for searches around a point.
struct Refs<'a> {
    grid: &'a Grid,
    ref_pos: &'a [DVec3],
    reach: &'a [f64],
    stale: &'a [bool],
    stale_list: &'a [u32],
    /// The stale spheres binned, when they are many (see `PairList::stale_grid`).
    stale_grid: Option<&'a Grid>,
}

impl<'a> Refs<'a> {
    fn of(list: &'a PairList) -> Self {
        Refs {
            grid: &list.grid,
            ref_pos: &list.ref_pos,
            reach: &list.reach,
            stale: &list.stale,
            stale_list: &list.stale_list,
            stale_grid: list.stale_binned.then_some(&list.stale_grid),
        }
    }

    /// Call `f(j)` for every sphere j whose reference lies closer than `reach + R_j + s_j` to
    /// `p`, in no particular order: binned spheres from the grid of the last full build, and
    /// the spheres re-referenced since (stale in the grid) by a direct scan.
    #[inline]
    fn for_each_near(&self, p: DVec3, reach: f64, domain: &Domain, mut f: impl FnMut(usize)) {
        let mut test = |j: usize| {
            let cut = reach + self.reach[j];
            if domain.separation(p, self.ref_pos[j]).length_squared() < cut * cut {
                f(j)
            }
        };
        self.grid.for_each_within(p, reach, |j| {
            if !self.stale[j] {
                test(j)
            }
        });
        match self.stale_grid {
            Some(g) => g.for_each_within(p, reach, |s| test(self.stale_list[s] as usize)),
            None => {
                for &j in self.stale_list {
                    test(j as usize);
                }
            }
        }
    }
}

/// The first slot in `lo..hi` whose key `(i[s], j[s])` is not below `key` (the keys are sorted).
fn lower_bound(i: &[u32], j: &[u32], mut lo: usize, mut hi: usize, key: (u32, u32)) -> usize {
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if (i[mid], j[mid]) < key {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Partial updates go on while at most `max(PARTIAL_MIN, N / PARTIAL_DIV)` spheres have been
/// re-referenced since the last full build; then the whole list is rebuilt. A partial update
/// costs O(movers × (cells + stale) + P), a rebuild O(N × cells + P).
const PARTIAL_MIN: usize = 64;
const PARTIAL_DIV: usize = 16;

/// Up to this many stale spheres a mover's search scans them directly; above, they are binned.
const STALE_SCAN: usize = 128;

impl PairList {
    /// Number of spheres the list was built for (0 when it must be built anew).
    pub fn listed(&self) -> usize {
        self.ref_pos.len()
    }

    /// Number of full builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Number of partial updates so far (see [`update_found`](PairList::update_found)).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Does one of sphere k's listed pairs touch? (The list's index must be current.)
    #[inline]
    pub fn touches(&self, c: &Contacts, k: usize) -> bool {
        let (j_side, i_side) = self.slots_of(k);
        j_side.iter().any(|&s| c.touch[s as usize] != 0) || c.touch[i_side].iter().any(|&t| t != 0)
    }

    /// Sphere k's pair slots in ascending order, each with whether k is the pair's i (else its
    /// j). (The list's index must be current.)
    #[inline]
    pub fn each_slot_of(&self, k: usize) -> impl Iterator<Item = (usize, bool)> + '_ {
        let (j_side, i_side) = self.slots_of(k);
        j_side.iter().map(|&s| (s as usize, false)).chain(i_side.map(|s| (s, true)))
    }

    /// Sphere k's slots as the pair's j (ascending) and as its i (a run), in that order, which
    /// is ascending slot order. (The list's index must be current.)
    #[inline(always)]
    pub fn slots_of(&self, k: usize) -> (&[u32], std::ops::Range<usize>) {
        (
            &self.j_slots[self.j_start[k] as usize..self.j_start[k + 1] as usize],
            self.i_start[k] as usize..self.i_start[k + 1] as usize,
        )
    }

    /// Is the index current for n spheres?
    pub(crate) fn indexed(&self, n: usize) -> bool {
        self.i_start.len() == n + 1
    }

    /// Is sphere k, now at `p`, a mover for the next [`update_found`](PairList::update_found)?
    /// (False for every sphere when the list is to be built anew anyway.)
    #[inline]
    pub fn moved(&self, k: usize, p: DVec3, n: usize, domain: &Domain) -> bool {
        self.ref_pos.len() == n && self.beyond_margin(k, p, domain)
    }

    /// The movers' buffer, empty, for the caller to fill (see
    /// [`update_found`](PairList::update_found)).
    pub fn take_movers(&mut self) -> Vec<u32> {
        let mut m = std::mem::take(&mut self.movers);
        m.clear();
        m
    }

    /// Is sphere k, now at `p`, farther than its margin from its reference position?
    #[inline]
    fn beyond_margin(&self, k: usize, p: DVec3, domain: &Domain) -> bool {
        domain.separation(self.ref_pos[k], p).length_squared() > self.margin[k] * self.margin[k]
    }

    /// Bin the spheres into the grid as a build with these margins would, without finding the
    /// pairs: enough for [`grid`](PairList::grid)'s canonical order. The list itself is left as
    /// it was; rename the contacts ([`Contacts::remap`]) and build next.
    pub fn bin(&mut self, pos: &[DVec3], radius: &[f64], margin: Vec<f64>, domain: &Domain) -> Result<(), SimError> {
        // The list's own margins stay (a carried list keeps them); the reaches and the grid
        // are rebuilt by whatever build follows.
        self.reach.clear();
        self.reach.extend(radius.iter().zip(&margin).map(|(r, s)| r + s));
        self.grid.build(pos, &self.reach, domain, 0.0)
    }

    /// Build the list anew with a margin per sphere (m), keeping the history of pairs present in
    /// both lists (the contacts' indices must refer to the current particle order): pairs closer than
    /// `R_i + R_j + s_i + s_j` are listed, and the list stays valid while every sphere stays
    /// within its own margin of its position here. `pos` are the spheres' reference positions:
    /// where they are, or any points they stay within their margins of (see
    /// [`flight_reference`]). Takes the margins' buffer to reuse it.
    pub fn build_with_margins(
        &mut self,
        c: &mut Contacts,
        pos: &[DVec3],
        radius: &[f64],
        margin: Vec<f64>,
        domain: &Domain,
    ) -> Result<(), SimError> {
        let n = pos.len();
        self.margin = margin;
        self.reach.clear();
        self.reach.extend(radius.iter().zip(&self.margin).map(|(r, s)| r + s));
        self.grid.build(pos, &self.reach, domain, 0.0)?;
        // Candidate pairs, per chunk of particles, in parallel.
        let chunks = n.div_ceil(BUILD_CHUNK).max(1);
        self.chunk_pairs.resize_with(chunks, Vec::new);
        let grid = &self.grid;
        let bufs = Disjoint::new(&mut self.chunk_pairs);
        crate::team::for_chunks_simd(chunks, |c| {
            // SAFETY: chunk c owns its buffer.
            let buf = unsafe { bufs.at(c) };
            buf.clear();
            for i in c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n) {
                grid.neighbours_into(i, domain, buf);
            }
        });
        // Counting sort by i, then sort each bucket by j: sorted (i, j) in O(P).
        self.bucket.clear();
        self.bucket.resize(n + 1, 0);
        for buf in &self.chunk_pairs {
            for &(a, _) in buf {
                self.bucket[a as usize + 1] += 1;
            }
        }
        for k in 0..n {
            self.bucket[k + 1] += self.bucket[k];
        }
        let total = self.bucket[n] as usize;
        self.new_i.clear();
        self.new_i.resize(total, 0);
        self.new_j.clear();
        self.new_j.resize(total, 0);
        {
            let mut fill = std::mem::take(&mut self.fill);
            fill.clear();
            fill.extend_from_slice(&self.bucket[..n]);
            for buf in &self.chunk_pairs {
                for &(a, b) in buf {
                    let s = fill[a as usize] as usize;
                    self.new_i[s] = a;
                    self.new_j[s] = b;
                    fill[a as usize] += 1;
                }
            }
            self.fill = fill;
        }
        // Each particle's partners in order, in parallel over chunks of particles (their
        // buckets are contiguous).
        {
            let mut rest: &mut [u32] = &mut self.new_j;
            let mut parts = Vec::with_capacity(chunks);
            for c in 0..chunks {
                let (a, b) =
                    (self.bucket[c * BUILD_CHUNK] as usize, self.bucket[((c + 1) * BUILD_CHUNK).min(n)] as usize);
                let (part, tail) = rest.split_at_mut(b - a);
                parts.push((c * BUILD_CHUNK, part));
                rest = tail;
            }
            let bucket = &self.bucket;
            let parts = Disjoint::new(&mut parts);
            crate::team::for_chunks(chunks, |c| {
                // SAFETY: chunk c owns its part (a slice of its own particles' buckets).
                let (k0, part) = unsafe { parts.at(c) };
                let base = bucket[*k0] as usize;
                for k in *k0..(*k0 + BUILD_CHUNK).min(n) {
                    part[bucket[k] as usize - base..bucket[k + 1] as usize - base].sort_unstable();
                }
            });
        }
        // Merge history from the old list (both sorted by (i, j)).
        self.new_xi.clear();
        self.new_xi.resize(total, DVec3::ZERO);
        self.new_offset.clear();
        self.new_offset.resize(total, 0.0);
        self.new_touch.clear();
        self.new_touch.resize(total, 0);
        let mut o = 0usize;
        for s in 0..total {
            let key = (self.new_i[s], self.new_j[s]);
            while o < c.i.len() && (c.i[o], c.j[o]) < key {
                self.check_dropped(c, o, pos, pos, domain)?;
                o += 1;
            }
            if o < c.i.len() && (c.i[o], c.j[o]) == key {
                self.new_xi[s] = c.xi[o];
                self.new_offset[s] = c.offset[o];
                self.new_touch[s] = c.touch[o];
                o += 1;
            }
        }
        for o in o..c.i.len() {
            self.check_dropped(c, o, pos, pos, domain)?;
        }
        self.install_new(c, n);
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.fresh_grid(n);
        self.builds += 1;
        Ok(())
    }

    /// Every sphere is in the grid at its reference: none is stale.
    fn fresh_grid(&mut self, n: usize) {
        self.stale.clear();
        self.stale.resize(n, false);
        self.stale_list.clear();
        self.stale_binned = false;
    }

    /// An old pair absent from the new list must have moved out of range (a contact that ended
    /// within the step); a touching pair still within the cut-off of the reference positions
    /// `ref_a`, `ref_b` (the current ones after a full build) would be a search bug.
    fn check_dropped(
        &self,
        c: &Contacts,
        o: usize,
        ref_a: &[DVec3],
        ref_b: &[DVec3],
        domain: &Domain,
    ) -> Result<(), SimError> {
        if c.touch[o] == 0 {
            return Ok(());
        }
        let (a, b) = (c.i[o] as usize, c.j[o] as usize);
        let cut = self.reach[a] + self.reach[b];
        if domain.separation(ref_a[a], ref_b[b]).length_squared() < cut * cut {
            return Err(SimError(format!("neighbour search missed the touching pair ({a}, {b}) within its cut-off")));
        }
        Ok(())
    }

    /// Bring the list up to date for the current positions: nothing if no sphere has moved more
    /// than its margin (no movers); otherwise a *partial update* when few have, else a full
    /// build. `movers` holds, in ascending order, every k with
    /// [`moved`](PairList::moved)`(k, pos[k], n)` (as [`crate::integrate::kick_drift`] finds
    /// them while it drifts); the buffer is taken back. `refer(k, touching)` gives sphere k's reference position and margin for now
    /// (`touching`: one of its listed pairs touches); the reference is any point the sphere
    /// stays within its margin of for a while: its position, or a point ahead on its path. A
    /// partial update asks only for the movers'. One pass over the spheres when nothing has to
    /// change.
    ///
    /// Partial update. Each sphere k keeps a reference position `ref_k` (where it was last
    /// listed) and reach `R_k + s_k`; the list holds every pair with
    /// `|ref_i − ref_j| < reach_i + reach_j`, and stays valid while every sphere is within its
    /// margin of its reference. A mover is re-referenced with a fresh reference and
    /// margin, its old pairs are dropped and its pairs are found again (from the grid of the
    /// last full build, plus a direct scan of the spheres re-referenced since); every other pair
    /// is kept as it is. The result holds the
    /// same touching pairs, in the same order, as a full build would, and differs only in
    /// non-touching pairs (exact zeros in every sum), so results are bit-identical either way.
    pub fn update_found(
        &mut self,
        c: &mut Contacts,
        pos: &[DVec3],
        radius: &[f64],
        refer: impl Fn(usize, bool) -> (DVec3, f64) + Sync,
        domain: &Domain,
        movers: Vec<u32>,
    ) -> Result<(), SimError> {
        let n = pos.len();
        self.movers = movers;
        let full = |list: &mut PairList, c: &mut Contacts| {
            let mut margin = std::mem::take(&mut list.margin);
            let mut refs = std::mem::take(&mut list.new_ref);
            margin.clear();
            refs.clear();
            {
                let list = &*list;
                let known = list.indexed(n);
                refer_all(n, &refer, |k| !known || list.touches(c, k), &mut refs, &mut margin);
            }
            let r = list.build_with_margins(c, &refs, radius, margin, domain);
            list.new_ref = refs;
            r
        };
        if n != self.ref_pos.len() {
            return full(self, c);
        }
        if self.movers.is_empty() {
            return Ok(());
        }
        let fresh = self.movers.iter().filter(|&&k| !self.stale[k as usize]).count();
        if self.stale_list.len() + fresh > PARTIAL_MIN.max(n / PARTIAL_DIV) {
            return full(self, c);
        }
        for &k in &self.movers {
            let k = k as usize;
            let (at, margin) = refer(k, self.touches(c, k));
            self.margin[k] = margin;
            self.reach[k] = radius[k] + margin;
            self.ref_pos[k] = at;
            if !self.stale[k] {
                self.stale[k] = true;
                self.stale_list.push(k as u32);
            }
        }
        self.bin_stale(domain)?;
        // The movers' pairs: binned spheres from the grid around the mover's new reference,
        // re-referenced (stale) ones by a direct scan; in parallel over chunks of movers.
        const MOVER_CHUNK: usize = 4;
        let chunks = self.movers.len().div_ceil(MOVER_CHUNK);
        let mut chunk_pairs = std::mem::take(&mut self.chunk_pairs);
        chunk_pairs.resize_with(chunks.max(chunk_pairs.len()), Vec::new);
        let refs = Refs::of(self);
        let (bufs, movers) = (Disjoint::new(&mut chunk_pairs), &self.movers);
        crate::team::for_chunks_simd(chunks, |c| {
            // SAFETY: chunk c owns its buffer.
            let buf = unsafe { bufs.at(c) };
            buf.clear();
            for &i in &movers[c * MOVER_CHUNK..((c + 1) * MOVER_CHUNK).min(movers.len())] {
                let i = i as usize;
                refs.for_each_near(refs.ref_pos[i], refs.reach[i], domain, |j| {
                    if j != i {
                        buf.push((i.min(j) as u32, i.max(j) as u32));
                    }
                });
            }
        });
        self.mover_pairs.clear();
        for buf in &chunk_pairs[..chunks] {
            self.mover_pairs.extend_from_slice(buf);
        }
        self.chunk_pairs = chunk_pairs;
        self.mover_pairs.sort_unstable();
        self.mover_pairs.dedup();
        // Merge: old pairs without a mover (kept with their history) and the movers' new pairs
        // (history carried from their old entries), both sorted by (i, j). The old pairs that
        // involve a mover are the movers' index entries; the runs of old pairs between them are
        // copied whole, and each new pair goes where its key falls among them (a new pair never
        // equals an old pair without a mover: it has a mover in it).
        debug_assert!(self.indexed(n));
        let mut affected = std::mem::take(&mut self.affected);
        affected.clear();
        for &k in &self.movers {
            let (j_side, i_side) = self.slots_of(k as usize);
            affected.extend_from_slice(j_side);
            affected.extend(i_side.map(|s| s as u32));
        }
        self.affected = affected;
        self.affected.sort_unstable();
        self.affected.dedup();
        // The movers found exactly the pairs they had (a lone flier re-listed in the open, a
        // sphere whose neighbours stayed): the merge would give the list back slot for slot,
        // histories and all, so it stays as it is (about a third of the partial updates in the
        // study's dense beds, each sparing a copy of the list and its index).
        let c_ref = &*c;
        let same = self.affected.len() == self.mover_pairs.len()
            && self
                .affected
                .iter()
                .zip(&self.mover_pairs)
                .all(|(&a, &k)| (c_ref.i[a as usize], c_ref.j[a as usize]) == k);
        if same {
            self.updates += 1;
            return Ok(());
        }
        self.new_i.clear();
        self.new_j.clear();
        self.new_xi.clear();
        self.new_offset.clear();
        self.new_touch.clear();
        let old_len = c.i.len();
        let (mut o, mut m) = (0usize, 0usize);
        let affected = std::mem::take(&mut self.affected);
        for &a in affected.iter().chain(std::iter::once(&(old_len as u32))) {
            let a = a as usize;
            let key_a = (a < old_len).then(|| (c.i[a], c.j[a]));
            // New pairs before the affected pair, each after the old pairs below its key.
            while m < self.mover_pairs.len() && key_a.is_none_or(|k| self.mover_pairs[m] < k) {
                let key = self.mover_pairs[m];
                let at = lower_bound(&c.i, &c.j, o, a, key);
                self.copy_old(c, o, at);
                o = at;
                self.push_new(key.0, key.1, DVec3::ZERO, 0.0, 0);
                m += 1;
            }
            self.copy_old(c, o, a);
            let Some(key) = key_a else { break };
            // The affected pair: matched by a new pair (history carried) or dropped.
            if m < self.mover_pairs.len() && self.mover_pairs[m] == key {
                self.push_new(key.0, key.1, c.xi[a], c.offset[a], c.touch[a]);
                m += 1;
            } else {
                self.check_dropped(c, a, &self.ref_pos, &self.ref_pos, domain)?;
            }
            o = a + 1;
        }
        self.affected = affected;
        self.install_new(c, n);
        self.updates += 1;
        Ok(())
    }

    /// Bin the stale spheres by reference when they are more than [`STALE_SCAN`] (any order of
    /// the candidates they give is fine: the movers' pairs are sorted).
    fn bin_stale(&mut self, domain: &Domain) -> Result<(), SimError> {
        self.stale_binned = self.stale_list.len() > STALE_SCAN;
        if self.stale_binned {
            self.stale_pos.clear();
            self.stale_reach.clear();
            for &k in &self.stale_list {
                self.stale_pos.push(self.ref_pos[k as usize]);
                self.stale_reach.push(self.reach[k as usize]);
            }
            self.stale_grid.build(&self.stale_pos, &self.stale_reach, domain, 0.0)?;
        }
        Ok(())
    }

    /// Make the `new_*` arrays the list, with result slots and the index. The result slots
    /// keep whatever they held: a slot's result is read only while the pair touches, and the
    /// pair pass writes every touching slot's result before anything reads it (the particle
    /// pass and the commit test `touch` first).
    fn install_new(&mut self, c: &mut Contacts, n: usize) {
        std::mem::swap(&mut c.i, &mut self.new_i);
        std::mem::swap(&mut c.j, &mut self.new_j);
        std::mem::swap(&mut c.xi, &mut self.new_xi);
        std::mem::swap(&mut c.offset, &mut self.new_offset);
        std::mem::swap(&mut c.touch, &mut self.new_touch);
        self.out.resize(c.len(), ContactOut::default());
        self.build_index(c, n);
    }

    /// Append old slots `from..to` (with their history) to the `new_*` arrays.
    fn copy_old(&mut self, c: &Contacts, from: usize, to: usize) {
        self.new_i.extend_from_slice(&c.i[from..to]);
        self.new_j.extend_from_slice(&c.j[from..to]);
        self.new_xi.extend_from_slice(&c.xi[from..to]);
        self.new_offset.extend_from_slice(&c.offset[from..to]);
        self.new_touch.extend_from_slice(&c.touch[from..to]);
    }

    #[inline]
    fn push_new(&mut self, a: u32, b: u32, xi: DVec3, offset: f64, touch: u8) {
        self.new_i.push(a);
        self.new_j.push(b);
        self.new_xi.push(xi);
        self.new_offset.push(offset);
        self.new_touch.push(touch);
    }

    /// The index of each sphere's slots (see `i_start`): one counting pass over the slots for
    /// both sides, then the j sides scattered in slot order.
    fn build_index(&mut self, c: &Contacts, n: usize) {
        self.i_start.clear();
        self.i_start.resize(n + 1, 0);
        self.j_start.clear();
        self.j_start.resize(n + 1, 0);
        for s in 0..c.len() {
            self.i_start[c.i[s] as usize + 1] += 1;
            self.j_start[c.j[s] as usize + 1] += 1;
        }
        for k in 0..n {
            self.i_start[k + 1] += self.i_start[k];
            self.j_start[k + 1] += self.j_start[k];
        }
        self.j_slots.clear();
        self.j_slots.resize(c.len(), 0);
        let mut fill = std::mem::take(&mut self.fill);
        fill.clear();
        fill.extend_from_slice(&self.j_start[..n]);
        for (s, &b) in c.j.iter().enumerate() {
            self.j_slots[fill[b as usize] as usize] = s as u32;
            fill[b as usize] += 1;
        }
        self.fill = fill;
    }

    /// Follow a renaming of the spheres (`new_index[old]`, `u32::MAX` for a removed one; `n`
    /// spheres after it, appended ones included): carried ([`PairList::carry`]) when the list
    /// is valid for the spheres it names (built or updated for the present positions, or
    /// carried already), else the contacts keep their touching slots
    /// ([`Contacts::remap`]) and the next rebuild is a full build. Either way the next
    /// [`PairList::finish_carry`] or full build gives the same touching pairs.
    pub fn follow(&mut self, c: &mut Contacts, new_index: &[u32], n: usize) {
        let old = new_index.len();
        if self.ref_pos.len() == old && (self.carried.is_some() || self.indexed(old)) {
            self.carry(c, new_index, n);
        } else {
            c.remap(new_index);
            self.invalidate();
        }
    }

    /// Is the list carried ([`PairList::carry`]) and waiting for [`PairList::finish_carry`]?
    pub fn is_carried(&self) -> bool {
        self.carried.is_some()
    }

    /// Carry the list through a renaming of the spheres instead of building it anew (a
    /// breakage commit removes a few spheres and appends fragments; a reorder permutes them):
    /// `new_index[old]` is a kept sphere's new index (`u32::MAX` for a removed one), and the
    /// `n` spheres after it include any appended ones, which `new_index` does not name. Every
    /// slot of two kept spheres is kept, renamed and re-sorted ([`Contacts::rename`]); each kept
    /// sphere keeps its reference and margin, so the list stays a superset of every pair that
    /// can touch while the kept spheres stay within their margins. The appended spheres have no
    /// slot until [`PairList::finish_carry`].
    fn carry(&mut self, c: &mut Contacts, new_index: &[u32], n: usize) {
        c.rename(new_index);
        let mut fresh: Vec<u32> = self.carried.take().unwrap_or_default();
        for f in &mut fresh {
            *f = new_index[*f as usize];
        }
        let mut is_named = vec![false; n];
        let (mut ref_pos, mut margin) = (vec![DVec3::ZERO; n], vec![0.0; n]);
        for (old, &new) in new_index.iter().enumerate() {
            if new != u32::MAX {
                is_named[new as usize] = true;
                ref_pos[new as usize] = self.ref_pos[old];
                margin[new as usize] = self.margin[old];
            }
        }
        fresh.retain(|&f| f != u32::MAX);
        fresh.extend((0..n as u32).filter(|&k| !is_named[k as usize]));
        fresh.sort_unstable();
        self.ref_pos = ref_pos;
        self.margin = margin;
        // The index, the grid and the stale spheres belong to the old indices.
        self.i_start.clear();
        self.j_start.clear();
        self.j_slots.clear();
        self.stale_binned = false;
        self.carried = Some(fresh);
    }

    /// End a carry ([`PairList::carry`]): the spheres without a reference get one where they
    /// are (`pos`) with margin `margin_of(k)`, every sphere is binned at its reference, the
    /// pairs of the new spheres are searched (against every sphere's reference, with the full
    /// build's cut-off `R_i + R_j + s_i + s_j`) and merged in, and the index is built. The
    /// result holds every pair a full build would find among the new spheres, and the kept
    /// pairs with their history: the same touching pairs in the same order, so the same bits.
    pub fn finish_carry(
        &mut self,
        c: &mut Contacts,
        pos: &[DVec3],
        radius: &[f64],
        margin_of: impl Fn(usize) -> f64,
        domain: &Domain,
    ) -> Result<(), SimError> {
        let n = pos.len();
        let fresh = self.carried.take().unwrap_or_default();
        let mut is_fresh = vec![false; n];
        for &f in &fresh {
            let f = f as usize;
            is_fresh[f] = true;
            self.ref_pos[f] = pos[f];
            self.margin[f] = margin_of(f);
        }
        self.reach.clear();
        self.reach.extend(radius.iter().zip(&self.margin).map(|(r, s)| r + s));
        self.grid.build(&self.ref_pos, &self.reach, domain, 0.0)?;
        let mut found: Vec<(u32, u32)> = Vec::new();
        for &f in &fresh {
            let f = f as usize;
            let (pf, rf) = (self.ref_pos[f], self.reach[f]);
            let (ref_pos, reach) = (&self.ref_pos, &self.reach);
            self.grid.for_each_within(pf, rf, |j| {
                // A pair of two new spheres is found from its smaller index only.
                if j == f || (is_fresh[j] && j < f) {
                    return;
                }
                let cut = rf + reach[j];
                if domain.separation(pf, ref_pos[j]).length_squared() < cut * cut {
                    found.push((f.min(j) as u32, f.max(j) as u32));
                }
            });
        }
        found.sort_unstable();
        found.dedup();
        // Merge the new pairs (no history) into the kept ones, both sorted by (i, j).
        let total = c.len() + found.len();
        for v in [&mut self.new_i, &mut self.new_j] {
            v.clear();
            v.reserve(total);
        }
        self.new_xi.clear();
        self.new_offset.clear();
        self.new_touch.clear();
        let (mut o, mut m) = (0usize, 0usize);
        while o < c.len() || m < found.len() {
            let take_old = m == found.len() || (o < c.len() && (c.i[o], c.j[o]) < found[m]);
            if take_old {
                self.push_new(c.i[o], c.j[o], c.xi[o], c.offset[o], c.touch[o]);
                o += 1;
            } else {
                self.push_new(found[m].0, found[m].1, DVec3::ZERO, 0.0, 0);
                m += 1;
            }
        }
        self.install_new(c, n);
        self.fresh_grid(n);
        // A changed list for those who watch the counts (the ball's search).
        self.updates += 1;
        Ok(())
    }

    /// Drop every buffer (the results, the index, the grids, the merge's workspace), keeping
    /// only the build and update counts: the next update is a full build.
    pub fn release(&mut self) {
        let (builds, updates) = (self.builds, self.updates);
        *self = PairList { builds, updates, ..PairList::default() };
    }

    /// Forget the last build (the contacts' indices changed: a reorder, a commit, a restart):
    /// the next update builds the list anew.
    fn invalidate(&mut self) {
        self.carried = None;
        self.ref_pos.clear();
        self.stale_binned = false;
        // The index belongs to the old slots: gone until the next build.
        self.i_start.clear();
        self.j_start.clear();
        self.j_slots.clear();
    }

    /// Every sphere that may overlap a sphere of radius `radius` centred at `p` while the list
    /// stays valid and the body stays within `skin` of `p`, sorted by index, into `out`: the
    /// spheres whose reference lies closer than `radius + skin + R_j + s_j`. Each sphere is
    /// within its margin s_j of its reference, so the result holds every sphere touching the
    /// body. Cost: the grid cells around `p`, not N. The list must be up to date
    /// ([`update_found`](PairList::update_found) or a build since the last change of particles).
    pub fn near(&self, p: DVec3, radius: f64, skin: f64, domain: &Domain, out: &mut Vec<u32>) {
        out.clear();
        let refs = Refs::of(self);
        refs.for_each_near(p, radius + skin, domain, |j| out.push(j as u32));
        out.sort_unstable();
        out.dedup();
    }

    /// Grid of the last build (for reordering along cells).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
}

/// Every sphere's reference and margin, `refer(k, touching(k))` for k in 0..n, into `refs` and
/// `margin` (in parallel over chunks of spheres).
fn refer_all(
    n: usize,
    refer: &(impl Fn(usize, bool) -> (DVec3, f64) + Sync),
    touching: impl Fn(usize) -> bool + Sync,
    refs: &mut Vec<DVec3>,
    margin: &mut Vec<f64>,
) {
    const REFER_CHUNK: usize = 4096;
    refs.resize(n, DVec3::ZERO);
    margin.resize(n, 0.0);
    let (rs, ms) = (Disjoint::new(refs), Disjoint::new(margin));
    crate::team::for_chunks_simd(n.div_ceil(REFER_CHUNK), |ch| {
        for k in ch * REFER_CHUNK..((ch + 1) * REFER_CHUNK).min(n) {
            // SAFETY: chunk ch owns indices ch·REFER_CHUNK.. of both.
            unsafe { (*rs.at(k), *ms.at(k)) = refer(k, touching(k)) };
        }
    });
}

/// Where to list a body in ballistic flight (position `x`, velocity `v`, acceleration `g`), and
/// with what margin, so that the listing holds for time `2τ`: the point of its path `τ` ahead,
/// `c = x + τ v + ½ τ² g`, and the margin `|v| τ + 3/2 |g| τ²`. The path is
/// `x + t v + ½ t² g`, and `path(t) − c = (t − τ) v + ½ (t² − τ²) g` with `|t − τ| ≤ τ` and
/// `|t² − τ²| ≤ 3τ²` on [0, 2τ]. Centred on its path, a margin lasts twice as long as one
/// centred on where the body is. The margin is a hair wider than the bound, so that rounding
/// never puts the body outside it; `c` is not wrapped into a periodic box.
#[inline]
pub fn flight_reference(x: DVec3, v: DVec3, g: DVec3, tau: f64) -> (DVec3, f64) {
    let reach = (v.length() * tau + 1.5 * g.length() * tau * tau) * (1.0 + 1e-9);
    (x + tau * v + (0.5 * tau * tau) * g, reach)
}
