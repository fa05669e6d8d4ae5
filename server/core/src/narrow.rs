//! The narrow phase of the validity checker: whether two placed footprints overlap, in closed
//! form for the pairs a tabletop holds most (disk–disk, disk–box, box–box by the separating
//! axis theorem, each with early exits), in f64, and through parry2d's general query for
//! anything with a polygon.

use crate::pose::Pose;
use crate::shape::{Collider, Shape, parry_pose};
use parry2d::query::intersection_test;
use parry2d::shape::SharedShape;

/// A footprint ready for overlap tests: its closed form where there is one, and its parry2d
/// collider for the rest.
#[derive(Clone)]
pub(crate) struct Footprint {
    form: Form,
    collider: SharedShape,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Form {
    Disk { radius: f64 },
    Box { hx: f64, hy: f64 },
    General,
}

/// A pose with its rotation computed: a footprint placed for any number of overlap tests.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placed {
    x: f64,
    y: f64,
    sin: f64,
    cos: f64,
}

impl Placed {
    /// `pose`, its heading's sine and cosine computed once.
    #[inline]
    pub(crate) fn new(pose: &Pose) -> Self {
        let (sin, cos) = pose.theta.sin_cos();
        Self::turned(pose, sin, cos)
    }

    /// A point at (`x`, `y`) with no turn (a disk's centre, whose heading is immaterial).
    #[inline]
    pub(crate) fn upright(x: f64, y: f64) -> Self {
        Placed {
            x,
            y,
            sin: 0.0,
            cos: 1.0,
        }
    }

    /// `pose` with its heading's sine and cosine given (kept by the caller along a turn).
    #[inline]
    pub(crate) fn turned(pose: &Pose, sin: f64, cos: f64) -> Self {
        Placed {
            x: pose.x,
            y: pose.y,
            sin,
            cos,
        }
    }

    /// A point given in this pose's own frame, in the table frame.
    #[inline]
    pub(crate) fn to_world(self, local: [f64; 2]) -> [f64; 2] {
        [
            self.x + self.cos * local[0] - self.sin * local[1],
            self.y + self.sin * local[0] + self.cos * local[1],
        ]
    }

    fn pose(&self) -> Pose {
        Pose::new(self.x, self.y, self.sin.atan2(self.cos))
    }
}

impl Footprint {
    /// The footprint of `shape`.
    pub(crate) fn new(shape: &Shape) -> Self {
        let form = match *shape {
            Shape::Disk { radius } => Form::Disk { radius },
            Shape::Box { length, width } => Form::Box {
                hx: length / 2.0,
                hy: width / 2.0,
            },
            Shape::Polygon { .. } => Form::General,
        };
        Footprint {
            form,
            collider: shape.collider(0.0),
        }
    }

    /// A disk of `radius` (the pusher).
    pub(crate) fn disk(radius: f64) -> Self {
        Self::new(&Shape::Disk { radius })
    }

    /// True when this footprint at `p` and `other` at `q` overlap.
    #[inline]
    pub(crate) fn overlaps(&self, p: &Pose, other: &Footprint, q: &Pose) -> bool {
        self.overlaps_placed(&Placed::new(p), other, &Placed::new(q))
    }

    /// [`Footprint::overlaps`] for footprints already placed.
    #[inline]
    pub(crate) fn overlaps_placed(&self, p: &Placed, other: &Footprint, q: &Placed) -> bool {
        match (self.form, other.form) {
            (Form::Disk { radius: a }, Form::Disk { radius: b }) => {
                let (dx, dy) = (p.x - q.x, p.y - q.y);
                dx * dx + dy * dy < (a + b) * (a + b)
            }
            (Form::Disk { radius }, Form::Box { hx, hy }) => disk_box(p, radius, q, hx, hy),
            (Form::Box { hx, hy }, Form::Disk { radius }) => disk_box(q, radius, p, hx, hy),
            (Form::Box { hx: ax, hy: ay }, Form::Box { hx: bx, hy: by }) => {
                box_box(p, [ax, ay], q, [bx, by])
            }
            _ => general(&p.pose(), &self.collider, &q.pose(), &other.collider),
        }
    }
}

