//! The bed: the spheres the floor carries, connected to it through force-bearing contacts.
//!
//! A touch flag alone does not make a sphere part of the bed: fragments of one parent keep
//! force-free offset contacts (δ ≤ offset) while they fly together, and two fliers may collide
//! in mid-air. The bed is found by a union–find over the listed pairs whose force-bearing
//! overlap δ − offset is positive (from the geometry, so it holds before a contact's first
//! evaluation too), joined to the floor by the spheres that touch it or press on it
//! (R − z − floor offset ≥ 0: a sphere placed exactly on the floor rests on it): a sphere joins the bed only through a chain of loaded contacts
//! down to the floor. Union by index (the smaller root wins) makes
//! it deterministic; it is O(pairs) and runs once per strike cycle.

use crate::contact::geometry::bearing_overlap;
use crate::domain::Domain;
use crate::state::Contacts;
use crate::state::Particles;

/// Which spheres are in the bed (`true`), by index.
pub fn members(p: &Particles, pairs: &Contacts, domain: &Domain) -> Vec<bool> {
    let n = p.len();
    if domain.floor.is_none() || n == 0 {
        return vec![false; n];
    }
    // Node n is the floor.
    let mut parent: Vec<u32> = (0..=n as u32).collect();
    fn root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }
    let mut join = |a: u32, b: u32| {
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            parent[hi as usize] = lo;
        }
    };
    for k in 0..n {
        if p.radius[k] - p.position[k].z - p.floor_offset[k] >= 0.0 {
            join(k as u32, n as u32);
        }
    }
    for s in 0..pairs.len() {
        let (a, b) = (pairs.i[s] as usize, pairs.j[s] as usize);
        let d = domain.separation(p.position[a], p.position[b]);
        if bearing_overlap(p.radius[a], p.radius[b], d, pairs.offset[s]) > 0.0 {
            join(a as u32, b as u32);
        }
    }
    let floor = root(&mut parent, n as u32);
    (0..n as u32).map(|k| root(&mut parent, k) == floor).collect()
}

/// Highest sphere top among the bed's spheres (m); 0 for an empty bed.
pub fn top(p: &Particles, bed: &[bool]) -> f64 {
    (0..p.len()).filter(|&k| bed[k]).map(|k| p.position[k].z + p.radius[k]).fold(0.0, f64::max)
}

/// Sorted ids of the bed's spheres.
pub fn ids(p: &Particles, bed: &[bool]) -> Vec<u64> {
    let mut ids: Vec<u64> = (0..p.len()).filter(|&k| bed[k]).map(|k| p.id[k]).collect();
    ids.sort_unstable();
    ids
}

/// Share of the particle mass outside the bed.
pub fn flier_mass_share(p: &Particles, bed: &[bool]) -> f64 {
    let total = p.total_mass();
    if total <= 0.0 {
        return 0.0;
    }
    (0..p.len()).filter(|&k| !bed[k]).map(|k| p.mass[k]).fold(0.0, |a, m| a + m) / total
}
