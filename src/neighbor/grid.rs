//! Multilevel hashed cell grid for polydisperse spheres (after Ogarko & Luding 2012,
//! *Comput. Phys. Commun.* 183, 931).
//!
//! Level `l` has cells of width at least `h_l = 2^l h_0`, `h_0 = 2 r_min + skin`, and holds the
//! spheres with `2 r + skin ≤ h_l`. A sphere searches its own level and every coarser one,
//! each over the 27 cells around its own position at that level: any partner at a coarser
//! level is within `r_i + r_j + skin ≤ h_L` of it. A pair is thus found from the smaller
//! sphere's side only, and same-level pairs from the lower index. Cost: O(N × levels × 27)
//! cell probes whatever the size ratio, instead of the O(N (R_max/r_min)³) of one grid
//! sized for the largest sphere.
//!
//! Cells are kept in an open-addressing hash table keyed by (level, cell coordinates modulo
//! 2^19), so a box that is unbounded, or a fragment thrown kilometres up, costs no memory for
//! empty cells and never leaves the searchable region.
//! Along a periodic axis a level has `n = ⌊L/h⌋` cells of width `L/n` (`n ≥ 1`); the 27-cell
//! stencil is de-duplicated when n < 3.

use crate::domain::Domain;
use crate::error::SimError;
use glam::DVec3;

const COORD_BITS: u32 = 19;
const COORD_OFFSET: i64 = 1 << (COORD_BITS - 1);
const COORD_MASK: u64 = (1 << COORD_BITS) - 1;
const EMPTY: u64 = u64::MAX;
/// Largest |cell coordinate| accepted (a sphere beyond it has escaped: 2^50 cells of even the
/// finest level are 10^12 m and more). Coordinates wrap modulo 2^COORD_BITS in the cell key, so
/// spheres far apart may share a key; they only cost a few extra candidate tests, which the
/// distance test rejects.
const MAX_CELL: f64 = (1u64 << 50) as f64;
/// Levels with at most this many spheres are scanned directly instead of by cells.
const DIRECT_SCAN: usize = 48;

#[derive(Debug, Clone, Copy, Default)]
struct Level {
    /// Nominal cell size h_l (m): the level holds spheres of search radius ≤ h_l / 2.
    h: f64,
    /// Cell width along x, y, z (m).
    w: [f64; 3],
    /// Cells along periodic x and y (0 = unbounded axis).
    n: [i64; 2],
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    key: u64,
    start: u32,
    len: u32,
}

/// Stencil cells remembered per level by [`Grid::for_each_candidate`] (one per task).
#[derive(Debug, Clone, Default)]
pub struct StencilCache {
    entries: Vec<CacheEntry>,
}

#[derive(Debug, Clone, Copy)]
struct CacheEntry {
    centre: u64,
    half: bool,
    n: usize,
    cells: [(u32, u32); 27],
}

impl Default for CacheEntry {
    fn default() -> Self {
        CacheEntry { centre: EMPTY, half: false, n: 0, cells: [(0, 0); 27] }
    }
}

/// The grid: levels, per-particle cell keys, particles sorted by key, and the cell table.
#[derive(Debug, Default, Clone)]
pub struct Grid {
    levels: Vec<Level>,
    /// Level of each particle.
    pub(crate) level_of: Vec<u8>,
    /// Cell key of each particle.
    key_of: Vec<u64>,
    /// Number of particles at each level (empty levels are not searched).
    level_count: Vec<u32>,
    /// Start of each level's particles in `sorted` (keys are level-major).
    level_start: Vec<u32>,
    /// (cell key, particle index), sorted: particles of one cell are contiguous.
    sorted: Vec<(u64, u32)>,
    table: Vec<Slot>,
    mask: usize,
}

#[inline]
fn pack(level: usize, c: [i64; 3]) -> u64 {
    let f = |v: i64| ((v + COORD_OFFSET) as u64) & COORD_MASK;
    ((level as u64) << (3 * COORD_BITS)) | (f(c[2]) << (2 * COORD_BITS)) | (f(c[1]) << COORD_BITS) | f(c[0])
}

/// A full 64-bit mix (the splitmix64 / MurmurHash3 finaliser): cell keys are highly
/// structured (neighbouring cells differ in a few low bits of each coordinate field), and a
/// plain multiplicative hash clusters them into long linear-probe chains.
#[inline]
fn hash(key: u64, mask: usize) -> usize {
    let mut h = key;
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^= h >> 33;
    h as usize & mask
}

