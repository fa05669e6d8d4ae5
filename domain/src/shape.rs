//! Footprints of objects on the table, in their own frames.

use crate::pose::Pose;
use serde::{Deserialize, Serialize};

/// The footprint of an object in its own frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// A disk of this radius centred on the origin (simulated as an upright cylinder).
    Disk {
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle centred on the origin, `length` along the object's x axis (simulated as a
    /// box).
    Box {
        /// Extent along the object's x axis (m).
        length: f64,
        /// Extent along the object's y axis (m).
        width: f64,
    },
    /// A polygon outline in the object's frame, not necessarily centred on its origin. The
    /// planner collides with its convex hull; the sim decomposes a concave outline into convex
    /// pieces.
    Polygon {
        /// Outline points (m).
        points: Vec<[f64; 2]>,
    },
}

impl Shape {
    /// The bounding box in the object's own frame, `(min, max)` corners: the box the
    /// primitives' contact points are defined on (Fig. 5).
    pub fn bounding_box(&self) -> ([f64; 2], [f64; 2]) {
        match self {
            Shape::Disk { radius } => ([-radius, -radius], [*radius, *radius]),
            Shape::Box { length, width } => {
                ([-length / 2.0, -width / 2.0], [length / 2.0, width / 2.0])
            }
            Shape::Polygon { points } => points.iter().fold(
                ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
                |(lo, hi), p| {
                    (
                        [lo[0].min(p[0]), lo[1].min(p[1])],
                        [hi[0].max(p[0]), hi[1].max(p[1])],
                    )
                },
            ),
        }
    }

    /// Half-extents of the smallest origin-centred box holding the footprint.
    #[inline]
    pub fn half_extents(&self) -> [f64; 2] {
        let (lo, hi) = self.bounding_box();
        [lo[0].abs().max(hi[0].abs()), lo[1].abs().max(hi[1].abs())]
    }

    /// Radius of the smallest origin-centred disk holding the footprint.
    pub fn bounding_radius(&self) -> f64 {
        match self {
            Shape::Disk { radius } => *radius,
            Shape::Box { length, width } => (length / 2.0).hypot(width / 2.0),
            Shape::Polygon { points } => {
                points.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max)
            }
        }
    }

    /// True for footprints that look the same at every orientation (disks): their orientation
    /// carries no cost and no metric error.
    pub fn is_rotationally_symmetric(&self) -> bool {
        matches!(self, Shape::Disk { .. })
    }

    /// The footprint's axis-aligned bounding box at `pose`: `[x_min, x_max, y_min, y_max]`.
    #[inline]
    pub fn aabb(&self, pose: &Pose) -> [f64; 4] {
        let [hx, hy] = match self {
            Shape::Disk { radius } => [*radius, *radius],
            Shape::Box { length, width } => {
                let (s, c) = pose.theta.sin_cos();
                let (l, w) = (length / 2.0, width / 2.0);
                [c.abs() * l + s.abs() * w, s.abs() * l + c.abs() * w]
            }
            Shape::Polygon { points } => {
                let mut b = [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in points {
                    let [x, y] = pose.to_world(*p);
                    b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
                }
                return b;
            }
        };
        [pose.x - hx, pose.x + hx, pose.y - hy, pose.y + hy]
    }

    /// Signed distance (m) from a point in the object's own frame to the footprint's outline:
    /// negative inside (a polygon's inside by the even–odd rule on its outline).
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        match self {
            Shape::Disk { radius } => p[0].hypot(p[1]) - radius,
            Shape::Box { length, width } => {
                let q = [p[0].abs() - length / 2.0, p[1].abs() - width / 2.0];
                let outside = q[0].max(0.0).hypot(q[1].max(0.0));
                outside + q[0].max(q[1]).min(0.0)
            }
            Shape::Polygon { points } => {
                let mut inside = false;
                let mut nearest = f64::INFINITY;
                for (i, a) in points.iter().enumerate() {
                    let b = points[(i + 1) % points.len()];
                    if (a[1] > p[1]) != (b[1] > p[1])
                        && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
                    {
                        inside = !inside;
                    }
                    nearest = nearest.min(segment_distance(*a, b, p));
                }
                if inside { -nearest } else { nearest }
            }
        }
    }
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_aabb_grows_when_turned() {
        let b = Shape::Box {
            length: 0.4,
            width: 0.2,
        };
        let flat = b.aabb(&Pose::new(0.0, 0.0, 0.0));
        assert!((flat[1] - 0.2).abs() < 1e-12 && (flat[3] - 0.1).abs() < 1e-12);
        let turned = b.aabb(&Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((turned[1] - 0.1).abs() < 1e-12 && (turned[3] - 0.2).abs() < 1e-12);
        let diag = b.aabb(&Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_4));
        assert!((diag[1] - 0.3 / 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn polygon_extents_come_from_its_points() {
        let p = Shape::Polygon {
            points: vec![[-0.1, -0.05], [0.2, -0.05], [0.0, 0.1]],
        };
        assert_eq!(p.bounding_box(), ([-0.1, -0.05], [0.2, 0.1]));
        assert_eq!(p.half_extents(), [0.2, 0.1]);
        assert!((p.bounding_radius() - 0.2f64.hypot(0.05)).abs() < 1e-12);
    }

    #[test]
    fn signed_distance_is_negative_inside_and_exact_at_the_outline() {
        let d = Shape::Disk { radius: 0.1 };
        assert!((d.signed_distance([0.0, 0.0]) + 0.1).abs() < 1e-12);
        assert!((d.signed_distance([0.3, 0.4]) - 0.4).abs() < 1e-12);
        let b = Shape::Box {
            length: 0.4,
            width: 0.2,
        };
        assert!((b.signed_distance([0.0, 0.05]) + 0.05).abs() < 1e-12);
        assert!((b.signed_distance([0.5, 0.0]) - 0.3).abs() < 1e-12);
        assert!(
            (b.signed_distance([0.23, 0.14]) - 0.05).abs() < 1e-12,
            "to the corner"
        );
        let l = Shape::Polygon {
            points: vec![
                [0.0, 0.0],
                [0.2, 0.0],
                [0.2, 0.05],
                [0.05, 0.05],
                [0.05, 0.2],
                [0.0, 0.2],
            ],
        };
        assert!(
            (l.signed_distance([0.02, 0.1]) + 0.02).abs() < 1e-12,
            "in the upright arm"
        );
        assert!(
            (l.signed_distance([0.1, 0.1]) - 0.05).abs() < 1e-12,
            "in the notch"
        );
    }

    #[test]
    fn the_scenario_and_bridge_spelling_reads() {
        let s: Shape = serde_json::from_str(r#"{"box": {"length": 0.4, "width": 0.2}}"#).unwrap();
        assert_eq!(
            s,
            Shape::Box {
                length: 0.4,
                width: 0.2
            }
        );
    }
}
