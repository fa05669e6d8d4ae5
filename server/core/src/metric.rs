//! The distance ρ between joint configurations (Eq. 11).

use crate::pose::{Pose, wrap_angle};
use crate::scene::Scene;

/// Default weight of position error (per meter) in ρ.
pub const DEFAULT_POSITION_WEIGHT: f64 = 1.0;
/// Default weight of orientation error (per radian) in ρ: the paper weights orientation 40:1
/// over position.
pub const DEFAULT_ORIENTATION_WEIGHT: f64 = 40.0;

/// The Euclidean distance between the positions of two poses — `sqrt` of the squares, which
/// is several times faster than `hypot` and as exact at table scale.
#[inline]
pub fn planar_distance(a: &Pose, b: &Pose) -> f64 {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    (dx * dx + dy * dy).sqrt()
}

/// True when the positions of two poses are closer than `r`.
#[inline]
pub fn within(a: &Pose, b: &Pose, r: f64) -> bool {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    dx * dx + dy * dy < r * r
}

/// ρ of Eq. 11: `Σ_i w_p ‖p_i − p'_i‖ + w_θ,i |wrap(θ_i − θ'_i)|`, summed over objects. Disks
/// are rotationally symmetric, so their orientation carries no weight: sampling it would only
/// send the tree turning plates for nothing.
#[derive(Clone, Debug)]
pub struct Metric {
    position: f64,
    orientation: Vec<f64>,
}

impl Metric {
    /// ρ for the objects of `scene` with these weights.
    pub fn new(scene: &Scene, position_weight: f64, orientation_weight: f64) -> Self {
        let orientation = scene
            .objects
            .iter()
            .map(|o| {
                if o.shape.is_rotationally_symmetric() {
                    0.0
                } else {
                    orientation_weight
                }
            })
            .collect();
        Metric {
            position: position_weight,
            orientation,
        }
    }

    /// The contribution of object `i` at poses `a` and `b`.
    #[inline]
    pub fn object(&self, i: usize, a: &Pose, b: &Pose) -> f64 {
        let turn = if self.orientation[i] > 0.0 {
            self.orientation[i] * wrap_angle(a.theta - b.theta).abs()
        } else {
            0.0
        };
        self.position * planar_distance(a, b) + turn
    }

    /// ρ between two configurations.
    pub fn distance(&self, a: &[Pose], b: &[Pose]) -> f64 {
        a.iter()
            .zip(b)
            .enumerate()
            .map(|(i, (p, q))| self.object(i, p, q))
            .sum()
    }

    /// The weight of position error, per metre.
    pub fn position_weight(&self) -> f64 {
        self.position
    }

    /// The weight of object `i`'s orientation error, per radian (0 for a disk).
    pub fn orientation_weight(&self, i: usize) -> f64 {
        self.orientation[i]
    }

    /// Whether object `i`'s orientation counts.
    pub fn counts_orientation(&self, i: usize) -> bool {
        self.orientation[i] > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::Shape;

    #[test]
    fn weighs_orientation_except_for_disks() {
        let scene = Scene::on_unit_table(&[
            (
                "b",
                Shape::Box {
                    length: 0.2,
                    width: 0.1,
                },
            ),
            ("d", Shape::Disk { radius: 0.1 }),
        ]);
        let m = Metric::new(&scene, 1.0, 40.0);
        let a = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, 0.0, 0.0)];
        let b = [Pose::new(0.3, 0.4, 0.1), Pose::new(0.0, 0.1, 3.0)];
        assert!((m.distance(&a, &b) - (0.5 + 4.0 + 0.1)).abs() < 1e-12);
        // The wrapped difference: 2π − 0.1 counts as 0.1.
        let c = [Pose::new(0.0, 0.0, 2.0 * std::f64::consts::PI - 0.1), a[1]];
        assert!((m.distance(&a, &c) - 4.0).abs() < 1e-9);
    }
}
