//! One contact lifecycle for every kind of contact (sphere pairs, the floor, the ball): open
//! (reset the tangential spring), ratchet the sibling offset, evaluate, clear on close.
//!
//! A contact's history is its tangential spring ξ, its sibling offset and a touching flag.
//! [`advance`] takes the contact's geometry this step (`None` when apart), sets its overlap to
//! the force-bearing one and leaves the history as the force law needs it; the caller
//! evaluates the law only on [`Phase::Bearing`].

use super::Geometry;
use glam::DVec3;

/// One contact's history, borrowed from wherever it is stored (pair slots, particle fields).
pub struct History<'a> {
    /// Tangential spring ξ (m).
    pub xi: &'a mut DVec3,
    /// Sibling overlap offset (m); see [`sibling_overlap`].
    pub offset: &'a mut f64,
    /// 1 while the contact touches.
    pub touch: &'a mut u8,
}

/// Where a contact stands after [`advance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Apart: the history is cleared (ξ = 0, touch = 0, and the offset when `offsets`).
    Apart,
    /// Touching, at or inside its rest overlap: no force; ξ is zero.
    Resting,
    /// Touching with a force-bearing overlap: evaluate the law with the geometry (its δ now
    /// the force-bearing `δ − offset`).
    Bearing,
}

/// The force-bearing overlap of a contact with sibling offset `offset` at geometric overlap
/// `delta` > 0, ratcheting the offset: `δ_eff = δ − offset`, and where that would be negative
/// the offset falls to δ (δ_eff = 0). The offset never grows, so the contact is an ordinary
/// conservative Hertz contact about a rest overlap that only moves where the force is zero:
/// fragments that start overlapping their siblings feel no push from those overlaps (no
/// energy is injected), and once they separate the contact ends like any other.
#[inline(always)]
pub fn sibling_overlap(delta: f64, offset: &mut f64) -> f64 {
    if delta <= *offset {
        *offset = delta;
        0.0
    } else {
        delta - *offset
    }
}

/// Advance one contact's history by a step. `geometry` is the contact's geometry now (`None`
/// when apart); its δ becomes the force-bearing overlap. `offsets`: the scene breaks particles,
/// so sibling offsets are honoured and cleared on close. Returns whether the contact opened
/// this step (it was not touching) and its phase.
#[inline(always)]
pub fn advance(h: History, geometry: Option<&mut Geometry>, offsets: bool) -> (bool, Phase) {
    match geometry {
        Some(g) => {
            let opened = *h.touch == 0;
            if opened {
                *h.touch = 1;
                *h.xi = DVec3::ZERO;
            }
            // (A geometric overlap is > 0: only an offset can leave none that bears force.)
            if offsets && *h.offset > 0.0 {
                g.delta = sibling_overlap(g.delta, h.offset);
                if g.delta == 0.0 {
                    *h.xi = DVec3::ZERO;
                    return (opened, Phase::Resting);
                }
            }
            (opened, Phase::Bearing)
        }
        None => {
            *h.touch = 0;
            *h.xi = DVec3::ZERO;
            if offsets {
                *h.offset = 0.0;
            }
            (false, Phase::Apart)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::sibling_overlap;

    #[test]
    fn sibling_offset_only_falls() {
        let mut off = 1e-3;
        // Pressed deeper than the rest overlap: the excess bears force, the offset stays.
        assert_eq!(sibling_overlap(1.5e-3, &mut off), 1.5e-3 - 1e-3);
        assert_eq!(off, 1e-3);
        // Moving apart: no force, and the rest overlap follows the geometry down.
        assert_eq!(sibling_overlap(0.6e-3, &mut off), 0.0);
        assert_eq!(off, 0.6e-3);
        // Coming back: the contact now pushes from the lower rest overlap.
        assert_eq!(sibling_overlap(0.8e-3, &mut off), 0.8e-3 - 0.6e-3);
        assert_eq!(off, 0.6e-3);
    }
}
