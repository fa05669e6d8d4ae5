//! Footprints of objects on the table, and their parry2d collision shapes.

use crate::pose::Pose;
use parry2d::shape::{Ball, ConvexPolygon, Cuboid, SharedShape};

/// The footprint of an object in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A disk of this radius centred on the origin.
    Disk {
        /// Radius (m).
        radius: f64,
    },
    /// A rectangle centred on the origin, `length` along the object's x axis.
    Box {
        /// Extent along the object's x axis (m).
        length: f64,
        /// Extent along the object's y axis (m).
        width: f64,
    },
    /// A polygon outline (counter-clockwise points in the object's frame); collisions use its
    /// convex hull.
    Polygon {
        /// Outline points.
        points: Vec<[f64; 2]>,
    },
}

impl Shape {
    /// Half-extents of the bounding box in the object's own frame, on which the primitives'
    /// contact points are defined (Fig. 5).
    pub fn half_extents(&self) -> [f64; 2] {
        match self {
            Shape::Disk { radius } => [*radius, *radius],
            Shape::Box { length, width } => [length / 2.0, width / 2.0],
            Shape::Polygon { points } => points.iter().fold([0.0, 0.0], |[hx, hy], p| {
                [hx.max(p[0].abs()), hy.max(p[1].abs())]
            }),
        }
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

    /// The parry2d collision shape of this footprint, optionally grown by `margin` on every
    /// side.
    pub fn collider(&self, margin: f64) -> SharedShape {
        match self {
            Shape::Disk { radius } => SharedShape::new(Ball::new((radius + margin) as f32)),
            Shape::Box { length, width } => {
                SharedShape::new(Cuboid::new(parry2d::math::Vector::new(
                    (length / 2.0 + margin) as f32,
                    (width / 2.0 + margin) as f32,
                )))
            }
            Shape::Polygon { points } => {
                let pts: Vec<_> = points
                    .iter()
                    .map(|p| parry2d::math::Vector::new(p[0] as f32, p[1] as f32))
                    .collect();
                match ConvexPolygon::from_convex_hull(&pts) {
                    Some(hull) if margin > 0.0 => SharedShape::new(hull.offsetted(margin as f32)),
                    Some(hull) => SharedShape::new(hull),
                    // A degenerate outline (validation rejects these): fall back to its
                    // bounding disk, which is conservative.
                    None => SharedShape::new(Ball::new((self.bounding_radius() + margin) as f32)),
                }
            }
        }
    }
}

/// The parry2d pose of a planar pose.
pub fn parry_pose(p: &Pose) -> parry2d::math::Pose {
    parry2d::math::Pose::new(
        parry2d::math::Vector::new(p.x as f32, p.y as f32),
        p.theta as f32,
    )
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
        assert_eq!(p.half_extents(), [0.2, 0.1]);
        assert!((p.bounding_radius() - 0.2f64.hypot(0.05)).abs() < 1e-12);
    }
}
