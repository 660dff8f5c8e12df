//! Breakage by replacement (docs/physics.md, "Breakage"): the Vogel–Peukert breakage probability and the fitted
//! breakage function that sizes the fragments.
//!
//! The pure laws are here; [`commit`] applies them in the serial commit phase at the end of a
//! step (placement, sibling offsets, ledgers, injected energy).

pub mod commit;

use crate::scene::BreakageCfg;

/// Smallest α allowed: `B(x) = (x/d)^α` needs α > 0.
pub const ALPHA_MIN: f64 = 0.05;

/// Breakage parameters, resolved from the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct BreakageLaw {
    /// f_Mat (kg/(J·m)).
    pub f_mat: f64,
    /// d·W_min (J·m/kg).
    pub d_w_min: f64,
    /// α = A·ln(d·W_m) + B.
    pub alpha: [f64; 2],
    /// Sub-sieves as fractions of the feed diameter, largest first.
    pub sieves: Vec<f64>,
    /// d_feed (m).
    pub feed_diameter: f64,
    /// Each sphere carries its strength quantile (`breakage.strength = "sphere"`).
    pub per_sphere: bool,
    /// The mass passing the smallest sieve stays in play as spheres of that sieve's size
    /// (`breakage.fines = "spheres"`).
    pub fines_spheres: bool,
}

/// Size class of a sphere of diameter `d` by the sieves `sieves` (fractions of `feed`,
/// largest first): class k holds `s_k d_feed < d ≤ s_{k−1} d_feed` (s_0 = ∞), the last class
/// `d ≤ s_last d_feed`. Edges carry a 1e-9 relative tolerance so a fragment of exactly
/// `s_k d_feed` falls in the class below sieve k.
pub fn size_class(sieves: &[f64], feed: f64, d: f64) -> usize {
    sieves.iter().position(|s| d > s * feed * (1.0 + 1e-9)).unwrap_or(sieves.len())
}

/// Fragments of one breakage: `(diameter, count)` per sieve class, largest first, and the
/// mass fraction of the parent that goes to fines.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragments {
    /// Fragments: (diameter (m), count), largest first.
    pub classes: Vec<(f64, u32)>,
    /// Mass fraction below the last sieve (fines).
    pub fines_fraction: f64,
    /// α used (after clamping), and whether it was clamped.
    pub alpha: f64,
    /// α had to be clamped positive.
    pub clamped: bool,
}

impl BreakageLaw {
    /// Size class of a sphere of diameter `d` ([`size_class`]).
    pub fn class_of(&self, d: f64) -> usize {
        size_class(&self.sieves, self.feed_diameter, d)
    }

    /// The law of a scene's `[breakage]`, with the feed diameter `feed_diameter` (m).
    pub fn from_cfg(cfg: &BreakageCfg, feed_diameter: f64) -> Self {
        BreakageLaw {
            f_mat: cfg.f_mat,
            d_w_min: cfg.d_w_min,
            alpha: cfg.alpha,
            sieves: cfg.sieves.clone(),
            feed_diameter: cfg.feed_diameter.unwrap_or(feed_diameter),
            per_sphere: cfg.strength == crate::scene::Strength::Sphere,
            fines_spheres: cfg.fines == crate::scene::Fines::Spheres,
        }
    }

    /// Breakage probability of a particle of diameter `d` (m) struck with mass-specific energy
    /// `w_m` (J/kg): `S = 1 − exp(−f_Mat · d · (W_m − W_min))` above `W_min = (d·W_min)/d`,
    /// else 0 (Vogel & Peukert 2003).
    pub fn probability(&self, d: f64, w_m: f64) -> f64 {
        let w_min = self.d_w_min / d;
        if w_m <= w_min {
            0.0
        } else {
            1.0 - (-self.f_mat * d * (w_m - w_min)).exp()
        }
    }

    /// α = A·ln(d·W_m) + B, clamped to at least [`ALPHA_MIN`]; the flag says it was clamped.
    pub fn alpha(&self, d: f64, w_m: f64) -> (f64, bool) {
        let a = self.alpha[0] * (d * w_m).ln() + self.alpha[1];
        if a.is_finite() && a >= ALPHA_MIN {
            (a, false)
        } else {
            (ALPHA_MIN, true)
        }
    }

