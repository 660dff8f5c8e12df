//! Multilevel cell grid for polydisperse spheres (after Ogarko & Luding 2012,
//! *Comput. Phys. Commun.* 183, 931), searched by rows of cells.
//!
//! Level `l` has cells of width at least `h_l = 2^l h_0`, `h_0 = 2 r_min + skin`, and holds the
//! spheres with `2 r + skin ≤ h_l`. Every partner j of sphere i at level l lies within
//! `r_i + (h_l + skin)/2` of it, so a search at level l visits the cells of that box around i:
//! at the own level and at every *finer* one. Each pair is thus found once, from the larger
//! sphere's side (same-level pairs from the side that comes first in cell order, which skips
//! the rows before its own: a half stencil). Searching from the large side visits
//! small cells around the large sphere instead of large cells around each of the many small
//! ones: on the study's beds it tests a few times the number of pairs, not a hundred times.
//!
//! The spheres of a level are sorted by cell in (z, y, x) order, so the cells of one (y, z) row
//! are contiguous: a search looks each row of its box up once and filters the row's spheres by
//! their x cell. Rows are indexed densely over the level's occupied (y, z) range; a level whose
//! range is too large for that (a fragment thrown kilometres up) keeps its rows in an
//! open-addressing hash table keyed by (level, row coordinates modulo 2^19) instead, so an
//! unbounded box costs no memory for empty rows and never leaves the searchable region.
//! Along a periodic axis a level has `n = ⌊L/h⌋` cells of width `L/n` (`n ≥ 1`); a box wider
//! than the axis visits each cell once.

use crate::domain::Domain;
use crate::error::SimError;
use glam::DVec3;

const COORD_BITS: u32 = 19;
const COORD_OFFSET: i64 = 1 << (COORD_BITS - 1);
const COORD_MASK: u64 = (1 << COORD_BITS) - 1;
const EMPTY: u64 = u64::MAX;
/// Largest |cell coordinate| accepted (a sphere beyond it has escaped: 2^50 cells of even the
/// finest level are 10^12 m and more). Coordinates wrap modulo 2^COORD_BITS in the hashed row
/// key, so rows far apart may share a key; they only cost a few extra candidate tests, which
/// the distance test rejects.
const MAX_CELL: f64 = (1u64 << 50) as f64;
/// Levels with at most this many spheres are scanned directly instead of by cells.
const DIRECT_SCAN: usize = 48;
/// A level's rows are indexed densely (8 bytes a row) while its occupied (y, z) range has at
/// most `DENSE_ROWS_PER_SPHERE × count + DENSE_ROWS_MIN` rows (8 MB and more); otherwise, when
/// spheres fly so far that the range is mostly empty, they are hashed.
const DENSE_ROWS_PER_SPHERE: i64 = 64;
const DENSE_ROWS_MIN: i64 = 1 << 20;

#[derive(Debug, Clone, Copy, Default)]
struct Level {
    /// Nominal cell size h_l (m): the level holds spheres of search radius ≤ h_l / 2.
    h: f64,
    /// Cell width along x, y, z (m).
    w: [f64; 3],
    /// 1 / w: cell coordinates are `floor(x · inv_w)`, in binning and in searches alike.
    inv_w: [f64; 3],
    /// Cells along periodic x and y (0 = unbounded axis).
    n: [i64; 2],
    /// Occupied cell range along y and z: lowest coordinate and count.
    y0: i64,
    ny: i64,
    z0: i64,
    nz: i64,
    /// Offset of the level's dense row index in `rows`, or `None` when its rows are hashed.
    dense: Option<usize>,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    key: u64,
    start: u32,
    len: u32,
}

/// Position and search radius of a binned sphere, in cell order.
#[derive(Debug, Clone, Copy, Default)]
struct Body {
    p: [f64; 3],
    r: f64,
}

