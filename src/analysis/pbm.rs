//! The batch-grinding population balance (Austin's form) on the sieve classes:
//!
//! `dm_i/dt = −S_i m_i + Σ_{j<i} b_ij S_j m_j`,
//!
//! class 0 the top size, mass leaving the classes as `1 − Σ_i b_ij` of each breakage going to
//! fines. It is linear with constant coefficients: the first-order kinetics the study questions.
//! Integrated with classical RK4 at a step of at most 1e-3 of the fastest class's 1/S, so its
//! error is far below 1e-9 of the mass (tested against closed forms).

/// A PBM: selection rates `s[i]` (1/s) and breakage matrix `b[i][j]` (mass fraction of a broken
/// class-j particle that lands in class i > j).
#[derive(Debug, Clone, PartialEq)]
pub struct Pbm {
    /// Selection rates per class (1/s).
    pub s: Vec<f64>,
    /// Breakage matrix: `b[i][j]`, mass fraction of broken class j landing in class i.
    pub b: Vec<Vec<f64>>,
}

impl Pbm {
    /// dm/dt at m.
    fn rate(&self, m: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(m.len()) {
            let gain: f64 = (0..i).map(|j| self.b[i][j] * self.s[j] * m[j]).sum();
            *o = gain - self.s[i] * m[i];
        }
    }

    /// Class masses at each time of `times` (ascending, from t = 0) starting from `m0`.
    pub fn integrate(&self, m0: &[f64], times: &[f64]) -> Vec<Vec<f64>> {
        let k = m0.len();
        let s_max = self.s.iter().copied().fold(0.0, f64::max);
        let h_max = if s_max > 0.0 { 1e-3 / s_max } else { f64::INFINITY };
        let mut m = m0.to_vec();
        let mut t = 0.0;
        let mut out = Vec::with_capacity(times.len());
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) =
            (vec![0.0; k], vec![0.0; k], vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        for &target in times {
            let span = target - t;
            if span > 0.0 {
                let steps = (span / h_max).ceil().max(1.0) as usize;
                let h = span / steps as f64;
                for _ in 0..steps {
                    self.rate(&m, &mut k1);
                    for i in 0..k {
                        tmp[i] = m[i] + 0.5 * h * k1[i];
                    }
                    self.rate(&tmp, &mut k2);
                    for i in 0..k {
                        tmp[i] = m[i] + 0.5 * h * k2[i];
                    }
                    self.rate(&tmp, &mut k3);
                    for i in 0..k {
                        tmp[i] = m[i] + h * k3[i];
                    }
                    self.rate(&tmp, &mut k4);
                    for i in 0..k {
                        m[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    }
                }
                t = target;
            }
            out.push(m.clone());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_class_decays_first_order() {
        let pbm = Pbm { s: vec![0.8], b: vec![vec![0.0]] };
        let times: Vec<f64> = (0..=20).map(|k| 0.5 * k as f64).collect();
        for (t, m) in times.iter().zip(pbm.integrate(&[2.0], &times)) {
            let exact = 2.0 * (-0.8 * t).exp();
            assert!((m[0] - exact).abs() < 1e-9 * 2.0, "t {t}: {} vs {exact}", m[0]);
        }
    }

    /// Two classes by hand: m₁ = m₁⁰ e^{−S₁t};
    /// m₂ = m₂⁰ e^{−S₂t} + b₂₁ S₁ m₁⁰ (e^{−S₁t} − e^{−S₂t}) / (S₂ − S₁).
    #[test]
    fn two_classes_match_the_hand_solution() {
        let (s1, s2, b21) = (1.1, 0.3, 0.7);
        let (m1, m2) = (1.0, 0.25);
        let pbm = Pbm { s: vec![s1, s2], b: vec![vec![0.0, 0.0], vec![b21, 0.0]] };
        let times: Vec<f64> = (0..=10).map(|k| 0.5 * k as f64).collect();
        for (t, m) in times.iter().zip(pbm.integrate(&[m1, m2], &times)) {
            let e1 = m1 * (-s1 * t).exp();
            let e2 = m2 * (-s2 * t).exp() + b21 * s1 * m1 * ((-s1 * t).exp() - (-s2 * t).exp()) / (s2 - s1);
            assert!((m[0] - e1).abs() < 1e-9, "t {t}");
            assert!((m[1] - e2).abs() < 1e-9, "t {t}: {} vs {e2}", m[1]);
        }
    }
}
