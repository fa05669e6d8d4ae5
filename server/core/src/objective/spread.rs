//! `spread`: minus the sum of pairwise distances of the selected objects (Eq. 1).

use super::Term;
use crate::pose::Pose;
use crate::tolerance::COST_EPS;

/// Eq. 1: `−Σ_{i<j} ‖p_i − p_j‖` over unordered pairs of the selected objects. Minimising it
/// pushes them apart.
#[derive(Clone, Debug)]
pub struct Spread {
    /// Selected objects.
    pub objects: Vec<usize>,
}

impl Term for Spread {
    fn cost(&self, poses: &[Pose]) -> f64 {
        let mut sum = 0.0;
        for (k, &i) in self.objects.iter().enumerate() {
            for &j in &self.objects[k + 1..] {
                sum += crate::metric::planar_distance(&poses[i], &poses[j]);
            }
        }
        -sum
    }

    fn add_gradient(&self, poses: &[Pose], scale: f64, grad: &mut [f64]) {
        for (k, &i) in self.objects.iter().enumerate() {
            for &j in &self.objects[k + 1..] {
                let (dx, dy) = (poses[i].x - poses[j].x, poses[i].y - poses[j].y);
                let d = (dx * dx + dy * dy).sqrt();
                if d > COST_EPS {
                    let (gx, gy) = (-scale * dx / d, -scale * dy / d);
                    grad[3 * i] += gx;
                    grad[3 * i + 1] += gy;
                    grad[3 * j] -= gx;
                    grad[3 * j + 1] -= gy;
                }
            }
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
    fn three_objects_on_a_right_triangle() {
        let poses = [
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(0.3, 0.0, 1.0),
            Pose::new(0.0, 0.4, 2.0),
        ];
        let t = Spread {
            objects: vec![0, 1, 2],
        };
        // 0.3 + 0.4 + 0.5, each unordered pair once.
        assert!((t.cost(&poses) + 1.2).abs() < 1e-12);
        let mut g = vec![0.0; 9];
        t.add_gradient(&poses, 1.0, &mut g);
        // Object 0 is pulled toward −x by object 1 and toward −y by object 2.
        assert!((g[0] - 1.0).abs() < 1e-12 && (g[1] - 1.0).abs() < 1e-12 && g[2] == 0.0);
    }
}
