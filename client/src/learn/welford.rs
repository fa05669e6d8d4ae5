//! A running Gaussian over displacements (dx, dy, dθ), updated one push at a time with
//! Welford's algorithm (Eq. 9–10).

/// Mean and full covariance of the displacements seen so far.
///
/// Eq. 9 (mean) is `μ_n = μ_{n−1} + (x_n − μ_{n−1}) / n`; Eq. 10 accumulates
/// `M_n = M_{n−1} + (x_n − μ_{n−1})(x_n − μ_n)ᵀ`, and the sample covariance is `M_n / (n − 1)` —
/// the paper's printed Eq. 9 divides by n where the unbiased estimate needs n − 1.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunningGaussian {
    n: u64,
    mean: [f64; 3],
    m2: [[f64; 3]; 3],
}

impl RunningGaussian {
    /// No samples yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one observed displacement.
    pub fn push(&mut self, x: [f64; 3]) {
        self.n += 1;
        let n = self.n as f64;
        let before: [f64; 3] = std::array::from_fn(|k| x[k] - self.mean[k]);
        for (m, b) in self.mean.iter_mut().zip(&before) {
            *m += b / n;
        }
        let after: [f64; 3] = std::array::from_fn(|k| x[k] - self.mean[k]);
        for (row, b) in self.m2.iter_mut().zip(&before) {
            for (cell, a) in row.iter_mut().zip(&after) {
                *cell += b * a;
            }
        }
    }

    /// Samples so far.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The mean μ.
    pub fn mean(&self) -> [f64; 3] {
        self.mean
    }

    /// The unbiased sample covariance (zero with fewer than two samples).
    pub fn covariance(&self) -> [[f64; 3]; 3] {
        if self.n < 2 {
            return [[0.0; 3]; 3];
        }
        let d = (self.n - 1) as f64;
        std::array::from_fn(|i| std::array::from_fn(|j| self.m2[i][j] / d))
    }

    /// The standard error of the mean of each component, `sqrt(Σ_kk / n)`; infinite with
    /// fewer than two samples.
    pub fn standard_error(&self) -> [f64; 3] {
        if self.n < 2 {
            return [f64::INFINITY; 3];
        }
        let c = self.covariance();
        std::array::from_fn(|k| (c[k][k] / self.n as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_a_two_pass_computation() {
        let xs: Vec<[f64; 3]> = (0..50)
            .map(|i| {
                let t = i as f64;
                [
                    0.04 + 0.003 * (t * 1.3).sin(),
                    0.001 * (t * 0.7).cos() + 0.0005 * t / 50.0,
                    0.02 * (t * 2.1).sin(),
                ]
            })
            .collect();
        let mut g = RunningGaussian::new();
        xs.iter().for_each(|x| g.push(*x));
        let n = xs.len() as f64;
        let mean: [f64; 3] = std::array::from_fn(|k| xs.iter().map(|x| x[k]).sum::<f64>() / n);
        for (got, want) in g.mean().iter().zip(&mean) {
            assert!((got - want).abs() < 1e-15);
        }
        let cov = g.covariance();
        for i in 0..3 {
            for j in 0..3 {
                let two_pass = xs
                    .iter()
                    .map(|x| (x[i] - mean[i]) * (x[j] - mean[j]))
                    .sum::<f64>()
                    / (n - 1.0);
                assert!((cov[i][j] - two_pass).abs() < 1e-15, "cov[{i}][{j}]");
            }
        }
        assert!((g.standard_error()[0] - (cov[0][0] / n).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn one_sample_has_no_spread_yet() {
        let mut g = RunningGaussian::new();
        g.push([1.0, 2.0, 3.0]);
        assert_eq!(g.mean(), [1.0, 2.0, 3.0]);
        assert_eq!(g.covariance(), [[0.0; 3]; 3]);
        assert!(g.standard_error()[0].is_infinite());
    }
}
