//! The broad phase of one push: before the motion is checked step by step, the objects and
//! obstacles the pushed object or its pusher could touch anywhere along it — those whose
//! bounding disk comes within reach of the straight way the object's centre takes — and whether
//! the object's bounding disk stays on the table the whole way. Every step then tests only
//! those, with the same tests as [`Constraints::object_clear`] and
//! [`Constraints::pusher_clear`]: a body left out fails their bounding-disk test at every step,
//! so the answer is the same, found without touching the rest of the table.

use super::Constraints;
use crate::metric::within;
use crate::narrow::{Footprint, Placed};
use crate::pose::Pose;
use crate::primitive::Primitive;

/// What one push from `from` to `to` can reach.
pub(super) struct Sweep {
    /// Other objects within reach, by index, placed where they stand.
    objects: Vec<(usize, Placed)>,
    /// Obstacles within reach, by index.
    obstacles: Vec<usize>,
    /// The object's bounding disk is on the table at both ends, so at every step between.
    on_table: bool,
    /// Where the pusher touches the object, in the object's frame.
    contact: [f64; 2],
}

impl Sweep {
    /// The sweep of object `i` pushed by `primitive` from `from` to `to`, the others at `poses`.
    pub(super) fn new(
        c: &Constraints,
        poses: &[Pose],
        i: usize,
        primitive: Primitive,
        from: &Pose,
        to: &Pose,
    ) -> Sweep {
        let body = &c.bodies[i];
        let (contact, pusher_reach) = body.contacts[primitive.index()];
        let reach = body.radius.max(pusher_reach);
        let near = |q: &Pose, radius: f64| {
            let r = reach + radius;
            segment_distance_squared(from, to, q) < r * r
        };
        let objects = (0..poses.len())
            .filter(|&j| j != i && near(&poses[j], c.bodies[j].radius))
            .map(|j| (j, Placed::new(&poses[j])))
            .collect();
        let obstacles = (0..c.obstacles.len())
            .filter(|&k| near(&c.obstacles[k].pose, c.obstacles[k].radius))
            .collect();
        let t = &c.table;
        let r = body.radius;
        let disk_on = |p: &Pose| {
            p.x - r >= t.x_min && p.x + r <= t.x_max && p.y - r >= t.y_min && p.y + r <= t.y_max
        };
        Sweep {
            objects,
            obstacles,
            on_table: disk_on(from) && disk_on(to),
            contact,
        }
    }

    /// [`Constraints::object_clear`] and [`Constraints::pusher_clear`] for object `i` at
    /// `pose`, a point of the motion: its footprint on the table and clear, and the pusher
    /// touching it clear.
    /// `me` is `pose` placed.
    pub(super) fn clear_at(
        &self,
        c: &Constraints,
        i: usize,
        pose: &Pose,
        me: &Placed,
        poses: &[Pose],
    ) -> bool {
        if !(self.on_table || c.on_table(i, pose)) {
            return false;
        }
        if self.objects.is_empty() && self.obstacles.is_empty() {
            return true;
        }
        let body = &c.bodies[i];
        !self.touches(c, &body.footprint, pose, me, body.radius, poses)
            && self.pusher_clear(c, me, poses)
    }

    /// [`Constraints::pusher_clear`] for the object placed at `me`, a point of the motion.
    pub(super) fn pusher_clear(&self, c: &Constraints, me: &Placed, poses: &[Pose]) -> bool {
        if self.objects.is_empty() && self.obstacles.is_empty() {
            return true;
        }
        let [x, y] = me.to_world(self.contact);
        let at = Pose::new(x, y, 0.0);
        let tip = Placed::upright(x, y);
        !self.touches(c, &c.pusher, &at, &tip, c.pusher_radius, poses)
    }

    /// True when `footprint` at `pose` (placed as `me`, bounding radius `radius`) overlaps an
    /// object or obstacle within reach.
    fn touches(
        &self,
        c: &Constraints,
        footprint: &Footprint,
        pose: &Pose,
        me: &Placed,
        radius: f64,
        poses: &[Pose],
    ) -> bool {
        let objects = self.objects.iter().map(|(j, placed)| {
            let body = &c.bodies[*j];
            (&poses[*j], body.radius, &body.footprint, placed)
        });
        let obstacles = self.obstacles.iter().map(|&k| {
            let o = &c.obstacles[k];
            (&o.pose, o.radius, &o.footprint, &o.placed)
        });
        objects.chain(obstacles).any(|(q, r, other, placed)| {
            within(pose, q, radius + r) && footprint.overlaps_placed(me, other, placed)
        })
    }
}

/// The squared distance from `p`'s position to the segment between the positions of `a` and
/// `b`.
fn segment_distance_squared(a: &Pose, b: &Pose, p: &Pose) -> f64 {
    let (ux, uy) = (b.x - a.x, b.y - a.y);
    let (wx, wy) = (p.x - a.x, p.y - a.y);
    let len2 = ux * ux + uy * uy;
    let t = if len2 > 0.0 {
        ((wx * ux + wy * uy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (dx, dy) = (wx - t * ux, wy - t * uy);
    dx * dx + dy * dy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_distance_to_a_segment_is_to_its_nearest_point() {
        let (a, b) = (Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0));
        let d = |a: &Pose, b: &Pose, x: f64, y: f64| {
            segment_distance_squared(a, b, &Pose::new(x, y, 0.0)).sqrt()
        };
        assert!((d(&a, &b, 0.5, 0.3) - 0.3).abs() < 1e-12);
        assert!((d(&a, &b, -0.3, 0.4) - 0.5).abs() < 1e-12);
        assert!((d(&a, &b, 1.3, -0.4) - 0.5).abs() < 1e-12);
        assert!((d(&a, &a, 0.3, 0.4) - 0.5).abs() < 1e-12);
    }
}