/// A disk of `radius` at `c` against a box of half extents `hx`, `hy` at `b`: the box's
/// nearest point to the centre is closer than the radius.
#[inline]
fn disk_box(c: &Placed, radius: f64, b: &Placed, hx: f64, hy: f64) -> bool {
    let (s, co) = (b.sin, b.cos);
    let (dx, dy) = (c.x - b.x, c.y - b.y);
    let (lx, ly) = (co * dx + s * dy, -s * dx + co * dy);
    let ex = (lx.abs() - hx).max(0.0);
    let ey = (ly.abs() - hy).max(0.0);
    ex * ex + ey * ey < radius * radius
}

/// Two boxes (half extents `ha` at `a`, `hb` at `b`) overlap unless one of their four edge
/// normals separates them.
#[inline]
fn box_box(a: &Placed, ha: [f64; 2], b: &Placed, hb: [f64; 2]) -> bool {
    let (sa, ca) = (a.sin, a.cos);
    let (sb, cb) = (b.sin, b.cos);
    let axes = [[ca, sa], [-sa, ca], [cb, sb], [-sb, cb]];
    let t = [b.x - a.x, b.y - a.y];
    let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
    // The projected half widths of box a on axis u: its own axes are axes[0], axes[1].
    let reach = |u: [f64; 2], h: [f64; 2], x: [f64; 2], y: [f64; 2]| {
        h[0] * dot(u, x).abs() + h[1] * dot(u, y).abs()
    };
    axes.iter()
        .all(|&u| dot(t, u).abs() < reach(u, ha, axes[0], axes[1]) + reach(u, hb, axes[2], axes[3]))
}

fn general(p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape) -> bool {
    // Every pair of shapes built here (balls, cuboids, convex polygons) is supported; treat an
    // unsupported pair as a collision, which is the safe answer.
    intersection_test(&parry_pose(p1), s1.as_ref(), &parry_pose(p2), s2.as_ref())
        .map_or(true, |hit| hit.intersecting)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// parry2d's answer, with the distance between the two so near misses can be told apart.
    fn parry(a: &Footprint, p: &Pose, b: &Footprint, q: &Pose) -> (bool, f64) {
        let (pp, qq) = (parry_pose(p), parry_pose(q));
        let hit = general(p, &a.collider, q, &b.collider);
        let d = parry2d::query::distance(&pp, a.collider.as_ref(), &qq, b.collider.as_ref())
            .map_or(0.0, |d| f64::from(d.distance));
        (hit, d)
    }

    #[test]
    fn the_closed_forms_agree_with_parry_away_from_contact() {
        let shapes = [
            Shape::Disk { radius: 0.05 },
            Shape::Disk { radius: 0.12 },
            Shape::Box {
                length: 0.2,
                width: 0.1,
            },
            Shape::Box {
                length: 0.3,
                width: 0.02,
            },
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut checked = [0usize; 2];
        for _ in 0..40_000 {
            let a = Footprint::new(&shapes[rng.random_range(0..shapes.len())]);
            let b = Footprint::new(&shapes[rng.random_range(0..shapes.len())]);
            let mut pose = || {
                Pose::new(
                    rng.random_range(0.0..0.4),
                    rng.random_range(0.0..0.4),
                    rng.random_range(-7.0..7.0),
                )
            };
            let (p, q) = (pose(), pose());
            let (want, gap) = parry(&a, &p, &b, &q);
            if want || gap > 1e-5 {
                assert_eq!(
                    a.overlaps(&p, &b, &q),
                    want,
                    "{:?} {p:?} {:?} {q:?}",
                    a.form,
                    b.form
                );
                checked[want as usize] += 1;
            }
        }
        assert!(checked.iter().all(|&n| n > 5_000), "{checked:?}");
    }

    #[test]
    fn a_box_turned_a_quarter_reaches_along_its_length_the_other_way() {
        let long = Footprint::new(&Shape::Box {
            length: 0.4,
            width: 0.02,
        });
        let disk = Footprint::disk(0.01);
        let at = Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(long.overlaps(&at, &disk, &Pose::new(0.0, 0.2, 0.0)));
        assert!(!long.overlaps(&at, &disk, &Pose::new(0.2, 0.0, 0.0)));
        let across = Pose::new(0.0, 0.205, 0.0);
        assert!(long.overlaps(&at, &long, &across), "a T touches");
        assert!(!long.overlaps(&at, &long, &Pose::new(0.0, 0.45, 0.0)));
    }
}
