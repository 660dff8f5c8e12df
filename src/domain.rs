//! The box: periodic in x and y with side lengths `size` (or unbounded), open in z, with an
//! optional floor at z = 0.

use glam::DVec3;

/// The periodic box (x, y) with an optional floor at z = 0, and gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Periodic side lengths in x and y (m); `None` = unbounded in x and y.
    pub size: Option<[f64; 2]>,
    /// Material index of the floor plane z = 0, if any.
    pub floor: Option<u32>,
    /// Gravity (m/s²).
    pub gravity: DVec3,
}

impl Domain {
    /// Minimum-image separation `b − a`: periodic components folded into [−L/2, L/2].
    /// Positions are kept in [0, L), so one fold suffices.
    #[inline(always)]
    pub fn separation(&self, a: DVec3, b: DVec3) -> DVec3 {
        let mut d = b - a;
        if let Some([lx, ly]) = self.size {
            d.x = fold(d.x, lx);
            d.y = fold(d.y, ly);
        }
        d
    }

    /// Wrap a position into the periodic box, x and y in [0, L).
    #[inline(always)]
    pub fn wrap(&self, mut p: DVec3) -> DVec3 {
        if let Some([lx, ly]) = self.size {
            p.x = wrap1(p.x, lx);
            p.y = wrap1(p.y, ly);
        }
        p
    }
}

#[inline(always)]
fn fold(d: f64, l: f64) -> f64 {
    if d > 0.5 * l {
        d - l
    } else if d < -0.5 * l {
        d + l
    } else {
        d
    }
}

/// x mod l in [0, l). `rem_euclid` can round up to exactly l for tiny negative x: fold that to 0.
#[inline(always)]
fn wrap1(x: f64, l: f64) -> f64 {
    if (0.0..l).contains(&x) {
        return x;
    }
    let r = x.rem_euclid(l);
    if r >= l {
        0.0
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_fold() {
        let d = Domain { size: Some([1.0, 2.0]), floor: None, gravity: DVec3::ZERO };
        let p = d.wrap(DVec3::new(-1e-300, 2.5, 7.0));
        assert!(p.x >= 0.0 && p.x < 1.0);
        assert_eq!(p.y, 0.5);
        assert_eq!(p.z, 7.0);
        let s = d.separation(DVec3::new(0.05, 0.1, 0.0), DVec3::new(0.95, 1.9, 1.0));
        assert!((s.x + 0.1).abs() < 1e-15 && (s.y + 0.2).abs() < 1e-15 && s.z == 1.0);
    }
}
