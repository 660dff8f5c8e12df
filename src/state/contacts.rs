//! The pair contacts' state: each listed pair's key and its contact history, slot by slot.
//!
//! Slot s holds the pair (i[s], j[s]), i < j by particle index, sorted by (i, j), with its
//! tangential spring ξ (seen from side i), its sibling offset and a touching flag. The slots are
//! those of the neighbour list ([`crate::neighbor::PairList`], the workspace that finds them and
//! indexes them per particle): a slot that does not touch carries zero history, so only the
//! touching slots are state, and only they go into a checkpoint (keyed by particle id). The
//! floor's and the ball's contact histories are per-particle fields of
//! [`super::Particles`].

use glam::DVec3;

/// The history of one touching pair (i < j by particle index).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryRow {
    /// Index of side i.
    pub i: u32,
    /// Index of side j (> i).
    pub j: u32,
    /// ξ seen from side i (m).
    pub xi: DVec3,
    /// Sibling overlap offset (m).
    pub offset: f64,
}

/// One touching contact's history keyed by particle ids, as a checkpoint stores it: ids of
/// sides i and j, ξ seen from side i, and the sibling overlap offset (m; 0 for an ordinary
/// contact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryEntry {
    /// Id of side i.
    pub id_i: u64,
    /// Id of side j.
    pub id_j: u64,
    /// Tangential spring ξ seen from side i (m).
    pub xi: DVec3,
    /// Sibling overlap offset (m).
    pub offset: f64,
}

/// The pair contacts: keys and histories per slot (see the module docs).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Contacts {
    /// First particle index of each pair (i < j).
    pub i: Vec<u32>,
    /// Second particle index.
    pub j: Vec<u32>,
    /// Tangential spring ξ (m).
    pub xi: Vec<DVec3>,
    /// Sibling overlap offset (m): the contact's force follows `δ − offset`, and the offset
    /// only ever falls to the current overlap ([`crate::contact::history`]). 0 for ordinary
    /// contacts; set for fragments of one breakage that start overlapping.
    pub offset: Vec<f64>,
    /// 1 while the pair touches (its history exists).
    pub touch: Vec<u8>,
}

impl Contacts {
    /// Number of slots.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// No slot.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// Contacts made of touching histories sorted by (i, j) (from a checkpoint); the pair list
    /// must be rebuilt on them.
    pub fn from_rows(rows: impl Iterator<Item = HistoryRow>) -> Contacts {
        let mut c = Contacts::default();
        for h in rows {
            c.i.push(h.i);
            c.j.push(h.j);
            c.xi.push(h.xi);
            c.offset.push(h.offset);
            c.touch.push(1);
        }
        c
    }

    /// Rename particle indices after a reorder or commit: `new_index[old]` is the new index,
    /// or `u32::MAX` for a removed particle (its pairs and history are dropped). Keeps only
    /// the touching slots, sorted by the new (i, j); the pair list must be rebuilt next.
    pub fn remap(&mut self, new_index: &[u32]) {
        self.renamed(new_index, true);
    }

    /// Rename particle indices as [`remap`](Contacts::remap) does, keeping every slot of two
    /// kept particles (touching or not), sorted by the new (i, j): the pair list can then carry
    /// on without a rebuild ([`crate::neighbor::PairList::follow`]).
    pub fn rename(&mut self, new_index: &[u32]) {
        self.renamed(new_index, false);
    }

    fn renamed(&mut self, new_index: &[u32], touching_only: bool) {
        let mut kept: Vec<(u32, u32, DVec3, f64, u8)> = Vec::with_capacity(self.len());
        for s in 0..self.len() {
            if touching_only && self.touch[s] == 0 {
                continue;
            }
            let (a, b) = (new_index[self.i[s] as usize], new_index[self.j[s] as usize]);
            if a == u32::MAX || b == u32::MAX {
                continue;
            }
            // ξ is a vector seen from i; swapping sides flips the contact normal and ξ with it.
            let (lo, hi, xi) = if a < b { (a, b, self.xi[s]) } else { (b, a, -self.xi[s]) };
            kept.push((lo, hi, xi, self.offset[s], self.touch[s]));
        }
        kept.sort_unstable_by_key(|r| (r.0, r.1));
        self.i.clear();
        self.j.clear();
        self.xi.clear();
        self.offset.clear();
        self.touch.clear();
        for (i, j, xi, offset, touch) in kept {
            self.i.push(i);
            self.j.push(j);
            self.xi.push(xi);
            self.offset.push(offset);
            self.touch.push(touch);
        }
    }

