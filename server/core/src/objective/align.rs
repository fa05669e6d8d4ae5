//! `align`: the selected objects' angles to the nearest multiple of a period (Eq. 3).

use super::Term;
use crate::pose::Pose;

/// Eq. 3 read as a wrapped distance: `Σ_i min(m_i, period − m_i)` with `m_i = θ_i mod period`.
/// The paper's `|mod(θ, π/2)|` jumps to π/2 just short of square; this does not.
#[derive(Clone, Debug)]
pub struct Align {
    /// Selected objects.
    pub objects: Vec<usize>,
    /// The angle whose multiples count as aligned (default π/2: square to the table).
    pub period: f64,
}

impl Align {
    /// The wrapped angle of `theta` to the nearest multiple of the period, and the sign of its
    /// derivative.
    fn misalignment(&self, theta: f64) -> (f64, f64) {
        let m = theta.rem_euclid(self.period);
        if m <= self.period - m {
            (m, 1.0)
        } else {
            (self.period - m, -1.0)
        }
    }
}

impl Term for Align {
    fn cost(&self, poses: &[Pose]) -> f64 {
        self.objects
            .iter()
            .map(|&i| self.misalignment(poses[i].theta).0)
            .sum()
    }

    fn add_gradient(&self, poses: &[Pose], scale: f64, grad: &mut [f64]) {
        for &i in &self.objects {
            let (m, sign) = self.misalignment(poses[i].theta);
            grad[3 * i + 2] += scale * sign * (m / super::SMOOTHING).min(1.0);
        }
    }

    fn objects(&self) -> &[usize] {
        &self.objects
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn cost(theta: f64) -> f64 {
        Align {
            objects: vec![0],
            period: FRAC_PI_2,
        }
        .cost(&[Pose::new(0.0, 0.0, theta)])
    }

    #[test]
    fn wraps_to_the_nearest_multiple() {
        assert!(cost(0.0).abs() < 1e-12);
        assert!((cost(0.1) - 0.1).abs() < 1e-12);
        // Just short of square costs little, where the paper's |mod| would give almost π/2.
        assert!((cost(FRAC_PI_2 - 0.05) - 0.05).abs() < 1e-12);
        assert!((cost(-0.05) - 0.05).abs() < 1e-12);
        assert!((cost(FRAC_PI_2 / 2.0) - FRAC_PI_2 / 2.0).abs() < 1e-12);
        assert!((cost(7.0 * FRAC_PI_2 + 0.2) - 0.2).abs() < 1e-9);
    }

    #[test]
    fn gradient_points_away_from_the_nearest_multiple() {
        let t = Align {
            objects: vec![0],
            period: FRAC_PI_2,
        };
        let mut g = vec![0.0; 3];
        t.add_gradient(&[Pose::new(0.0, 0.0, -0.05)], 0.5, &mut g);
        assert_eq!(g[2], -0.5);
    }
}