impl Grid {
    /// Bin the particles. `radius` is each sphere's search radius (the pair list passes its
    /// reach R + s, with `skin` 0); pairs are candidates within `r_i + r_j + skin`.
    pub fn build(&mut self, pos: &[DVec3], radius: &[f64], domain: &Domain, skin: f64) -> Result<(), SimError> {
        let n = pos.len();
        self.level_of.clear();
        self.key_of.clear();
        self.sorted.clear();
        self.levels.clear();
        if n == 0 {
            self.mask = 0;
            self.table.clear();
            return Ok(());
        }
        let r_min = radius.iter().copied().fold(f64::INFINITY, f64::min);
        let h0 = 2.0 * r_min + skin;
        let mut max_level = 0usize;
        for &r in radius {
            let mut l = 0usize;
            while h0 * (1u64 << l) as f64 * (1.0 - 1e-12) < 2.0 * r + skin {
                l += 1;
            }
            max_level = max_level.max(l);
            self.level_of.push(l as u8);
        }
        if max_level > 15 {
            return Err(SimError("neighbour grid: the size ratio exceeds 2^15".into()));
        }
        self.level_count.clear();
        self.level_count.resize(max_level + 1, 0);
        for &l in &self.level_of {
            self.level_count[l as usize] += 1;
        }
        for l in 0..=max_level {
            let h = h0 * (1u64 << l) as f64;
            let mut level = Level { h, w: [h; 3], n: [0, 0] };
            if let Some(size) = domain.size {
                for (a, &length) in size.iter().enumerate() {
                    let cells = ((length / h).floor() as i64).max(1);
                    level.n[a] = cells;
                    level.w[a] = length / cells as f64;
                }
            }
            self.levels.push(level);
        }
        for (k, p) in pos.iter().enumerate() {
            let l = self.level_of[k] as usize;
            let c = self.coords(l, *p).ok_or_else(|| {
                SimError(format!(
                    "particle at index {k} has position {p} outside the searchable region (NaN or escaped)"
                ))
            })?;
            self.key_of.push(pack(l, c));
            self.sorted.push((pack(l, c), k as u32));
        }
        self.sorted.sort_unstable();
        self.level_start.clear();
        let mut acc = 0u32;
        for &c in &self.level_count {
            self.level_start.push(acc);
            acc += c;
        }
        // Cell table.
        let cells = 1 + self.sorted.windows(2).filter(|w| w[0].0 != w[1].0).count();
        let cap = (2 * cells).next_power_of_two().max(16);
        self.table.clear();
        self.table.resize(cap, Slot { key: EMPTY, start: 0, len: 0 });
        self.mask = cap - 1;
        let mut s = 0usize;
        while s < n {
            let key = self.sorted[s].0;
            let mut e = s + 1;
            while e < n && self.sorted[e].0 == key {
                e += 1;
            }
            let mut h = hash(key, self.mask);
            while self.table[h].key != EMPTY {
                h = (h + 1) & self.mask;
            }
            self.table[h] = Slot { key, start: s as u32, len: (e - s) as u32 };
            s = e;
        }
        Ok(())
    }

    /// Integer cell coordinates of a point at a level; `None` for NaN or out of range.
    #[inline]
    fn coords(&self, l: usize, p: DVec3) -> Option<[i64; 3]> {
        let lv = &self.levels[l];
        let mut c = [0i64; 3];
        for a in 0..3 {
            let x = [p.x, p.y, p.z][a] / lv.w[a];
            if !x.is_finite() || x.abs() >= MAX_CELL {
                return None;
            }
            c[a] = x.floor() as i64;
            if a < 2 && lv.n[a] > 0 {
                c[a] = c[a].clamp(0, lv.n[a] - 1);
            }
        }
        Some(c)
    }

    #[inline]
    fn cell(&self, key: u64) -> &[(u64, u32)] {
        let mut h = hash(key, self.mask);
        loop {
            let s = self.table[h];
            if s.key == key {
                return &self.sorted[s.start as usize..(s.start + s.len) as usize];
            }
            if s.key == EMPTY {
                return &[];
            }
            h = (h + 1) & self.mask;
        }
    }

    /// Call `f(j)` for every sphere j that sphere i must test: all spheres of coarser levels in
    /// the 27 cells around i, and each pair of i's own level once (from the half stencil, or
    /// from the lower index when a periodic axis has fewer than 3 cells). `cache` remembers the
    /// stencil cells of the last sphere at each level: consecutive spheres (the order is along
    /// the cells) mostly share them, which saves the hash probes.
    #[inline]
    pub fn for_each_candidate(&self, i: usize, p: DVec3, cache: &mut StencilCache, mut f: impl FnMut(usize)) {
        let li = self.level_of[i] as usize;
        if cache.entries.len() < self.levels.len() {
            cache.entries.resize(self.levels.len(), CacheEntry::default());
        }
        for l in li..self.levels.len() {
            let count = self.level_count[l] as usize;
            if count == 0 {
                continue;
            }
            if count <= DIRECT_SCAN {
                // A sparse level: testing its few spheres beats probing 27 cells.
                let s = self.level_start[l] as usize;
                for &(_, j) in &self.sorted[s..s + count] {
                    let j = j as usize;
                    if l > li || j > i {
                        f(j);
                    }
                }
                continue;
            }
            let c = self.coords(l, p).expect("position was binned");
            let lv = self.levels[l];
            // Own level with at least 3 cells along periodic axes: the half stencil (the own
            // cell with j > i, then the 13 cells of positive offset in (z, y, x) order).
            let half = l == li && lv.n.iter().all(|&n| n == 0 || n >= 3);
            let centre = pack(l, c);
            let e = &mut cache.entries[l];
            if e.centre != centre || e.half != half || e.n == 0 {
                e.centre = centre;
                e.half = half;
                e.n = 0;
                let wrap = |v: i64, n: i64| if n > 0 { v.rem_euclid(n) } else { v };
                if half {
                    e.cells[0] = self.cell_range(centre);
                    for (k, &[dx, dy, dz]) in HALF_STENCIL.iter().enumerate() {
                        let cc = [wrap(c[0] + dx, lv.n[0]), wrap(c[1] + dy, lv.n[1]), c[2] + dz];
                        e.cells[k + 1] = self.cell_range(pack(l, cc));
                    }
                    e.n = 14;
                } else {
                    let (xs, nx) = stencil(c[0], lv.n[0]);
                    let (ys, ny) = stencil(c[1], lv.n[1]);
                    for &cz in &[c[2] - 1, c[2], c[2] + 1] {
                        for &cy in &ys[..ny] {
                            for &cx in &xs[..nx] {
                                e.cells[e.n] = self.cell_range(pack(l, [cx, cy, cz]));
                                e.n += 1;
                            }
                        }
                    }
                }
            }
            for (k, &(start, len)) in e.cells[..e.n].iter().enumerate() {
                // Same-level pairs from the lower index, except in the half stencil's other cells.
                let filter = l == li && (!half || k == 0);
                for &(_, j) in &self.sorted[start as usize..(start + len) as usize] {
                    let j = j as usize;
                    if !filter || j > i {
                        f(j);
                    }
                }
            }
        }
    }

