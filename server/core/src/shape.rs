//! The parry2d collision shapes of footprints (the [`Shape`]s of `taskspace-domain`).

use crate::pose::Pose;
use parry2d::shape::{Ball, ConvexPolygon, Cuboid, SharedShape};

pub use taskspace_domain::Shape;

/// A footprint's parry2d collision shape: how the planner's validity checker sees a
/// [`Shape`].
pub trait Collider {
    /// The parry2d collision shape of this footprint, optionally grown by `margin` on every
    /// side.
    fn collider(&self, margin: f64) -> SharedShape;
}

impl Collider for Shape {
    fn collider(&self, margin: f64) -> SharedShape {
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
    fn a_grown_collider_reaches_the_margin_farther() {
        let b = Shape::Box {
            length: 0.4,
            width: 0.2,
        };
        let at = parry2d::math::Pose::identity();
        let probe = parry2d::math::Vector::new(0.205, 0.0);
        assert!(!b.collider(0.0).as_ref().contains_point(&at, probe));
        assert!(b.collider(0.01).as_ref().contains_point(&at, probe));
    }
}
