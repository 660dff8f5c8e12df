//! Maximum-likelihood breakage kinetics on whole-sphere counts (the primary fit; docs/study).
//!
//! The top size of a 50-sphere bed falls in whole spheres. Each sphere present at a strike's
//! start leaves the class during the strike (t_{k−1}, t_k] with probability
//! `p_k = 1 − exp(−H_k)`, `H_k = ∫ S dt` over the strike, independently; given the count
//! before, the leavers are binomial. The Bilgili–Scarlett rate is `S(t) = S₁init · max(0,
//! 1 + λt)` (SPEC §7): for λ < 0 it reaches zero at t₀ = −1/λ and stays there, and a strike
//! that straddles t₀ integrates the positive part ([`integral`]). λ's range is not tied to the
//! data's window: the likelihood itself is −∞ once a sphere left in a strike that starts at or
//! after t₀, so the data bound λ from below at −1/t_e (t_e: the start of the last strike in
//! which a sphere left); a fit whose zero falls inside the data says so
//! ([`MleFit::rate_zero`]: spheres that survive past it are outside the model). The hazard
//! depends on the strike only, so seeds pool into per-strike totals (N_k at risk, D_k
//! leaving): `ℓ = Σ_k D_k ln p_k − (N_k − D_k) H_k`. Strikes whose count is zero carry no
//! information, so a top size that runs out needs no special rule (the least-squares fit on
//! ln m₁ must drop those points, which biases it: [`super::fit`]).
//!
//! The fits maximise the likelihood penalised by Firth's ½ ln det I (Jeffreys' prior): the
//! plain maximum-likelihood λ is biased upward by about a seventh of its interval's half-width
//! when the top size runs out within a few strikes (S₁ = 1.1 s⁻¹: +0.017 s⁻¹, 600 synthetic
//! ensembles), and the penalty removes that O(1/n) bias. 95 % intervals from the profile of
//! the penalised likelihood (2Δℓ* = 3.84); the first-order rate is the same fit with λ = 0.
//! Checked for bias and coverage on synthetic ensembles in the tests below.

/// `∫ max(0, 1 + λt) dt` over (t0, t1], and its derivative in λ (`∫ t dt` over the part where
/// the rate is positive). The integrand is a line until the rate's zero t₀ = −1/λ (λ < 0).
pub fn integral(lambda: f64, t0: f64, t1: f64) -> (f64, f64) {
    let line = |a: f64, b: f64| ((b - a) + 0.5 * lambda * (b * b - a * a), 0.5 * (b * b - a * a));
    if lambda >= 0.0 {
        return line(t0, t1);
    }
    let zero = -1.0 / lambda;
    if zero >= t1 {
        line(t0, t1)
    } else if zero <= t0 {
        (0.0, 0.0)
    } else {
        // The positive part, (1 + λt0)² / (−2λ), and its λ-derivative (1/λ² − t0²)/2.
        let a = 1.0 + lambda * t0;
        (a * a / (-2.0 * lambda), 0.5 * (zero * zero - t0 * t0))
    }
}

/// Per-strike totals over seeds: strike k (1-based) spans ((k−1)·period, k·period].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts {
    /// Spheres of the class at the strike's start, summed over seeds.
    pub at_risk: Vec<f64>,
    /// Spheres that left the class during the strike, summed over seeds.
    pub left: Vec<f64>,
    /// Strike period (s).
    pub period: f64,
}

impl Counts {
    /// Empty totals for strikes of `period`.
    pub fn new(period: f64) -> Counts {
        Counts { period, ..Default::default() }
    }

    /// Add one seed's series: spheres present before strike 1, then after each strike, and
    /// the spheres that left in each strike (for the strike-event-only fit these are fewer
    /// than the drop in count: the others left by another channel and are censored).
    pub fn add(&mut self, before: &[f64], left: &[f64]) {
        for (k, (&n, &d)) in before.iter().zip(left).enumerate() {
            if self.at_risk.len() <= k {
                self.at_risk.resize(k + 1, 0.0);
                self.left.resize(k + 1, 0.0);
            }
            self.at_risk[k] += n;
            self.left[k] += d;
        }
    }