    /// The touching slots' histories keyed by the particles' `ids`, in slot order.
    pub fn by_id(&self, ids: &[u64]) -> Vec<HistoryEntry> {
        (0..self.len())
            .filter(|&s| self.touch[s] != 0)
            .map(|s| HistoryEntry {
                id_i: ids[self.i[s] as usize],
                id_j: ids[self.j[s] as usize],
                xi: self.xi[s],
                offset: self.offset[s],
            })
            .collect()
    }

    /// Contacts from histories keyed by the particles' `ids` (a checkpoint's), sorted by index.
    /// `Err` names the first pair of ids that is not among `ids`.
    pub fn from_ids(rows: &[HistoryEntry], ids: &[u64]) -> Result<Contacts, (u64, u64)> {
        let index: std::collections::HashMap<u64, u32> =
            ids.iter().enumerate().map(|(k, &id)| (id, k as u32)).collect();
        let mut kept = Vec::with_capacity(rows.len());
        for h in rows {
            let (Some(&a), Some(&b)) = (index.get(&h.id_i), index.get(&h.id_j)) else {
                return Err((h.id_i, h.id_j));
            };
            let (lo, hi, xi) = if a < b { (a, b, h.xi) } else { (b, a, -h.xi) };
            kept.push(HistoryRow { i: lo, j: hi, xi, offset: h.offset });
        }
        kept.sort_unstable_by_key(|h| (h.i, h.j));
        Ok(Contacts::from_rows(kept.into_iter()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contacts() -> Contacts {
        // Slots (0,1) touching, (0,2) not touching, (1,2) touching with an offset.
        Contacts {
            i: vec![0, 0, 1],
            j: vec![1, 2, 2],
            xi: vec![DVec3::X, DVec3::ZERO, DVec3::Y],
            offset: vec![0.0, 0.0, 1e-4],
            touch: vec![1, 0, 1],
        }
    }

    #[test]
    fn remap_keeps_touching_slots_flips_xi_and_drops_the_removed() {
        let mut c = contacts();
        // Particle 0 becomes 2, 1 becomes 0, 2 becomes 1: (0,1) -> (2,0) = (0,2) seen from the
        // other side, so ξ flips; (1,2) -> (0,1) keeps its side.
        c.remap(&[2, 0, 1]);
        assert_eq!((c.i.clone(), c.j.clone()), (vec![0, 0], vec![1, 2]));
        assert_eq!(c.xi, vec![DVec3::Y, -DVec3::X]);
        assert_eq!(c.offset, vec![1e-4, 0.0]);
        assert_eq!(c.touch, vec![1, 1]);
        // Removing particle 0 (now index 0) drops both its pairs.
        c.remap(&[u32::MAX, 0, 1]);
        assert!(c.is_empty());
    }

    #[test]
    fn ids_round_trip_and_unknown_ids_are_named() {
        let c = contacts();
        let ids = [10, 20, 30];
        let rows = c.by_id(&ids);
        assert_eq!(rows.len(), 2, "only touching slots");
        // The same particles in another order: the contacts follow them.
        let back = Contacts::from_ids(&rows, &[30, 10, 20]).unwrap();
        assert_eq!(back.by_id(&[30, 10, 20]).len(), 2);
        let (i0, j0) = (back.i[0] as usize, back.j[0] as usize);
        assert!(i0 < j0);
        let same = Contacts::from_ids(&rows, &ids).unwrap();
        assert_eq!(same.by_id(&ids), rows);
        assert_eq!(Contacts::from_ids(&rows, &[10, 20]), Err((20, 30)));
    }
}
