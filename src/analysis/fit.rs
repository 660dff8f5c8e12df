//! Breakage-kinetics fits (README, "Analysis") on the top-size series `y(t) = ln(m₁(t)/m₁(0))`.
//!
//! * First order: `y = −S₁ t`, least squares through the origin over the early part.
//! * Bilgili–Scarlett (time-dependent): `m₁(t) = m₁(0) exp[−S₁init t (1 + λt/2)]`, i.e.
//!   `y = −a t − b t²` with `S₁init = a`, `λ = 2b/a`; linear least squares in (t, t²)
//!   through the origin, standard errors from the residual variance, λ's by the delta method.
//! * Ensembles over seeds: the fit of the pooled points, and a 95 % interval from a bootstrap
//!   over seeds (see [`bootstrap`]).

use crate::state::RunRng;

/// A through-origin fit `y = −S t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrder {
    /// S (1/s).
    pub s: f64,
    /// Its standard error (1/s); NaN with fewer than 2 points.
    pub se: f64,
    /// Points used.
    pub points: usize,
}

/// A Bilgili–Scarlett fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bilgili {
    /// S₁init = a (1/s).
    pub s_init: f64,
    /// Standard error of `s_init` (1/s).
    pub s_init_se: f64,
    /// λ = 2b/a (1/s).
    pub lambda: f64,
    /// Standard error of `lambda` (1/s).
    pub lambda_se: f64,
    /// Uncentred R² = 1 − RSS/Σy² (the model has no intercept).
    pub r2: f64,
    /// Points fitted.
    pub points: usize,
}

/// The early, straight part used by the first-order fit: the first third of the usable
/// points, at least 2 (documented rule; the study fits "the early, linear part").
pub fn early_points(n: usize) -> usize {
    n.div_ceil(3).max(2).min(n)
}

/// Least squares `y = −S t` through the origin over `(t, y)`.
pub fn first_order(points: &[(f64, f64)]) -> Option<FirstOrder> {
    if points.is_empty() {
        return None;
    }
    let stt: f64 = points.iter().map(|(t, _)| t * t).sum();
    let sty: f64 = points.iter().map(|(t, y)| t * y).sum();
    if stt <= 0.0 {
        return None;
    }
    let s = -sty / stt;
    let n = points.len();
    let se = if n >= 2 {
        let rss: f64 = points.iter().map(|(t, y)| (y + s * t).powi(2)).sum();
        (rss / (n - 1) as f64 / stt).sqrt()
    } else {
        f64::NAN
    };
    Some(FirstOrder { s, se, points: n })
}

/// Least squares `y = −a t − b t²` over `(t, y)`; needs 3 points or more and a non-zero a.
pub fn bilgili(points: &[(f64, f64)]) -> Option<Bilgili> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    // Normal equations for y = c1 t + c2 t² (c1 = −a, c2 = −b).
    let (mut s2, mut s3, mut s4, mut sy1, mut sy2, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for &(t, y) in points {
        s2 += t * t;
        s3 += t * t * t;
        s4 += t * t * t * t;
        sy1 += t * y;
        sy2 += t * t * y;
        syy += y * y;
    }
    let det = s2 * s4 - s3 * s3;
    if det.abs() <= 1e-12 * s2 * s4 || syy == 0.0 {
        return None;
    }
    let c1 = (sy1 * s4 - sy2 * s3) / det;
    let c2 = (s2 * sy2 - s3 * sy1) / det;
    let (a, b) = (-c1, -c2);
    if a == 0.0 {
        return None;
    }
    let rss: f64 = points.iter().map(|&(t, y)| (y - c1 * t - c2 * t * t).powi(2)).sum();
    let sigma2 = rss / (n - 2) as f64;
    // Covariance of (c1, c2) = σ² (XᵀX)⁻¹; (a, b) have the same.
    let (v11, v22, v12) = (sigma2 * s4 / det, sigma2 * s2 / det, -sigma2 * s3 / det);
    let lambda = 2.0 * b / a;
    let (da, db) = (-2.0 * b / (a * a), 2.0 / a);
    let var_l = da * da * v11 + db * db * v22 + 2.0 * da * db * v12;
    Some(Bilgili {
        s_init: a,
        s_init_se: v11.max(0.0).sqrt(),
        lambda,
        lambda_se: var_l.max(0.0).sqrt(),
        r2: 1.0 - rss / syy,
        points: n,
    })
}

