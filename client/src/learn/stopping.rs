//! When to stop pushing one (object, primitive) pair: the standard error of the mean.

use super::welford::RunningGaussian;

/// Stop once the standard error of the mean of every component is under its threshold, with
/// at least `min_samples` and at most `max_samples` pushes. (The paper's literal rule — sample
/// variance below 0.4 — never stops when the true spread is larger, and says nothing about
/// how well the mean is known.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoppingRule {
    /// Threshold on the standard error of dx and dy (m).
    pub position_sem: f64,
    /// Threshold on the standard error of dθ (rad).
    pub angle_sem: f64,
    /// Fewest pushes.
    pub min_samples: u64,
    /// Most pushes.
    pub max_samples: u64,
}

impl Default for StoppingRule {
    fn default() -> Self {
        StoppingRule {
            position_sem: 0.001,
            angle_sem: 0.005,
            min_samples: 5,
            max_samples: 40,
        }
    }
}

impl StoppingRule {
    /// True when `g` is known well enough, or has used its pushes.
    pub fn done(&self, g: &RunningGaussian) -> bool {
        let n = g.count();
        if n >= self.max_samples {
            return true;
        }
        if n < self.min_samples {
            return false;
        }
        let sem = g.standard_error();
        sem[0] < self.position_sem && sem[1] < self.position_sem && sem[2] < self.angle_sem
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn stops_on_a_noisy_source_once_the_mean_is_known() {
        let rule = StoppingRule::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut g = RunningGaussian::new();
        while !rule.done(&g) {
            // Noise of 3 mm and 0.01 rad: the mean is known to 1 mm after about 9 pushes.
            g.push([
                0.04 + 0.003 * (rng.random::<f64>() - 0.5) * 3.46,
                0.003 * (rng.random::<f64>() - 0.5) * 3.46,
                0.01 * (rng.random::<f64>() - 0.5) * 3.46,
            ]);
        }
        assert!(
            g.count() >= rule.min_samples && g.count() < rule.max_samples,
            "stopped after {}",
            g.count()
        );
        assert!(g.standard_error()[0] < 0.001);
    }

    #[test]
    fn respects_the_caps() {
        let rule = StoppingRule::default();
        let mut exact = RunningGaussian::new();
        for _ in 0..4 {
            exact.push([0.04, 0.0, 0.0]);
        }
        assert!(!rule.done(&exact), "fewer than min_samples never stops");
        exact.push([0.04, 0.0, 0.0]);
        assert!(rule.done(&exact), "no spread stops at min_samples");
        let mut wild = RunningGaussian::new();
        for i in 0..40 {
            wild.push([if i % 2 == 0 { 0.5 } else { -0.5 }, 0.0, 0.0]);
            assert_eq!(
                rule.done(&wild),
                i == 39,
                "a wide source stops only at max_samples"
            );
        }
    }
}