/// The grid: levels, per-particle cell keys, particles sorted by cell, and the row index.
#[derive(Debug, Default, Clone)]
pub struct Grid {
    levels: Vec<Level>,
    /// Level of each particle.
    pub(crate) level_of: Vec<u8>,
    /// Cell key of each particle (level, z, y, x).
    key_of: Vec<u64>,
    /// Cell coordinates of each particle (workspace of the build).
    coord_of: Vec<[i64; 3]>,
    /// Number of particles at each level (empty levels are not searched).
    level_count: Vec<u32>,
    /// Start of each level's particles in the sorted order (keys are level-major).
    level_start: Vec<u32>,
    /// (cell key, particle index), sorted: particles of one row are contiguous, by x cell.
    sorted: Vec<(u64, u32)>,
    /// Position and search radius of each entry of `sorted`, in the same order.
    body: Vec<Body>,
    /// Particle index of each entry of `sorted`.
    id: Vec<u32>,
    /// x cell of each entry of `sorted`.
    cx: Vec<i64>,
    /// Slot (index into `sorted`) of each particle.
    slot_of: Vec<u32>,
    /// Dense row index of the levels that have one: (start, length) in `sorted` per row.
    rows: Vec<(u32, u32)>,
    /// Hashed rows of the other levels.
    table: Vec<Slot>,
    mask: usize,
    /// The build's skin: pairs within `r_i + r_j + skin` are found.
    skin: f64,
}

#[inline]
fn pack(level: usize, c: [i64; 3]) -> u64 {
    let f = |v: i64| ((v + COORD_OFFSET) as u64) & COORD_MASK;
    ((level as u64) << (3 * COORD_BITS)) | (f(c[2]) << (2 * COORD_BITS)) | (f(c[1]) << COORD_BITS) | f(c[0])
}