    /// End of the last strike with spheres at risk (s).
    fn t_max(&self) -> f64 {
        let last = self.at_risk.iter().rposition(|&n| n > 0.0).map_or(0, |k| k + 1);
        last as f64 * self.period
    }

    /// Start of the last strike in which a sphere left (s).
    fn t_last_event(&self) -> f64 {
        self.left.iter().rposition(|&d| d > 0.0).map_or(0.0, |k| k as f64 * self.period)
    }

    /// The penalised log-likelihood the fits maximise: [`Counts::log_likelihood`] plus Firth's
    /// ½ ln det I(θ) (Jeffreys' prior), which removes the O(1/n) bias of the maximum
    /// likelihood estimate; I is the binomial Fisher information at the observed numbers at
    /// risk, for θ = (S₁init, λ), or for S₁init alone with `lambda_free` false.
    pub fn penalised(&self, s0: f64, lambda: f64, lambda_free: bool) -> f64 {
        let l = self.log_likelihood(s0, lambda);
        if !l.is_finite() {
            return l;
        }
        let (mut i_ss, mut i_sl, mut i_ll) = (0.0, 0.0, 0.0);
        for k in 0..self.at_risk.len() {
            let n = self.at_risk[k];
            if n <= 0.0 {
                continue;
            }
            let (t0, t1) = (k as f64 * self.period, (k + 1) as f64 * self.period);
            let (a, b) = integral(lambda, t0, t1);
            let h = s0 * a;
            if h <= 0.0 {
                continue;
            }
            // dp/dH = e^{−H}; p(1 − p) = (1 − e^{−H}) e^{−H}: weight e^{−H} / (1 − e^{−H}).
            let w = n / (-h).exp_m1().abs() * (-h).exp();
            let (gs, gl) = (a, s0 * b);
            i_ss += w * gs * gs;
            i_sl += w * gs * gl;
            i_ll += w * gl * gl;
        }
        let det = if lambda_free { i_ss * i_ll - i_sl * i_sl } else { i_ss };
        if det <= 0.0 {
            return f64::NEG_INFINITY;
        }
        l + 0.5 * det.ln()
    }

    /// Log-likelihood of (S₁init, λ); −∞ outside the admissible region.
    pub fn log_likelihood(&self, s0: f64, lambda: f64) -> f64 {
        if s0 <= 0.0 || !s0.is_finite() {
            return f64::NEG_INFINITY;
        }
        let mut l = 0.0;
        for k in 0..self.at_risk.len() {
            let (n, d) = (self.at_risk[k], self.left[k]);
            if n <= 0.0 {
                continue;
            }
            let (t0, t1) = (k as f64 * self.period, (k + 1) as f64 * self.period);
            let h = s0 * integral(lambda, t0, t1).0;
            if h <= 0.0 {
                if d > 0.0 {
                    return f64::NEG_INFINITY;
                }
                continue;
            }
            // ln p = ln(1 − e^{−H}), accurate for small H too.
            if d > 0.0 {
                l += d * (-(-h).exp_m1()).ln();
            }
            l -= (n - d) * h;
        }
        l
    }
}

/// A maximum-likelihood fit with profile-likelihood intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MleFit {
    /// S₁init (1/s).
    pub s_init: f64,
    /// Its 95 % interval (1/s).
    pub s_init_ci: (f64, f64),
    /// λ (1/s); 0 for the first-order fit.
    pub lambda: f64,
    /// Its 95 % interval (1/s); (0, 0) for the first-order fit.
    pub lambda_ci: (f64, f64),
    /// Spheres at risk, summed over strikes and seeds.
    pub exposures: f64,
    /// Spheres that left, summed.
    pub events: f64,
    /// When the fitted rate reaches zero (s), if that falls inside the data's window (the
    /// end of the last strike with spheres at risk): spheres that survive past it are outside
    /// the model.
    pub rate_zero: Option<f64>,
}

/// Half of χ²₁'s 95 % quantile: the profile's drop at a 95 % interval's ends.
const DROP: f64 = 0.5 * 3.841_458_820_694_124;

