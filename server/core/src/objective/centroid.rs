//! `centroid`: the distance from the selected objects' mean position to a target.

use super::Term;
use crate::pose::Pose;

/// `‖(1/n) Σ_i p_i − target‖` over the n selected objects; the target defaults to the table
/// centre (Eq. 5). The paper's "Clean" experiment centres a group this way.
#[derive(Clone, Debug)]
pub struct Centroid {
    /// Selected objects.
    pub objects: Vec<usize>,
    /// The point their centroid is drawn to.
    pub target: [f64; 2],
}

impl Centroid {
    fn offset(&self, poses: &[Pose]) -> [f64; 2] {
        let n = self.objects.len() as f64;
        let (sx, sy) = self.objects.iter().fold((0.0, 0.0), |(sx, sy), &i| {
            (sx + poses[i].x, sy + poses[i].y)
        });
        [sx / n - self.target[0], sy / n - self.target[1]]
    }
}

impl Term for Centroid {
    fn cost(&self, poses: &[Pose]) -> f64 {
        let [dx, dy] = self.offset(poses);
        (dx * dx + dy * dy).sqrt()
    }

    fn add_gradient(&self, poses: &[Pose], scale: f64, grad: &mut [f64]) {
        let [dx, dy] = self.offset(poses);
        let d = (dx * dx + dy * dy).sqrt().max(super::SMOOTHING);
        let n = self.objects.len() as f64;
        for &i in &self.objects {
            grad[3 * i] += scale * dx / (d * n);
            grad[3 * i + 1] += scale * dy / (d * n);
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
    fn distance_of_the_mean() {
        let poses = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.6, 0.8, 0.0)];
        let t = Centroid {
            objects: vec![0, 1],
            target: [0.0, 0.0],
        };
        assert!((t.cost(&poses) - 0.5).abs() < 1e-12);
        let mut g = vec![0.0; 6];
        t.add_gradient(&poses, 1.0, &mut g);
        assert!((g[0] - 0.3).abs() < 1e-12 && (g[4] - 0.4).abs() < 1e-12);
    }
}
