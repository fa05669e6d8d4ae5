//! Planar poses of objects on the table and the displacements primitives cause (Eq. 7–8).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A planar pose (x, y, θ) of an object's origin in the table frame: meters and radians, θ
/// counter-clockwise from +x. θ is not wrapped, so a pose remembers how far it has turned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position along the table's x axis (m).
    pub x: f64,
    /// Position along the table's y axis (m).
    pub y: f64,
    /// Orientation (rad).
    pub theta: f64,
}

/// A displacement (dx, dy, dθ) in an object's own frame at the start of a push (Eq. 8): what
/// the planner's models predict and what the sim's camera reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Displacement {
    /// Along the object's own x axis (m).
    pub dx: f64,
    /// Along the object's own y axis (m).
    pub dy: f64,
    /// Turn (rad), counter-clockwise positive.
    pub dtheta: f64,
}

impl Pose {
    /// A pose from its components.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The pose reached by displacing this one by `d` given in this pose's own frame: the
    /// forward model of Eq. 7, `pose ∘ d`.
    #[inline]
    pub fn compose(&self, d: &Displacement) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose {
            x: self.x + c * d.dx - s * d.dy,
            y: self.y + s * d.dx + c * d.dy,
            theta: self.theta + d.dtheta,
        }
    }

    /// The displacement, in this pose's own frame, that leads to `to` (the inverse of
    /// [`Pose::compose`]; what the learner observes, Eq. 8).
    #[inline]
    pub fn displacement_to(&self, to: &Pose) -> Displacement {
        let (s, c) = self.theta.sin_cos();
        let (wx, wy) = (to.x - self.x, to.y - self.y);
        Displacement {
            dx: c * wx + s * wy,
            dy: -s * wx + c * wy,
            dtheta: wrap_angle(to.theta - self.theta),
        }
    }

    /// A point given in this pose's own frame, in the table frame.
    #[inline]
    pub fn to_world(&self, local: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [
            self.x + c * local[0] - s * local[1],
            self.y + s * local[0] + c * local[1],
        ]
    }

    /// A direction given in this pose's own frame, in the table frame.
    #[inline]
    pub fn rotate(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// The pose a fraction `t` ∈ [0, 1] of the way to `to`, interpolating x, y and θ linearly:
    /// the motion assumed along one push.
    #[inline]
    pub fn lerp(&self, to: &Pose, t: f64) -> Pose {
        Pose {
            x: self.x + (to.x - self.x) * t,
            y: self.y + (to.y - self.y) * t,
            theta: self.theta + (to.theta - self.theta) * t,
        }
    }

    /// Euclidean distance between the positions of two poses.
    #[inline]
    pub fn distance(&self, other: &Pose) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// True when every component is a finite number.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// An angle wrapped to [−π, π).
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    // Most angles the planner wraps are differences already within a turn or two: those skip
    // the floating-point remainder, which is slow.
    let range = -PI..PI;
    if range.contains(&a) {
        return a;
    }
    let once = if a < 0.0 { a + 2.0 * PI } else { a - 2.0 * PI };
    if range.contains(&once) {
        once
    } else {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn compose_rotates_the_displacement_into_the_world_frame() {
        let p = Pose::new(1.0, 2.0, PI / 2.0);
        let q = p.compose(&Displacement {
            dx: 0.1,
            dy: 0.0,
            dtheta: 0.2,
        });
        assert!(close(q.x, 1.0) && close(q.y, 2.1) && close(q.theta, PI / 2.0 + 0.2));
        let r = p.compose(&Displacement {
            dx: 0.0,
            dy: 0.1,
            dtheta: 0.0,
        });
        assert!(close(r.x, 0.9) && close(r.y, 2.0));
    }

    #[test]
    fn displacement_to_inverts_compose() {
        let p = Pose::new(0.3, -0.2, 2.5);
        let d = Displacement {
            dx: 0.04,
            dy: -0.01,
            dtheta: 0.14,
        };
        let back = p.displacement_to(&p.compose(&d));
        assert!(close(back.dx, d.dx) && close(back.dy, d.dy) && close(back.dtheta, d.dtheta));
    }

    #[test]
    fn wrap_angle_lands_in_half_open_range() {
        assert!(close(wrap_angle(3.0 * PI), -PI));
        assert!(close(wrap_angle(-0.5), -0.5));
        assert!(close(wrap_angle(2.0 * PI + 0.25), 0.25));
    }

    #[test]
    fn the_quick_wrap_agrees_with_the_remainder_everywhere() {
        let slow = |a: f64| (a + PI).rem_euclid(2.0 * PI) - PI;
        let edges = [
            PI,
            -PI,
            3.0 * PI,
            -3.0 * PI,
            PI.next_up(),
            (-PI).next_down(),
        ];
        let sweep = (-4000..=4000).map(|k| f64::from(k) * 0.0079);
        for a in edges.into_iter().chain(sweep) {
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w), "{a} wraps to {w}");
            let d = (w - slow(a)).abs();
            assert!(
                d < 1e-12 || (d - 2.0 * PI).abs() < 1e-12,
                "{a}: {w} vs {}",
                slow(a)
            );
        }
    }
}