/// ⌊x⌋ for |x| < 2^63 without a libm call (`f64::floor` is one on baseline x86-64). NaN
/// gives 0; callers pass finite, clamped values.
#[inline(always)]
fn floor(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

/// The key of a cell's row: its cell key without the x field.
#[inline]
fn row_key(key: u64) -> u64 {
    key >> COORD_BITS
}

/// A full 64-bit mix (the splitmix64 / MurmurHash3 finaliser): row keys are highly structured
/// (neighbouring rows differ in a few low bits of each coordinate field), and a plain
/// multiplicative hash clusters them into long linear-probe chains.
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

/// The cells of a search box along x: every cell (`All`), or the cells in `[a, b]` (wrapped on
/// a periodic axis: `a > b` means `[a, n) ∪ [0, b]`).
#[derive(Clone, Copy)]
enum XRange {
    All,
    Span(i64, i64),
}

impl Grid {
    /// Bin the particles. `radius` is each sphere's search radius (the pair list passes its
    /// reach R + s, with `skin` 0); pairs are found within `r_i + r_j + skin`.
    pub fn build(&mut self, pos: &[DVec3], radius: &[f64], domain: &Domain, skin: f64) -> Result<(), SimError> {
        let n = pos.len();
        self.level_of.clear();
        self.key_of.clear();
        self.coord_of.clear();
        self.sorted.clear();
        self.levels.clear();
        self.rows.clear();
        self.skin = skin;
        if n == 0 {
            self.mask = 0;
            self.table.clear();
            self.body.clear();
            self.id.clear();
            self.cx.clear();
            self.slot_of.clear();
            return Ok(());
        }
        let r_min = radius.iter().copied().fold(f64::INFINITY, f64::min);
        // A hair above the smallest search diameter, so that the smallest sphere sits at level
        // 0 and every sphere at level l has 2r + skin ≤ h_l despite rounding.
        let h0 = (2.0 * r_min + skin) * (1.0 + 1e-12);
        let mut max_level = 0usize;
        for &r in radius {
            let mut l = 0usize;
            while (h0 * (1u64 << l) as f64) < 2.0 * r + skin {
                l += 1;
                if l > 15 {
                    return Err(SimError("neighbour grid: the size ratio exceeds 2^15".into()));
                }
            }
            max_level = max_level.max(l);
            self.level_of.push(l as u8);
        }
        self.level_count.clear();
        self.level_count.resize(max_level + 1, 0);
        for &l in &self.level_of {
            self.level_count[l as usize] += 1;
        }
        for l in 0..=max_level {
            let h = h0 * (1u64 << l) as f64;
            let mut level = Level { h, w: [h; 3], ..Level::default() };
            if let Some(size) = domain.size {
                for (a, &length) in size.iter().enumerate() {
                    let cells = ((length / h).floor() as i64).max(1);
                    level.n[a] = cells;
                    level.w[a] = length / cells as f64;
                }
            }
            level.inv_w = level.w.map(|w| 1.0 / w);
            self.levels.push(level);
        }
        for (k, p) in pos.iter().enumerate() {
            let l = self.level_of[k] as usize;
            let c = self.coords(l, *p).ok_or_else(|| {
                SimError(format!(
                    "particle at index {k} has position {p} outside the searchable region (NaN or escaped)"
                ))
            })?;
            self.coord_of.push(c);
            self.key_of.push(pack(l, c));
            self.sorted.push((pack(l, c), k as u32));
        }
        // (key, index) pairs are distinct, so any sort gives the same order.
        self.sorted.sort_unstable();
        self.body.clear();
        self.id.clear();
        self.cx.clear();
        self.slot_of.clear();
        self.slot_of.resize(n, 0);
        for (s, &(_, k)) in self.sorted.iter().enumerate() {
            let k = k as usize;
            let p = pos[k];
            self.body.push(Body { p: [p.x, p.y, p.z], r: radius[k] });
            self.id.push(k as u32);
            self.cx.push(self.coord_of[k][0]);
            self.slot_of[k] = s as u32;
        }
        self.level_start.clear();
        let mut acc = 0u32;
        for &c in &self.level_count {
            self.level_start.push(acc);
            acc += c;
        }
        self.index_rows();
        Ok(())
    }

    /// The row index: per level, a dense table over the occupied (y, z) range when it is small
    /// enough, else the level's rows go into the hash table.
    fn index_rows(&mut self) {
        let mut hashed_rows = 0usize;
        for l in 0..self.levels.len() {
            let (s, count) = (self.level_start[l] as usize, self.level_count[l] as usize);
            if count == 0 {
                continue;
            }
            let (mut ylo, mut yhi, mut zlo, mut zhi) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
            for &k in &self.id[s..s + count] {
                let c = self.coord_of[k as usize];
                ylo = ylo.min(c[1]);
                yhi = yhi.max(c[1]);
                zlo = zlo.min(c[2]);
                zhi = zhi.max(c[2]);
            }
            let lv = &mut self.levels[l];
            lv.y0 = ylo;
            lv.ny = yhi - ylo + 1;
            lv.z0 = zlo;
            lv.nz = zhi - zlo + 1;
            let rows = lv.ny.saturating_mul(lv.nz);
            if rows <= DENSE_ROWS_PER_SPHERE * count as i64 + DENSE_ROWS_MIN {
                let base = self.rows.len();
                lv.dense = Some(base);
                self.rows.resize(base + rows as usize, (0, 0));
                for e in s..s + count {
                    let c = self.coord_of[self.id[e] as usize];
                    let r = base + ((c[2] - zlo) * lv.ny + (c[1] - ylo)) as usize;
                    if self.rows[r].1 == 0 {
                        self.rows[r].0 = e as u32;
                    }
                    self.rows[r].1 += 1;
                }
            } else {
                lv.dense = None;
                hashed_rows +=
                    1 + self.sorted[s..s + count].windows(2).filter(|w| row_key(w[0].0) != row_key(w[1].0)).count();
            }
        }
        let cap = (2 * hashed_rows).next_power_of_two().max(16);
        self.table.clear();
        self.table.resize(cap, Slot { key: EMPTY, start: 0, len: 0 });
        self.mask = cap - 1;
        for l in 0..self.levels.len() {
            if self.levels[l].dense.is_some() || self.level_count[l] == 0 {
                continue;
            }
            let (s0, count) = (self.level_start[l] as usize, self.level_count[l] as usize);
            let mut s = s0;
            while s < s0 + count {
                let key = row_key(self.sorted[s].0);
                let mut e = s + 1;
                while e < s0 + count && row_key(self.sorted[e].0) == key {
                    e += 1;
                }
                let mut h = hash(key, self.mask);
                while self.table[h].key != EMPTY {
                    h = (h + 1) & self.mask;
                }
                self.table[h] = Slot { key, start: s as u32, len: (e - s) as u32 };
                s = e;
            }
        }
    }

    /// Integer cell coordinates of a point at a level; `None` for NaN or out of range.
    #[inline]
    fn coords(&self, l: usize, p: DVec3) -> Option<[i64; 3]> {
        let lv = &self.levels[l];
        let mut c = [0i64; 3];
        for a in 0..3 {
            let x = p[a] * lv.inv_w[a];
            if !x.is_finite() || x.abs() >= MAX_CELL {
                return None;
            }
            c[a] = floor(x);
            if a < 2 && lv.n[a] > 0 {
                c[a] = c[a].clamp(0, lv.n[a] - 1);
            }
        }
        Some(c)
    }

    /// (start, length) in `sorted` of the row (y, z) of level l; (0, 0) when empty.
    #[inline]
    fn row(&self, l: usize, cy: i64, cz: i64) -> (u32, u32) {
        let lv = &self.levels[l];
        if let Some(base) = lv.dense {
            let (y, z) = (cy - lv.y0, cz - lv.z0);
            if y < 0 || y >= lv.ny || z < 0 || z >= lv.nz {
                return (0, 0);
            }
            return self.rows[base + (z * lv.ny + y) as usize];
        }
        let key = row_key(pack(l, [0, cy, cz]));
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

    /// Call `f(s)` for every slot of level l whose cell lies in the box of half-width `cut`
    /// around `p`, and perhaps a few more (a superset of the spheres within `cut` of p: the
    /// caller tests the distance).
    #[inline]
    fn for_each_in_box(&self, l: usize, p: DVec3, cut: f64, mut f: impl FnMut(usize)) {
        self.for_each_run(l, p, cut, 0, |run| run.for_each(&mut f));
    }

    /// Call `f(run)` for runs of consecutive slots, at or after `first`, that together hold
    /// every sphere of level l whose cell lies in the box of half-width `cut` around `p`: one
    /// run per row of the box (two where the box wraps around a periodic x axis). Scans the
    /// level directly when it is sparse or the box has more rows than the level has spheres
    /// (then runs hold spheres outside the box).
    #[inline]
    fn for_each_run(&self, l: usize, p: DVec3, cut: f64, first: usize, mut f: impl FnMut(std::ops::Range<usize>)) {
        let count = self.level_count[l] as usize;
        if count == 0 {
            return;
        }
        let s0 = self.level_start[l] as usize;
        let mut emit = |a: usize, b: usize| {
            let a = a.max(first);
            if a < b {
                f(a..b);
            }
        };
        let lv = &self.levels[l];
        let (mut lo, mut hi) = ([0i64; 3], [0i64; 3]);
        for a in 0..3 {
            lo[a] = floor(((p[a] - cut) * lv.inv_w[a]).max(-MAX_CELL));
            hi[a] = floor(((p[a] + cut) * lv.inv_w[a]).min(MAX_CELL));
        }
        // Rows to visit: y over the box (all of a periodic axis the box covers), z over the box,
        // both within the level's occupied range.
        let axis = |a: usize| -> (i64, i64, bool) {
            let n = lv.n[a];
            if n > 0 && hi[a] - lo[a] + 1 >= n {
                (0, n - 1, false)
            } else {
                (lo[a], hi[a], n > 0)
            }
        };
        let (ya, yb, ywrap) = axis(1);
        let (za, zb) = (lo[2].max(lv.z0), hi[2].min(lv.z0 + lv.nz - 1));
        let rows = (yb - ya + 1).saturating_mul((zb - za + 1).max(0));
        if count <= DIRECT_SCAN || rows > count as i64 {
            emit(s0, s0 + count);
            return;
        }
        // A box narrower than a periodic axis of n cells spans cells in (−n, 2n): one fold wraps.
        let fold = |c: i64, n: i64| {
            if c < 0 {
                c + n
            } else if c >= n {
                c - n
            } else {
                c
            }
        };
        let x = match axis(0) {
            (a, b, true) => XRange::Span(fold(a, lv.n[0]), fold(b, lv.n[0])),
            (_, _, false) if lv.n[0] > 0 => XRange::All,
            (a, b, false) => XRange::Span(a, b),
        };
        for cz in za..=zb {
            for y in ya..=yb {
                let cy = if ywrap { fold(y, lv.n[1]) } else { y };
                let (start, len) = self.row(l, cy, cz);
                let (start, end) = (start as usize, (start + len) as usize);
                if end <= first {
                    continue; // the whole row lies before the first slot wanted (or is empty)
                }
                // The row's spheres are sorted by x cell: the first slot with x cell ≥ c. Short
                // rows too: handed out whole they cost more in distance tests than the span
                // costs to find (in the study's beds a row of the finest level holds a few
                // fragments spread over 32 cells, of which a search box spans 2 or 3).
                let from = |c: i64| {
                    let cells = &self.cx[start..end];
                    if cells.len() <= 16 {
                        start + cells.iter().take_while(|&&x| x < c).count()
                    } else {
                        start + cells.partition_point(|&x| x < c)
                    }
                };
                match x {
                    XRange::All => emit(start, end),
                    XRange::Span(a, b) if a <= b => emit(from(a), from(b.saturating_add(1))),
                    XRange::Span(a, b) => {
                        emit(start, from(b.saturating_add(1)));
                        emit(from(a), end);
                    }
                }
            }
        }
    }

    /// Append to `out` every pair `(min(i, j), max(i, j))` of binned spheres i, j closer than
    /// `r_i + r_j + skin` (search radii and positions of the build) that sphere i finds: its
    /// partners at its own level in later slots (each same-level pair is found once, from the
    /// side that comes first in cell order) and at every finer level. At level l the search
    /// covers the cells within `r_i + (h_l + skin)/2` of i, which holds every partner: a sphere
    /// at level l has `2 r_j + skin ≤ h_l`. The distance test does not branch: every candidate
    /// is written and kept by advancing the length.
    #[inline(always)]
    pub fn neighbours_into(&self, i: usize, domain: &Domain, out: &mut Vec<(u32, u32)>) {
        let li = self.level_of[i] as usize;
        let slot = self.slot_of[i] as usize;
        let b = self.body[slot];
        let p = DVec3::from_array(b.p);
        let skin = self.skin;
        let i32 = i as u32;
        for l in 0..=li {
            let first = if l == li { slot + 1 } else { 0 };
            self.for_each_run(l, p, b.r + 0.5 * (self.levels[l].h + skin), first, |run| {
                out.reserve(run.len());
                let len = out.len();
                let spare = &mut out.spare_capacity_mut()[..run.len()];
                let mut m = 0;
                for s in run {
                    let q = &self.body[s];
                    let j = self.id[s];
                    let cut = b.r + q.r + skin;
                    let near = domain.separation(p, DVec3::from_array(q.p)).length_squared() < cut * cut;
                    spare[m].write((i32.min(j), i32.max(j)));
                    m += near as usize;
                }
                // SAFETY: the first m entries of the spare capacity were written above.
                unsafe { out.set_len(len + m) };
            });
        }
    }

    /// Call `f(j)` for every binned sphere j, of any level, that may lie within `reach + r_j`
    /// of `p` (r_j its search radius): the spheres of the cells within `reach + h_l/2` of p at
    /// every level. A superset: the caller tests the distance. Used by partial pair-list
    /// updates and the ball's search, where the searching body is not binned.
    pub fn for_each_within(&self, p: DVec3, reach: f64, mut f: impl FnMut(usize)) {
        if !(p.is_finite() && reach.is_finite()) {
            // Nothing sensible to search around: hand out every sphere.
            for &k in &self.id {
                f(k as usize);
            }
            return;
        }
        for l in 0..self.levels.len() {
            let cut = reach + 0.5 * self.levels[l].h;
            self.for_each_in_box(l, p, cut, |s| f(self.id[s] as usize));
        }
    }

    /// Canonical cache-friendly order: particle indices sorted by (cell key, id).
    pub fn canonical_order(&self, ids: &[u64]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.key_of.len()).collect();
        order.sort_unstable_by_key(|&k| (self.key_of[k], ids[k]));
        order
    }
}
