//! The six push primitives of the paper's Fig. 5, and where each puts the tip: a contact point
//! on the object's bounding box in its own frame and a push direction.

use crate::scene::{Pose2, Shape};
use crate::tip_path::TipPath;

pub use taskspace_domain::Primitive;

/// How far before the face the tip is lowered, meters: it then closes the gap before pushing.
pub const APPROACH_GAP: f64 = 0.005;

/// The tip's straight path in the table frame for `primitive` on an object seen at `pose`:
/// lowered [`APPROACH_GAP`] before the face (ball surface to face) at the primitive's contact
/// point ([`Primitive::contact`]), then moved along the push direction until its surface is
/// `distance` beyond the face, at `speed`.
pub fn tip_path(
    primitive: Primitive,
    shape: &Shape,
    pose: Pose2,
    pusher_radius: f64,
    distance: f64,
    speed: f64,
) -> TipPath {
    let (c, d) = primitive.contact(shape);
    let start_local = [
        c[0] - d[0] * (pusher_radius + APPROACH_GAP),
        c[1] - d[1] * (pusher_radius + APPROACH_GAP),
    ];
    let end_local = [
        c[0] + d[0] * (distance - pusher_radius),
        c[1] + d[1] * (distance - pusher_radius),
    ];
    TipPath::straight(pose.to_world(start_local), pose.to_world(end_local), speed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tip_path_starts_before_the_face_in_the_table_frame() {
        let s = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        let pose = Pose2::new(0.5, 0.5, std::f64::consts::FRAC_PI_2);
        let path = tip_path(Primitive::PushPosX, &s, pose, 0.01, 0.05, 0.05);
        let a = path.waypoints.first().unwrap();
        let b = path.waypoints.last().unwrap();
        // Object x axis points along table +y: the -x face is at y = 0.4.
        assert!((a.x - 0.5).abs() < 1e-12 && (a.y - (0.4 - 0.015)).abs() < 1e-12);
        assert!((b.y - (0.4 + 0.04)).abs() < 1e-12);
        assert!((b.t - 0.055 / 0.05).abs() < 1e-12);
    }
}
