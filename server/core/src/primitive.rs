//! The six push primitives of the paper's Fig. 5.

use std::fmt;

/// One of the six pushes of the end-effector, defined on the object's bounding box in its own
/// frame (Sect. III-D, Fig. 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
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
    /// frame, for a bounding box of half-extents `[hx, hy]`: `(contact point, unit direction)`.
    pub fn contact(self, [hx, hy]: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        // 90 % of the length along a long face from its −x end.
        let toward_x = -hx + 0.9 * 2.0 * hx;
        match self {
            Primitive::PushPosX => ([-hx, 0.0], [1.0, 0.0]),
            Primitive::PushNegX => ([hx, 0.0], [-1.0, 0.0]),
            Primitive::PushPosY => ([0.0, -hy], [0.0, 1.0]),
            Primitive::PushNegY => ([0.0, hy], [0.0, -1.0]),
            Primitive::RotPos => ([toward_x, -hy], [0.0, 1.0]),
            Primitive::RotNeg => ([toward_x, hy], [0.0, -1.0]),
        }
    }

    /// Centre of a pusher disk of radius `r` touching the contact point from outside, in the
    /// object's own frame.
    pub fn pusher_centre(self, half_extents: [f64; 2], r: f64) -> [f64; 2] {
        let (c, d) = self.contact(half_extents);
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
    fn names_round_trip() {
        for p in Primitive::ALL {
            assert_eq!(Primitive::from_name(p.name()), Some(p));
        }
        assert_eq!(Primitive::from_name("push+z"), None);
    }

    #[test]
    fn rotation_contacts_sit_near_the_plus_x_end_of_the_long_faces() {
        let (c, d) = Primitive::RotPos.contact([0.2, 0.1]);
        assert!((c[0] - 0.16).abs() < 1e-12 && c[1] == -0.1 && d == [0.0, 1.0]);
        let p = Primitive::PushPosX.pusher_centre([0.2, 0.1], 0.01);
        assert!((p[0] + 0.21).abs() < 1e-12 && p[1] == 0.0);
    }
}
