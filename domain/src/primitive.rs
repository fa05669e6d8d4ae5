//! The six push primitives of the paper's Fig. 5, and where each touches the object.

use crate::shape::Shape;
use serde::{Deserialize, Serialize};
use std::fmt;

/// One of the six pushes of the end-effector, defined on the object's bounding box in its own
/// frame (Sect. III-D, Fig. 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Primitive {
    /// 1: at the midpoint of the −x face, pushing toward +x.
    PushPosX,
    /// 2: at the midpoint of the +x face, pushing toward −x.
    PushNegX,
    /// 3: at the midpoint of the −y face, pushing toward +y.
    PushPosY,
    /// 4: at the midpoint of the +y face, pushing toward −y.
    PushNegY,
    /// 5: on the −y face, 90 % of the length along it toward +x, pushing toward +y: turns the
    /// object counter-clockwise.
    RotPos,
    /// 6: on the +y face, 90 % of the length along it toward +x, pushing toward −y: turns the
    /// object clockwise.
    RotNeg,
}

impl Primitive {
    /// Every primitive, in the paper's order.
    pub const ALL: [Primitive; 6] = [
        Primitive::PushPosX,
        Primitive::PushNegX,
        Primitive::PushPosY,
        Primitive::PushNegY,
        Primitive::RotPos,
        Primitive::RotNeg,
    ];

    /// The primitive that pushes the other way (push+x and push−x, rot+ and rot−): one after
    /// the other on an object, the two nearly cancel.
    pub fn opposite(self) -> Primitive {
        match self {
            Primitive::PushPosX => Primitive::PushNegX,
            Primitive::PushNegX => Primitive::PushPosX,
            Primitive::PushPosY => Primitive::PushNegY,
            Primitive::PushNegY => Primitive::PushPosY,
            Primitive::RotPos => Primitive::RotNeg,
            Primitive::RotNeg => Primitive::RotPos,
        }
    }

    /// Position in [`Primitive::ALL`] (the paper's number minus one).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The scenario-format name: `push+x`, `push-x`, `push+y`, `push-y`, `rot+`, `rot-`.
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

    /// The primitive of a scenario-format name.
    pub fn from_name(name: &str) -> Option<Primitive> {
        Primitive::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Where the end-effector touches the object and which way it pushes, in the object's own
    /// frame: `(contact point, unit direction)` on the footprint's bounding box (Fig. 5) — the
    /// middle of a face, or 90 % of the way along a long face from its −x end. The planner's
    /// pusher-clearance check and the sim's push both use this, so they push at the same point
    /// even for a polygon whose origin is not its centre.
    pub fn contact(self, shape: &Shape) -> ([f64; 2], [f64; 2]) {
        let (lo, hi) = shape.bounding_box();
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

    /// Centre of a pusher disk of radius `r` touching the contact point from outside, in the
    /// object's own frame.
    pub fn pusher_centre(self, shape: &Shape, r: f64) -> [f64; 2] {
        let (c, d) = self.contact(shape);
        [c[0] - d[0] * r, c[1] - d[1] * r]
    }
}

impl fmt::Display for Primitive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opposite_primitives_pair_up() {
        for p in Primitive::ALL {
            assert_eq!(p.opposite().opposite(), p);
            assert_ne!(p.opposite(), p);
        }
    }

    #[test]
    fn names_round_trip() {
        for p in Primitive::ALL {
            assert_eq!(Primitive::from_name(p.name()), Some(p));
        }
        assert_eq!(Primitive::from_name("push+z"), None);
    }

    #[test]
    fn contacts_follow_fig_5() {
        let s = Shape::Box {
            length: 0.4,
            width: 0.2,
        };
        assert_eq!(Primitive::PushPosX.contact(&s), ([-0.2, 0.0], [1.0, 0.0]));
        assert_eq!(Primitive::PushNegY.contact(&s), ([0.0, 0.1], [0.0, -1.0]));
        let (c, d) = Primitive::RotPos.contact(&s);
        assert!((c[0] - 0.16).abs() < 1e-12 && c[1] == -0.1 && d == [0.0, 1.0]);
        let (c, d) = Primitive::RotNeg.contact(&s);
        assert!((c[0] - 0.16).abs() < 1e-12 && c[1] == 0.1 && d == [0.0, -1.0]);
        let p = Primitive::PushPosX.pusher_centre(&s, 0.01);
        assert!((p[0] + 0.21).abs() < 1e-12 && p[1] == 0.0);
    }

    #[test]
    fn an_off_centre_polygon_is_pushed_on_its_faces_not_past_them() {
        // x from -0.05 to 0.15: the -x face is at -0.05, not at -0.15.
        let s = Shape::Polygon {
            points: vec![[-0.05, -0.1], [0.15, -0.1], [0.15, 0.1], [-0.05, 0.1]],
        };
        assert_eq!(Primitive::PushPosX.contact(&s).0, [-0.05, 0.0]);
        assert_eq!(Primitive::PushNegX.contact(&s).0, [0.15, 0.0]);
        let (c, _) = Primitive::PushPosY.contact(&s);
        assert!((c[0] - 0.05).abs() < 1e-12 && c[1] == -0.1);
        let (c, _) = Primitive::RotNeg.contact(&s);
        assert!((c[0] - 0.13).abs() < 1e-12 && c[1] == 0.1);
    }
}