    /// Sieve diameters (m) below a parent of diameter `d`: `s_k d_feed < d` (1e-9 relative
    /// tolerance, so a fragment of exactly `s_k d_feed` is not split into its own size).
    pub fn sieves_below(&self, d: f64) -> Vec<f64> {
        self.sieves.iter().map(|s| s * self.feed_diameter).filter(|&x| x < d * (1.0 - 1e-9)).collect()
    }

    /// Can a particle of diameter `d` break? Not when no sieve lies below it (the smallest class).
    pub fn can_break(&self, d: f64) -> bool {
        !self.sieves_below(d).is_empty()
    }

    /// Fragment counts for a parent of diameter `d` struck with `w_m` (docs/physics.md, "Breakage"). With
    /// `B(x) = (x/d)^α`, the mass fraction retained on the largest sub-sieve is `1 − B(x_1)`,
    /// on the next `B(x_{k−1}) − B(x_k)`; a sphere of sieve size x_k has mass fraction
    /// `(x_k/d)³`. Counts go largest first, `n_k = ⌊(M_k + carry)/m_k⌋`, the remainder carrying
    /// to the next smaller class; what is left after the last class joins the fines (the mass
    /// passing the last sieve). With `fines_spheres` that mass becomes spheres of the last
    /// sieve's size too, `⌊fines/m_last⌋` more of them, and only the remainder, less than one
    /// such sphere, joins the fines.
    pub fn fragments(&self, d: f64, w_m: f64) -> Fragments {
        let xs = self.sieves_below(d);
        let (alpha, clamped) = self.alpha(d, w_m);
        let b = |x: f64| (x / d).powf(alpha);
        let mut carry = 0.0;
        let mut classes = Vec::with_capacity(xs.len());
        let mut above = 1.0;
        for &x in &xs {
            let retained = above - b(x);
            above = b(x);
            let unit = (x / d).powi(3);
            let n = ((retained + carry) / unit).floor().max(0.0);
            carry = retained + carry - n * unit;
            classes.push((x, n as u32));
        }
        let mut fines_fraction = above + carry;
        if let (true, Some((x, n))) = (self.fines_spheres, classes.last_mut()) {
            let unit = (*x / d).powi(3);
            let extra = (fines_fraction / unit).floor().max(0.0);
            *n += extra as u32;
            fines_fraction -= extra * unit;
        }
        Fragments { classes, fines_fraction, alpha, clamped }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study() -> BreakageLaw {
        crate::fixtures::study_law()
    }

    #[test]
    fn probability_at_below_and_above_threshold() {
        let law = study();
        let d = 0.0254;
        let w_min = 0.0214 / d; // 0.8425 J/kg
        assert_eq!(law.probability(d, 0.5 * w_min), 0.0);
        assert_eq!(law.probability(d, w_min), 0.0);
        // Above: S = 1 − exp(−9.24 · 0.0254 · (58.32 − 0.8425)) = 1 − exp(−13.490) ≈ 1 − 1.38e-6.
        let w = 0.5 * 10.8f64 * 10.8;
        let s = law.probability(d, w);
        let expect = 1.0 - (-9.24f64 * d * (w - w_min)).exp();
        assert_eq!(s, expect);
        assert!((1.0 - s) > 1.3e-6 && (1.0 - s) < 1.5e-6, "{s}");
        // Just above the threshold S grows linearly: S ≈ f_Mat d ΔW.
        let dw = 1e-6;
        assert!((law.probability(d, w_min + dw) - 9.24 * d * dw).abs() < 1e-12);
    }

    #[test]
    fn alpha_for_known_values_and_clamp() {
        let law = study();
        // d·W_m = 0.0254 · 58.32 = 1.481328; ln = 0.392938; α = −0.353·0.392938 + 1.93 = 1.791293.
        let (a, clamped) = law.alpha(0.0254, 58.32);
        assert!(!clamped);
        assert!((a - (1.93 - 0.353 * (0.0254f64 * 58.32).ln())).abs() < 1e-15);
        assert!((a - 1.791293).abs() < 1e-6, "{a}");
        // α falls below zero for d·W_m > exp(1.93/0.353) ≈ 237 J·m/kg: clamped.
        let (a, clamped) = law.alpha(0.0254, 1.0e5);
        assert!(clamped);
        assert_eq!(a, ALPHA_MIN);
    }

    /// A feed sphere (d = 25.4 mm) struck head-on at 10.8 m/s: W_m = 58.32 J/kg, α = 1.791293.
    /// B(0.5) = 0.5^α = 0.289016, B(0.25) = 0.083530, B(0.16) = 0.037571, B(0.1) = 0.016163.
    /// Retained: 0.710984 on 0.5, 0.205486 on 0.25, 0.045959 on 0.16, 0.021408 on 0.1.
    /// Unit masses (x/d)³: 0.125, 0.015625, 0.004096, 0.001.
    /// n₁ = ⌊0.710984/0.125⌋ = 5, carry 0.085984; n₂ = ⌊0.291470/0.015625⌋ = 18, carry 0.010220;
    /// n₃ = ⌊0.056179/0.004096⌋ = 13, carry 0.002931; n₄ = ⌊0.024339/0.001⌋ = 24, carry 0.000339;
    /// fines = 0.016163 + 0.000339 = 0.016502 of the parent's mass. 60 fragments.
    #[test]
    fn feed_sphere_at_10_8_m_per_s_by_hand() {
        let law = study();
        let d = 0.0254;
        let f = law.fragments(d, 0.5 * 10.8 * 10.8);
        let counts: Vec<u32> = f.classes.iter().map(|c| c.1).collect();
        assert_eq!(counts, vec![5, 18, 13, 24]);
        let diam: Vec<f64> = f.classes.iter().map(|c| c.0 / 0.0254).collect();
        for (got, want) in diam.iter().zip([0.5, 0.25, 0.16, 0.1]) {
            assert!((got - want).abs() < 1e-12);
        }
        assert!((f.fines_fraction - 0.016502).abs() < 2e-6, "{}", f.fines_fraction);
    }

    #[test]
    fn fragments_plus_fines_are_the_parent_mass() {
        let law = study();
        for &(d, v) in &[(0.0254, 10.8), (0.0254, 3.5), (0.0127, 7.7), (0.00635, 10.8), (0.004064, 4.7)] {
            let f = law.fragments(d, 0.5 * v * v);
            let frag: f64 = f.classes.iter().map(|&(x, n)| n as f64 * (x / d).powi(3)).sum();
            let total = frag + f.fines_fraction;
            assert!((total - 1.0).abs() < 1e-12, "d {d}, v {v}: {total}");
            assert!(f.fines_fraction >= 0.0);
            // Every fragment is smaller than its parent.
            assert!(f.classes.iter().all(|&(x, _)| x < d));
        }
    }

    #[test]
    fn fines_kept_as_spheres_leave_less_than_one_sphere_to_the_ledger() {
        let (ledger, spheres) = (study(), BreakageLaw { fines_spheres: true, ..study() });
        let mut kept = 0;
        for &(d, v) in &[(0.0254, 10.8), (0.0254, 3.5), (0.0127, 7.7), (0.00635, 10.8), (0.004064, 4.7)] {
            let (a, b) = (ledger.fragments(d, 0.5 * v * v), spheres.fragments(d, 0.5 * v * v));
            let (x, unit) = (b.classes.last().unwrap().0, (b.classes.last().unwrap().0 / d).powi(3));
            assert_eq!(x, 0.1 * 0.0254, "the smallest class's size");
            let extra = b.classes.last().unwrap().1 - a.classes.last().unwrap().1;
            assert_eq!(extra as f64, (a.fines_fraction / unit).floor(), "d {d}, v {v}");
            kept += extra;
            assert_eq!(a.classes[..a.classes.len() - 1], b.classes[..b.classes.len() - 1]);
            assert!(b.fines_fraction >= 0.0 && b.fines_fraction < unit, "d {d}, v {v}: {}", b.fines_fraction);
            let frag: f64 = b.classes.iter().map(|&(x, n)| n as f64 * (x / d).powi(3)).sum();
            assert!((frag + b.fines_fraction - 1.0).abs() < 1e-12);
        }
        assert!(kept > 0, "some fines became spheres");
    }

    #[test]
    fn the_smallest_class_never_breaks() {
        let law = study();
        let smallest = 0.1 * 0.0254;
        assert!(!law.can_break(smallest));
        assert!(law.fragments(smallest, 1e4).classes.is_empty());
        assert!(law.can_break(0.16 * 0.0254));
        assert_eq!(law.sieves_below(0.16 * 0.0254).len(), 1);
    }
}