/// Maximise a unimodal `f` on [a, b] by golden-section search; returns (x, f(x)).
fn golden(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..100 {
        if (b - a).abs() <= 1e-10 * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}

/// Where the decreasing-away-from-`x_hat` function `g` falls to `level`, searching from
/// `x_hat` towards `bound` by bisection; `bound` itself if it never does.
fn crossing(x_hat: f64, bound: f64, level: f64, g: impl Fn(f64) -> f64) -> f64 {
    if g(bound) >= level {
        return bound;
    }
    let (mut inside, mut outside) = (x_hat, bound);
    for _ in 0..50 {
        let mid = 0.5 * (inside + outside);
        if g(mid) >= level {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    0.5 * (inside + outside)
}

/// The profile over ln S₁init at fixed λ: (ln S₁init, ℓ*), of the penalised likelihood.
fn profile_s(c: &Counts, lambda: f64, lambda_free: bool) -> (f64, f64) {
    golden(-14.0, 6.0, |u| c.penalised(u.exp(), lambda, lambda_free))
}

/// First-order fit (λ = 0) with the profile interval of S₁.
pub fn first_order(c: &Counts) -> Option<MleFit> {
    let events: f64 = c.left.iter().sum();
    let exposures: f64 = c.at_risk.iter().sum();
    if events <= 0.0 || exposures <= events {
        return None;
    }
    let (u, l_max) = profile_s(c, 0.0, false);
    let g = |u: f64| c.penalised(u.exp(), 0.0, false);
    let lo = crossing(u, -14.0, l_max - DROP, g);
    let hi = crossing(u, 6.0, l_max - DROP, g);
    Some(MleFit {
        s_init: u.exp(),
        s_init_ci: (lo.exp(), hi.exp()),
        lambda: 0.0,
        lambda_ci: (0.0, 0.0),
        exposures,
        events,
        rate_zero: None,
    })
}

/// Bilgili–Scarlett fit of (S₁init, λ) with profile intervals of both.
pub fn bilgili(c: &Counts) -> Option<MleFit> {
    let base = first_order(c)?;
    let t_max = c.t_max();
    if c.at_risk.iter().filter(|&&n| n > 0.0).count() < 2 || t_max <= 0.0 {
        return None;
    }
    // λ's range. Downward the data bound it: a rate whose zero −1/λ comes before the start
    // t_e of the last strike in which a sphere left has likelihood −∞, so the search starts
    // just inside −1/t_e (with the last departures in strike 1, a zero at a tenth of the
    // first strike). Upward, a rate that grows 200-fold over the window bounds it (far beyond
    // any fit seen).
    let t_e = c.t_last_event().max(0.1 * c.period);
    let (l_lo, l_hi) = (-1.0 / t_e * (1.0 - 1e-9), 200.0 / t_max);
    let prof = |lambda: f64| profile_s(c, lambda, true).1;
    let (lambda, l_max) = golden(l_lo, l_hi, prof);
    let u = profile_s(c, lambda, true).0;
    let level = l_max - DROP;
    let lambda_ci = (crossing(lambda, l_lo, level, prof), crossing(lambda, l_hi, level, prof));
    // S₁init's profile: maximise over λ at each S₁init.
    let prof_s = |u: f64| golden(l_lo, l_hi, |l| c.penalised(u.exp(), l, true)).1;
    let s_init_ci = (crossing(u, u - 8.0, level, prof_s).exp(), crossing(u, u + 8.0, level, prof_s).exp());
    let rate_zero = (lambda < 0.0 && -1.0 / lambda < t_max).then(|| -1.0 / lambda);
    Some(MleFit { s_init: u.exp(), s_init_ci, lambda, lambda_ci, rate_zero, ..base })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::fit;
    use crate::state::RunRng;

    const PERIOD: f64 = 0.5;
    const SPHERES: u32 = 50;
    const SEEDS: usize = 8;
    const STRIKES: usize = 40;

    /// One synthetic ensemble like the campaign's: `SEEDS` beds of `SPHERES`, each sphere
    /// leaving in strike k with probability 1 − exp(−H_k) under S(t) = s0 (1 + λt), 40 strikes
    /// or until the top size is gone. Returns the counts and each seed's series of counts.
    fn ensemble(s0: f64, lambda: f64, rng: &mut RunRng) -> (Counts, Vec<Vec<u32>>) {
        let mut c = Counts::new(PERIOD);
        let mut all = Vec::new();
        for _ in 0..SEEDS {
            let mut n = SPHERES;
            let (mut before, mut left, mut series) = (Vec::new(), Vec::new(), vec![n]);
            for k in 0..STRIKES {
                if n == 0 {
                    break;
                }
                let (t0, t1) = (k as f64 * PERIOD, (k + 1) as f64 * PERIOD);
                let p = 1.0 - (-s0 * integral(lambda, t0, t1).0).exp();
                let d = (0..n).filter(|_| rng.uniform() < p).count() as u32;
                before.push(n as f64);
                left.push(d as f64);
                n -= d;
                series.push(n);
            }
            c.add(&before, &left);
            all.push(series);
        }
        (c, all)
    }

    /// The study's least-squares fit of ln(m₁/m₁(0)) on an ensemble's series (zeros dropped).
    fn least_squares(series: &[Vec<u32>]) -> Option<fit::Bilgili> {
        let pts: Vec<(f64, f64)> = series
            .iter()
            .flat_map(|s| {
                s.iter()
                    .enumerate()
                    .skip(1)
                    .filter(|(_, &n)| n > 0)
                    .map(|(k, &n)| (k as f64 * PERIOD, (n as f64 / SPHERES as f64).ln()))
            })
            .collect();
        fit::bilgili(&pts)
    }

    struct Summary {
        bias: f64,
        half_width: f64,
        coverage: f64,
        ls_mean: f64,
        s_cover: f64,
    }

    fn study(s0: f64, lambda: f64, n: usize, seed: u64) -> Summary {
        let mut rng = RunRng::seeded(seed);
        let (mut bias, mut hw, mut cover, mut ls, mut ls_n, mut s_cover) = (0.0, 0.0, 0, 0.0, 0, 0);
        for _ in 0..n {
            let (c, series) = ensemble(s0, lambda, &mut rng);
            let f = bilgili(&c).expect("a fit");
            bias += f.lambda - lambda;
            hw += 0.5 * (f.lambda_ci.1 - f.lambda_ci.0);
            cover += (f.lambda_ci.0 <= lambda && lambda <= f.lambda_ci.1) as usize;
            s_cover += (f.s_init_ci.0 <= s0 && s0 <= f.s_init_ci.1) as usize;
            if let Some(b) = least_squares(&series) {
                ls += b.lambda;
                ls_n += 1;
            }
        }
        let n = n as f64;
        Summary {
            bias: bias / n,
            half_width: hw / n,
            coverage: cover as f64 / n,
            ls_mean: ls / ls_n as f64,
            s_cover: s_cover as f64 / n,
        }
    }

    /// First-order ensembles at the four runs' rates: the likelihood fit's λ is unbiased (bias
    /// within a tenth of its interval's half-width), its interval covers the truth 93–97 % of
    /// the time, and the least-squares fit shows the deceleration it manufactures (the issue's
    /// measurement: −0.160, −0.074, −0.031, +0.004 s⁻¹ at 300–400 ensembles, sd 0.031, 0.013,
    /// 0.009, 0.013; here 600 ensembles, so the means agree within ~4 combined standard errors).
    #[test]
    fn likelihood_is_unbiased_and_covers_where_least_squares_decelerates() {
        for (k, (s1, ls_expected, ls_sd)) in
            [(1.1, -0.160, 0.031), (0.5, -0.074, 0.013), (0.25, -0.031, 0.009), (0.14, 0.004, 0.013)].iter().enumerate()
        {
            let n = 600;
            let s = study(*s1, 0.0, n, 100 + k as u64);
            eprintln!(
                "S1 = {s1}: MLE bias {:+.4} (half-width {:.4}), coverage {:.3}, S coverage {:.3}; LS λ mean {:+.4} (issue {ls_expected})",
                s.bias, s.half_width, s.coverage, s.s_cover, s.ls_mean
            );
            assert!(s.bias.abs() <= 0.1 * s.half_width, "S1 = {s1}: bias {} vs half-width {}", s.bias, s.half_width);
            assert!((0.93..=0.97).contains(&s.coverage), "S1 = {s1}: coverage {}", s.coverage);
            assert!((0.93..=0.97).contains(&s.s_cover), "S1 = {s1}: S₁init coverage {}", s.s_cover);
            let se = ls_sd * (1.0 / n as f64 + 1.0 / 300.0).sqrt();
            assert!((s.ls_mean - ls_expected).abs() <= 4.0 * se, "S1 = {s1}: LS mean {} vs {ls_expected}", s.ls_mean);
        }
    }

    /// Known λ of both signs at the slow rates of runs 3 and 4, where the top size lasts long
    /// enough for the curvature to show (the rate stays positive over the 20 s window).
    #[test]
    fn likelihood_recovers_a_known_lambda_of_either_sign() {
        for (k, (s1, lambda)) in [(0.25, -0.03), (0.25, 0.03), (0.14, -0.02), (0.14, 0.05)].iter().enumerate() {
            let s = study(*s1, *lambda, 600, 200 + k as u64);
            eprintln!(
                "S1 = {s1}, λ = {lambda}: bias {:+.4} (half-width {:.4}), coverage {:.3}",
                s.bias, s.half_width, s.coverage
            );
            assert!(s.bias.abs() <= 0.1 * s.half_width, "bias {} vs half-width {}", s.bias, s.half_width);
            assert!((0.93..=0.97).contains(&s.coverage), "coverage {}", s.coverage);
        }
    }

    /// Where the fit falls short: a decelerating rate at run 2's speed, whose top size is gone
    /// within about 12 strikes, leaves few informative strikes. Measured (600 ensembles): bias
    /// +0.0037 s⁻¹ = 0.18 of the interval's half-width, coverage 0.92. This test pins that
    /// down (so a change shows) and checks that the least-squares fit is still far worse.
    #[test]
    fn fast_depletion_with_deceleration_is_where_the_fit_is_weakest() {
        let (s1, lambda) = (0.5, -0.04);
        let s = study(s1, lambda, 600, 202);
        eprintln!(
            "S1 = {s1}, λ = {lambda}: bias {:+.4} (half-width {:.4}), coverage {:.3}, LS {:+.4}",
            s.bias, s.half_width, s.coverage, s.ls_mean
        );
        assert!(s.bias.abs() <= 0.25 * s.half_width && (0.90..=0.97).contains(&s.coverage));
        assert!((s.ls_mean - lambda).abs() > 5.0 * s.bias.abs(), "LS {} vs MLE bias {}", s.ls_mean, s.bias);
    }

    /// The hazard's integral against a fine midpoint rule of max(0, 1 + λt), and its
    /// λ-derivative against a central difference, across a strike that straddles the zero.
    #[test]
    fn the_hazard_integrates_the_positive_part() {
        for &(lambda, t0, t1) in
            &[(-0.065, 15.0, 15.5), (-0.065, 14.9, 15.6), (-0.065, 16.0, 16.5), (-0.03, 0.0, 0.5), (0.05, 3.0, 3.5)]
        {
            let n = 200_000;
            let h = (t1 - t0) / n as f64;
            let quad: f64 = (0..n).map(|k| (1.0 + lambda * (t0 + (k as f64 + 0.5) * h)).max(0.0) * h).sum();
            let (a, b) = integral(lambda, t0, t1);
            assert!((a - quad).abs() <= 1e-9 * (t1 - t0), "λ {lambda} ({t0}, {t1}]: {a} vs {quad}");
            let e = 1e-7;
            let fd = (integral(lambda + e, t0, t1).0 - integral(lambda - e, t0, t1).0) / (2.0 * e);
            assert!((b - fd).abs() <= 1e-6 * (1.0 + b.abs()), "λ {lambda} ({t0}, {t1}]: dA/dλ {b} vs {fd}");
        }
        assert_eq!(integral(-0.1, 10.0, 10.5), (0.0, 0.0));
    }

    /// Decelerating ensembles whose rate reaches zero inside the 20 s window (the issue's
    /// three cases: zero at 31, 38 and 15 s; the last inside the data): the intervals cover
    /// the true λ and S₁init at least 90 % of the time (the old fit, bounded at λ = −1/t_max,
    /// covered the third 0 times in 25), and a fit whose zero falls inside the data says so.
    #[test]
    fn a_rate_that_reaches_zero_inside_the_window_is_covered() {
        for (k, (s1, lambda)) in [(0.26, -0.032), (0.17, -0.026), (0.47, -0.065)].iter().enumerate() {
            let mut rng = RunRng::seeded(400 + k as u64);
            let n = 300;
            let (mut cover, mut s_cover, mut zero_inside, mut bias) = (0, 0, 0, 0.0);
            for _ in 0..n {
                let (c, _) = ensemble(*s1, *lambda, &mut rng);
                let f = bilgili(&c).expect("a fit");
                cover += (f.lambda_ci.0 <= *lambda && *lambda <= f.lambda_ci.1) as usize;
                s_cover += (f.s_init_ci.0 <= *s1 && *s1 <= f.s_init_ci.1) as usize;
                zero_inside += f.rate_zero.is_some() as usize;
                bias += f.lambda - lambda;
            }
            let (c, sc) = (cover as f64 / n as f64, s_cover as f64 / n as f64);
            eprintln!(
                "S1 = {s1}, λ = {lambda} (zero at {:.0} s): λ coverage {c:.3}, S₁init coverage {sc:.3}, \
                 mean bias {:+.4}, zero inside the data in {zero_inside} of {n}",
                -1.0 / lambda,
                bias / n as f64
            );
            assert!(c >= 0.9, "λ coverage {c}");
            assert!(sc >= 0.9, "S₁init coverage {sc}");
        }
    }

    /// The first-order fit's S₁ and its interval on first-order data.
    #[test]
    fn first_order_rate_is_unbiased_and_covers() {
        for (k, s1) in [1.1, 0.5, 0.25, 0.14].iter().enumerate() {
            let mut rng = RunRng::seeded(300 + k as u64);
            let (mut bias, mut hw, mut cover) = (0.0, 0.0, 0);
            let n = 600;
            for _ in 0..n {
                let (c, _) = ensemble(*s1, 0.0, &mut rng);
                let f = first_order(&c).unwrap();
                bias += f.s_init - s1;
                hw += 0.5 * (f.s_init_ci.1 - f.s_init_ci.0);
                cover += (f.s_init_ci.0 <= *s1 && *s1 <= f.s_init_ci.1) as usize;
            }
            let (bias, hw, cover) = (bias / n as f64, hw / n as f64, cover as f64 / n as f64);
            eprintln!("S1 = {s1}: first-order bias {bias:+.4} (half-width {hw:.4}), coverage {cover:.3}");
            assert!(bias.abs() <= 0.1 * hw && (0.93..=0.97).contains(&cover));
        }
    }

    #[test]
    fn the_likelihood_of_exact_counts_peaks_at_the_truth() {
        // Expected counts (no noise) of a known process: the fit returns it.
        let (s0, lambda) = (0.3, -0.02);
        let mut c = Counts::new(PERIOD);
        let mut n = 1e6;
        let (mut before, mut left) = (Vec::new(), Vec::new());
        for k in 0..30 {
            let (t0, t1) = (k as f64 * PERIOD, (k + 1) as f64 * PERIOD);
            let p = 1.0 - (-s0 * ((t1 - t0) + 0.5 * lambda * (t1 * t1 - t0 * t0))).exp();
            before.push(n);
            left.push(n * p);
            n -= n * p;
        }
        c.add(&before, &left);
        // The plain likelihood peaks at the truth; the fits' penalty moves it by O(1/N).
        let (lambda_hat, _) = golden(-0.5, 0.5, |l| golden(-14.0, 6.0, |u| c.log_likelihood(u.exp(), l)).1);
        let (u_hat, _) = golden(-14.0, 6.0, |u| c.log_likelihood(u.exp(), lambda_hat));
        assert!((u_hat.exp() - s0).abs() < 1e-6 * s0, "{}", u_hat.exp());
        assert!((lambda_hat - lambda).abs() < 1e-6, "{lambda_hat}");
        let f = bilgili(&c).unwrap();
        assert!((f.s_init - s0).abs() < 1e-5 * s0 && (f.lambda - lambda).abs() < 1e-5, "{f:?}");
    }
}
