//! `distance`: the sum of the selected objects' distances to a target (Eq. 2).

use super::Term;
use crate::pose::Pose;

/// Eq. 2: `Σ_i ‖p_i − target‖` over the selected objects; the target defaults to the table
/// centre (Eq. 5).
#[derive(Clone, Debug)]
pub struct Distance {
    /// Selected objects.
    pub objects: Vec<usize>,
    /// The point they are drawn to.
    pub target: [f64; 2],
}

impl Term for Distance {
    fn cost(&self, poses: &[Pose]) -> f64 {
        self.objects
            .iter()
            .map(|&i| {
                let (dx, dy) = (poses[i].x - self.target[0], poses[i].y - self.target[1]);
                (dx * dx + dy * dy).sqrt()
            })
            .sum()
    }

    fn add_gradient(&self, poses: &[Pose], scale: f64, grad: &mut [f64]) {
        for &i in &self.objects {
            let (dx, dy) = (poses[i].x - self.target[0], poses[i].y - self.target[1]);
            let d = (dx * dx + dy * dy).sqrt().max(super::SMOOTHING);
            grad[3 * i] += scale * dx / d;
            grad[3 * i + 1] += scale * dy / d;
        }
    }

    fn objects(&self) -> &[usize] {
        &self.objects
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_distances_to_the_target() {
        let poses = [Pose::new(0.3, 0.4, 0.0), Pose::new(1.0, 0.0, 0.0)];
        let t = Distance {
            objects: vec![0, 1],
            target: [0.0, 0.0],
        };
        assert!((t.cost(&poses) - 1.5).abs() < 1e-12);
        let mut g = vec![0.0; 6];
        t.add_gradient(&poses, 2.0, &mut g);
        assert!(
            (g[0] - 1.2).abs() < 1e-12 && (g[1] - 1.6).abs() < 1e-12 && (g[3] - 2.0).abs() < 1e-12
        );
    }
}
