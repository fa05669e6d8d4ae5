//! The six push primitives of the paper's Fig. 5, and where each puts the tip: a contact point
//! on the object's bounding box in its own frame and a push direction.

use serde::{Deserialize, Serialize};

use crate::geometry::bounding_box;
use crate::scene::{Pose2, Shape};
use crate::tip_path::TipPath;

/// One of the six pushes of Fig. 5 (numbered 1–6 in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Primitive {
    /// 1: at the midpoint of the -x face, pushing toward +x.
    PushPosX,
    /// 2: at the midpoint of the +x face, pushing toward -x.
    PushNegX,
    /// 3: at the midpoint of the -y face, pushing toward +y.
    PushPosY,
    /// 4: at the midpoint of the +y face, pushing toward -y.
    PushNegY,
    /// 5: on the -y face at 90 % of its length toward +x, pushing toward +y (turns the object
    /// counter-clockwise).
    RotPos,
    /// 6: on the +y face at 90 % of its length toward +x, pushing toward -y (turns the object
    /// clockwise).
    RotNeg,
}

/// How far before the face the tip is lowered, meters: it then closes the gap before pushing.
pub const APPROACH_GAP: f64 = 0.005;

impl Primitive {
    /// All six, in the paper's order.
    pub const ALL: [Primitive; 6] = [
        Primitive::PushPosX,
        Primitive::PushNegX,
        Primitive::PushPosY,
        Primitive::PushNegY,
        Primitive::RotPos,
        Primitive::RotNeg,
    ];

    /// The scenario-format name (`push+x`, …, `rot-`).
    pub fn name(self) -> &'static str {
        match self {
            Primitive::PushPosX => "push+x",
            Primitive::PushNegX => "push-x",
            Primitive::PushPosY => "push+y",
            Primitive::PushNegY => "push-y",
            Primitive::RotPos => "rot+",
            Primitive::RotNeg => "rot-",
        }
    }

    /// The contact point on the bounding box and the push direction, in the object's own frame.
    pub fn contact(self, shape: &Shape) -> ([f64; 2], [f64; 2]) {
        let (lo, hi) = bounding_box(shape);
        let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let at_90 = lo[0] + 0.9 * (hi[0] - lo[0]);
        match self {
            Primitive::PushPosX => ([lo[0], mid[1]], [1.0, 0.0]),
            Primitive::PushNegX => ([hi[0], mid[1]], [-1.0, 0.0]),
            Primitive::PushPosY => ([mid[0], lo[1]], [0.0, 1.0]),
            Primitive::PushNegY => ([mid[0], hi[1]], [0.0, -1.0]),
            Primitive::RotPos => ([at_90, lo[1]], [0.0, 1.0]),
            Primitive::RotNeg => ([at_90, hi[1]], [0.0, -1.0]),
        }
    }

    /// The tip's straight path in the table frame for an object seen at `pose`: lowered
    /// [`APPROACH_GAP`] before the face (ball surface to face), then moved along the push
    /// direction until its surface is `distance` beyond the face, at `speed`.
    pub fn tip_path(
        self,
        shape: &Shape,
        pose: Pose2,
        pusher_radius: f64,
        distance: f64,
        speed: f64,
    ) -> TipPath {
        let (c, d) = self.contact(shape);
        let start_local = [
            c[0] - d[0] * (pusher_radius + APPROACH_GAP),
            c[1] - d[1] * (pusher_radius + APPROACH_GAP),
        ];
        let end_local = [
            c[0] + d[0] * (distance - pusher_radius),
            c[1] + d[1] * (distance - pusher_radius),
        ];
        TipPath::straight(
            pose.transform_point(start_local),
            pose.transform_point(end_local),
            speed,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contacts_follow_fig_5() {
        let s = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        assert_eq!(Primitive::PushPosX.contact(&s), ([-0.1, 0.0], [1.0, 0.0]));
        assert_eq!(Primitive::PushNegY.contact(&s), ([0.0, 0.05], [0.0, -1.0]));
        let (p, d) = Primitive::RotPos.contact(&s);
        assert!((p[0] - 0.08).abs() < 1e-12 && p[1] == -0.05 && d == [0.0, 1.0]);
        let (p, d) = Primitive::RotNeg.contact(&s);
        assert!((p[0] - 0.08).abs() < 1e-12 && p[1] == 0.05 && d == [0.0, -1.0]);
    }

    #[test]
    fn tip_path_starts_before_the_face_in_the_table_frame() {
        let s = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        let pose = Pose2::new(0.5, 0.5, std::f64::consts::FRAC_PI_2);
        let path = Primitive::PushPosX.tip_path(&s, pose, 0.01, 0.05, 0.05);
        let a = path.waypoints.first().unwrap();
        let b = path.waypoints.last().unwrap();
        // Object x axis points along table +y: the -x face is at y = 0.4.
        assert!((a.x - 0.5).abs() < 1e-12 && (a.y - (0.4 - 0.015)).abs() < 1e-12);
        assert!((b.y - (0.4 + 0.04)).abs() < 1e-12);
        assert!((b.t - 0.055 / 0.05).abs() < 1e-12);
    }
}