/// Two-sided 97.5 % quantile of Student's t with `df` degrees of freedom (df ≥ 1).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

/// A 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Bootstrap standard error (before the small-sample factor).
    pub se: f64,
}

/// Bootstrap resamples of the seeds.
pub const BOOTSTRAP: usize = 2000;

/// Bootstrap over seeds: `estimate(sample)` is recomputed on [`BOOTSTRAP`] resamples (with
/// replacement) of the `n` seeds. The interval is `θ̂ ± t₀.₉₇₅(n−1) · SE*·√(n/(n−1))`, with SE*
/// the standard deviation of the resampled estimates: the bootstrap variance of a mean-like
/// statistic is too small by (n−1)/n, and with few seeds (4–8) a t quantile instead of 1.96
/// keeps the coverage near 95 % (checked on synthetic ensembles in the tests). Resamples
/// where the estimate fails are skipped. `None` with fewer than 2 seeds or usable resamples.
pub fn bootstrap(n: usize, theta: f64, seed: u64, estimate: impl Fn(&[usize]) -> Option<f64>) -> Option<Interval> {
    if n < 2 || !theta.is_finite() {
        return None;
    }
    let mut rng = RunRng::seeded(seed);
    let mut values = Vec::with_capacity(BOOTSTRAP);
    let mut sample = vec![0usize; n];
    for _ in 0..BOOTSTRAP {
        for s in sample.iter_mut() {
            *s = ((rng.uniform() * n as f64) as usize).min(n - 1);
        }
        if let Some(v) = estimate(&sample).filter(|v| v.is_finite()) {
            values.push(v);
        }
    }
    if values.len() < 2 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (values.len() - 1) as f64;
    let se = var.sqrt();
    let half = t975(n - 1) * se * (n as f64 / (n - 1) as f64).sqrt();
    Some(Interval { lo: theta - half, hi: theta + half, se })
}