    /// (start, length) in `sorted` of the cell with key `key`; (0, 0) when empty.
    #[inline]
    fn cell_range(&self, key: u64) -> (u32, u32) {
        let mut h = hash(key, self.mask);
        loop {
            let s = self.table[h];
            if s.key == key {
                return (s.start, s.len);
            }
            if s.key == EMPTY {
                return (0, 0);
            }
            h = (h + 1) & self.mask;
        }
    }

    /// Call `f(j)` for every binned sphere j, of any level, that may lie within `reach + r_j`
    /// of `p` (r_j its search radius): all spheres of sparse levels, and the spheres of the
    /// cells within `reach + h_l/2` of p at every other level. A superset: the caller tests the
    /// distance. Used by partial pair-list updates, where the searching sphere is not binned.
    pub fn for_each_within(&self, p: DVec3, reach: f64, mut f: impl FnMut(usize)) {
        for l in 0..self.levels.len() {
            let count = self.level_count[l] as usize;
            if count == 0 {
                continue;
            }
            let lv = self.levels[l];
            let cut = reach + 0.5 * lv.h;
            let span = |a: usize| 2.0 * (cut / lv.w[a]).ceil() + 1.0;
            let c = self.coords(l, p);
            if count <= DIRECT_SCAN || c.is_none() || span(0) * span(1) * span(2) > count as f64 {
                // Sparse level, or a reach so long that the cells outnumber the spheres.
                let s = self.level_start[l] as usize;
                for &(_, j) in &self.sorted[s..s + count] {
                    f(j as usize);
                }
                continue;
            }
            let c = c.expect("checked above");
            // Cell coordinates to visit along each axis (all cells of a short periodic axis once).
            let range = |a: usize| -> (i64, i64, i64) {
                let k = (cut / lv.w[a]).ceil() as i64;
                let n = if a < 2 { lv.n[a] } else { 0 };
                if n > 0 && 2 * k + 1 >= n {
                    (0, n - 1, n)
                } else {
                    (c[a] - k, c[a] + k, n)
                }
            };
            let (rx, ry, rz) = (range(0), range(1), range(2));
            let wrap = |v: i64, n: i64| if n > 0 { v.rem_euclid(n) } else { v };
            for cz in rz.0..=rz.1 {
                for cy in ry.0..=ry.1 {
                    for cx in rx.0..=rx.1 {
                        for &(_, j) in self.cell(pack(l, [wrap(cx, rx.2), wrap(cy, ry.2), cz])) {
                            f(j as usize);
                        }
                    }
                }
            }
        }
    }

    /// Canonical cache-friendly order: particle indices sorted by (cell key, id).
    pub fn canonical_order(&self, ids: &[u64]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.key_of.len()).collect();
        order.sort_unstable_by_key(|&k| (self.key_of[k], ids[k]));
        order
    }
}

/// The 13 cell offsets (dx, dy, dz) that come after (0, 0, 0) in (z, y, x) order: with their
/// negations and the origin they make the 27-cell stencil, so each pair of distinct cells is
/// visited from one side only.
const HALF_STENCIL: [[i64; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// Distinct neighbour coordinates along one axis: c−1, c, c+1 (wrapped and de-duplicated on a
/// periodic axis of n cells).
#[inline]
fn stencil(c: i64, n: i64) -> ([i64; 3], usize) {
    match n {
        0 => ([c - 1, c, c + 1], 3),
        1 => ([0, 0, 0], 1),
        2 => ([0, 1, 0], 2),
        _ => ([(c - 1).rem_euclid(n), c, (c + 1).rem_euclid(n)], 3),
    }
}