/// An exponential fit `y = A exp(B x)` by least squares on ln|y| (all y of one sign; the sign
/// is kept in A). Returns (A, B, R² of the log fit).
pub fn exponential(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if points.len() < 2 {
        return None;
    }
    let sign = points[0].1.signum();
    if sign == 0.0 || points.iter().any(|&(_, y)| y.signum() != sign || !y.is_finite()) {
        return None;
    }
    let n = points.len() as f64;
    let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
    let ls: Vec<f64> = points.iter().map(|p| p.1.abs().ln()).collect();
    let (mx, ml) = (xs.iter().sum::<f64>() / n, ls.iter().sum::<f64>() / n);
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sxl: f64 = xs.iter().zip(&ls).map(|(x, l)| (x - mx) * (l - ml)).sum();
    let b = sxl / sxx;
    let c = ml - b * mx;
    let sll: f64 = ls.iter().map(|l| (l - ml).powi(2)).sum();
    let rss: f64 = xs.iter().zip(&ls).map(|(x, l)| (l - c - b * x).powi(2)).sum();
    let r2 = if sll > 0.0 { 1.0 - rss / sll } else { 1.0 };
    Some((sign * c.exp(), b, r2))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = −a t − b t² sampled at t = 0.5 … 5 s.
    fn series(a: f64, lambda: f64, noise: &mut impl FnMut() -> f64) -> Vec<(f64, f64)> {
        let b = 0.5 * a * lambda;
        (1..=10).map(|k| 0.5 * k as f64).map(|t| (t, -a * t - b * t * t + noise())).collect()
    }

    /// A normal deviate (Box–Muller) from the run RNG.
    fn normal(rng: &mut RunRng) -> f64 {
        let (u1, u2) = (1.0 - rng.uniform(), rng.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    #[test]
    fn exact_series_are_recovered() {
        for (a, lambda) in [(0.4, -0.1), (1.1, -0.3), (0.17, 0.05)] {
            let pts = series(a, lambda, &mut || 0.0);
            let f = bilgili(&pts).unwrap();
            assert!((f.s_init - a).abs() < 1e-12 * a, "{f:?}");
            assert!((f.lambda - lambda).abs() < 1e-10, "{f:?}");
            assert!((f.r2 - 1.0).abs() < 1e-12);
            assert!(f.s_init_se < 1e-10 && f.lambda_se < 1e-9);
            // First order on a straight series is exact.
            let line: Vec<(f64, f64)> = pts.iter().map(|&(t, _)| (t, -a * t)).collect();
            assert!((first_order(&line).unwrap().s - a).abs() < 1e-12);
        }
    }

    #[test]
    fn noisy_series_are_recovered_within_their_standard_errors() {
        // σ = 0.02 on y: the fit's own standard errors must cover the truth (|z| < 4 always,
        // |z| < 2 in most of 200 trials).
        let mut rng = RunRng::seeded(3);
        let (a, lambda) = (0.6, -0.15);
        let mut within2 = 0;
        for _ in 0..200 {
            let pts = series(a, lambda, &mut || 0.02 * normal(&mut rng));
            let f = bilgili(&pts).unwrap();
            let (za, zl) = ((f.s_init - a) / f.s_init_se, (f.lambda - lambda) / f.lambda_se);
            assert!(za.abs() < 5.0 && zl.abs() < 5.0, "{f:?}");
            within2 += (za.abs() < 2.0 && zl.abs() < 2.0) as usize;
        }
        assert!(within2 > 160, "{within2} of 200");
    }

    /// Over 200 synthetic ensembles of 8 seeds each (per-seed S₁init and λ scattered around the
    /// truth, as bed seeds do, plus measurement noise), the bootstrap interval of the pooled fit
    /// covers the true value 91–98 % of the time.
    #[test]
    fn bootstrap_interval_coverage() {
        let mut rng = RunRng::seeded(11);
        let (a, lambda) = (0.8, -0.2);
        let (mut cover_a, mut cover_l) = (0, 0);
        const ENSEMBLES: usize = 200;
        for e in 0..ENSEMBLES {
            let seeds: Vec<Vec<(f64, f64)>> = (0..8)
                .map(|_| {
                    let (sa, sl) = (a * (1.0 + 0.1 * normal(&mut rng)), lambda + 0.03 * normal(&mut rng));
                    series(sa, sl, &mut || 0.01 * normal(&mut rng))
                })
                .collect();
            let pooled = |idx: &[usize]| -> Vec<(f64, f64)> { idx.iter().flat_map(|&s| seeds[s].clone()).collect() };
            let all: Vec<usize> = (0..8).collect();
            let fit = bilgili(&pooled(&all)).unwrap();
            let ia = bootstrap(8, fit.s_init, e as u64, |idx| bilgili(&pooled(idx)).map(|f| f.s_init)).unwrap();
            let il = bootstrap(8, fit.lambda, e as u64, |idx| bilgili(&pooled(idx)).map(|f| f.lambda)).unwrap();
            cover_a += (ia.lo <= a && a <= ia.hi) as usize;
            cover_l += (il.lo <= lambda && lambda <= il.hi) as usize;
        }
        let (ca, cl) = (cover_a as f64 / ENSEMBLES as f64, cover_l as f64 / ENSEMBLES as f64);
        eprintln!("coverage: S1init {ca:.3}, lambda {cl:.3}");
        assert!((0.91..=0.98).contains(&ca), "S1init coverage {ca}");
        assert!((0.91..=0.98).contains(&cl), "lambda coverage {cl}");
    }

    #[test]
    fn exponential_fit_keeps_the_sign() {
        let pts: Vec<(f64, f64)> = [10.0f64, 30.0, 60.0].iter().map(|&x| (x, -0.02 * (0.03 * x).exp())).collect();
        let (a, b, r2) = exponential(&pts).unwrap();
        assert!((a + 0.02).abs() < 1e-12 && (b - 0.03).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        assert!(exponential(&[(1.0, 1.0), (2.0, -1.0)]).is_none());
    }

    #[test]
    fn degenerate_inputs_give_no_fit() {
        assert!(bilgili(&[(0.5, -0.1), (1.0, -0.2)]).is_none());
        assert!(bilgili(&[(0.5, 0.0), (1.0, 0.0), (1.5, 0.0)]).is_none());
        assert!(first_order(&[]).is_none());
        assert_eq!(early_points(10), 4);
        assert_eq!(early_points(3), 2);
        assert_eq!(early_points(1), 1);
    }
}
