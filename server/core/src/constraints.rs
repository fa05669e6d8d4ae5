//! The constraints of Eq. 4 — every footprint wholly on the table, no overlaps — checked with
//! parry2d shapes, for states and for the motion along a push (the validity checker).
//!
//! The paper checks end states only, which lets a plan push objects through each other. Here a
//! push is valid only when the object's motion along it (x, y, θ interpolated linearly, sampled
//! finely) stays on the table and clear of everything, and the pusher disk at the primitive's
//! contact point is clear of every other object and obstacle from approach to release.

mod free_space;
mod sweep;

use crate::metric::{planar_distance, within};
use crate::narrow::{Footprint, Placed};
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::scene::Scene;
use crate::shape::{Collider, Shape, parry_pose};
use crate::table::Table;
use crate::tolerance::LENGTH_EPS;
use parry2d::query::intersection_test;
use parry2d::shape::SharedShape;
use sweep::Sweep;

/// Default pusher (end-effector) radius: 1 cm.
pub const DEFAULT_PUSHER_RADIUS: f64 = 0.01;

/// Largest distance any point of a pushed object travels between two checked samples (m).
const MOTION_RESOLUTION: f64 = 0.004;

/// What an object collides with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Other {
    /// Another movable object, by index.
    Object(usize),
    /// A fixed obstacle, by index into [`Scene::obstacles`].
    Obstacle(usize),
}

/// A broken constraint of Eq. 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Violation {
    /// Part of the object's footprint lies off the table.
    OffTable {
        /// The movable object.
        object: usize,
    },
    /// The object overlaps another object or an obstacle.
    Overlap {
        /// The movable object.
        object: usize,
        /// What it overlaps.
        other: Other,
    },
}

struct Body {
    shape: Shape,
    /// Per primitive (in [`Primitive::ALL`] order), where the pusher's centre touches the
    /// object, in its frame, and how far from the object's centre the pusher reaches.
    contacts: [([f64; 2], f64); 6],
    footprint: Footprint,
    collider: SharedShape,
    radius: f64,
    half_extents: [f64; 2],
}

struct Fixed {
    footprint: Footprint,
    placed: Placed,
    collider: SharedShape,
    pose: Pose,
    radius: f64,
}

/// The validity checker of a scene: which states and pushes satisfy Eq. 4.
pub struct Constraints {
    table: Table,
    bodies: Vec<Body>,
    obstacles: Vec<Fixed>,
    pusher: Footprint,
    pusher_radius: f64,
    clearance: f64,
}

impl Constraints {
    /// The constraints of `scene`, with a pusher disk of radius `pusher_radius`.
    pub fn new(scene: &Scene, pusher_radius: f64) -> Self {
        let bodies = scene
            .objects
            .iter()
            .map(|o| Body {
                contacts: Primitive::ALL.map(|p| {
                    let c = p.pusher_centre(&o.shape, pusher_radius);
                    (c, (c[0] * c[0] + c[1] * c[1]).sqrt() + pusher_radius)
                }),
                footprint: Footprint::new(&o.shape),
                collider: o.shape.collider(0.0),
                radius: o.shape.bounding_radius(),
                half_extents: o.shape.half_extents(),
                shape: o.shape.clone(),
            })
            .collect();
        let obstacles = scene
            .obstacles
            .iter()
            .map(|o| Fixed {
                footprint: Footprint::new(&o.shape),
                placed: Placed::new(&o.pose),
                collider: o.shape.collider(0.0),
                pose: o.pose,
                radius: o.shape.bounding_radius(),
            })
            .collect();
        Constraints {
            table: scene.table,
            bodies,
            obstacles,
            pusher: Footprint::disk(pusher_radius),
            pusher_radius,
            clearance: 0.0,
        }
    }

    /// Sets the clearance pushes keep: a push may not end closer than `clearance` to the
    /// table's edge, another object or an obstacle, unless it ends at least a millimetre
    /// farther from it than it began.
    /// A margin for execution error — real pushes never land exactly where the model says —
    /// that lets an object which starts closer get out.
    pub fn set_clearance(&mut self, clearance: f64) {
        self.clearance = clearance.max(0.0);
    }

    /// The clearance pushes keep (m).
    pub fn clearance(&self) -> f64 {
        self.clearance
    }

    /// The table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Footprint of movable object `i`.
    pub fn shape(&self, i: usize) -> &Shape {
        &self.bodies[i].shape
    }

    /// True when object `j` at `pose` lies across object `i`'s straight way from `from` to
    /// `to`: the corridor `i` sweeps — a capsule of `i`'s inner radius (the least room it needs
    /// to pass) around the segment — grown by `margin`, meets `j`'s footprint.
    pub fn blocks_corridor(
        &self,
        i: usize,
        from: &Pose,
        to: &Pose,
        j: usize,
        pose: &Pose,
        margin: f64,
    ) -> bool {
        let body = &self.bodies[j];
        self.in_corridor(i, from, to, margin, &body.collider, pose, body.radius)
    }

    /// True when a fixed obstacle lies across object `i`'s straight way from `from` to `to`
    /// (the corridor of [`Constraints::blocks_corridor`], no margin): a way round it is a
    /// detour no other object's move can spare.
    pub fn obstacle_in_corridor(&self, i: usize, from: &Pose, to: &Pose) -> bool {
        self.obstacles
            .iter()
            .any(|o| self.in_corridor(i, from, to, 0.0, &o.collider, &o.pose, o.radius))
    }

    /// True when a body (`collider` at `pose`, bounding `radius`) meets object `i`'s corridor
    /// from `from` to `to`, grown by `margin`.
    #[allow(clippy::too_many_arguments)]
    fn in_corridor(
        &self,
        i: usize,
        from: &Pose,
        to: &Pose,
        margin: f64,
        collider: &SharedShape,
        pose: &Pose,
        radius: f64,
    ) -> bool {
        let [hx, hy] = self.bodies[i].half_extents;
        let inner = hx.min(hy) + margin;
        let far = crate::metric::planar_distance(from, to);
        if !within(from, pose, far + inner + radius) {
            return false;
        }
        let corridor = parry2d::shape::Capsule::new(
            parry2d::math::Vector::new(from.x as f32, from.y as f32),
            parry2d::math::Vector::new(to.x as f32, to.y as f32),
            inner as f32,
        );
        intersection_test(
            &parry_pose(&Pose::new(0.0, 0.0, 0.0)),
            &corridor,
            &parry_pose(pose),
            collider.as_ref(),
        )
        .map_or(true, |hit| hit.intersecting)
    }

    /// True when object `i`'s whole footprint at `pose` lies on the table.
    pub fn on_table(&self, i: usize, pose: &Pose) -> bool {
        self.table.holds(&self.bodies[i].shape.aabb(pose))
    }

    /// True when objects `i` at `pi` and `j` at `pj` overlap.
    pub fn objects_overlap(&self, i: usize, pi: &Pose, j: usize, pj: &Pose) -> bool {
        let (a, b) = (&self.bodies[i], &self.bodies[j]);
        within(pi, pj, a.radius + b.radius) && a.footprint.overlaps(pi, &b.footprint, pj)
    }

    fn overlaps_obstacle(&self, i: usize, pi: &Pose, k: usize) -> bool {
        let (a, o) = (&self.bodies[i], &self.obstacles[k]);
        within(pi, &o.pose, a.radius + o.radius)
            && a.footprint
                .overlaps_placed(&Placed::new(pi), &o.footprint, &o.placed)
    }

    /// The first thing object `i` at `pose` overlaps, with the others at `poses`.
    pub fn first_overlap(&self, i: usize, pose: &Pose, poses: &[Pose]) -> Option<Other> {
        (0..poses.len())
            .find(|&j| j != i && self.objects_overlap(i, pose, j, &poses[j]))
            .map(Other::Object)
            .or_else(|| {
                (0..self.obstacles.len())
                    .find(|&k| self.overlaps_obstacle(i, pose, k))
                    .map(Other::Obstacle)
            })
    }

    /// True when object `i` at `pose` is on the table and overlaps nothing, the others being
    /// at `poses` (whose entry `i` is ignored).
    pub fn object_clear(&self, i: usize, pose: &Pose, poses: &[Pose]) -> bool {
        self.on_table(i, pose) && self.first_overlap(i, pose, poses).is_none()
    }

    /// Every constraint `poses` breaks; each overlapping pair of objects is reported once.
    pub fn violations(&self, poses: &[Pose]) -> Vec<Violation> {
        let mut out = Vec::new();
        for (i, p) in poses.iter().enumerate() {
            if !self.on_table(i, p) {
                out.push(Violation::OffTable { object: i });
            }
            for (j, q) in poses.iter().enumerate().skip(i + 1) {
                if self.objects_overlap(i, p, j, q) {
                    out.push(Violation::Overlap {
                        object: i,
                        other: Other::Object(j),
                    });
                }
            }
            for k in 0..self.obstacles.len() {
                if self.overlaps_obstacle(i, p, k) {
                    out.push(Violation::Overlap {
                        object: i,
                        other: Other::Obstacle(k),
                    });
                }
            }
        }
        out
    }

    /// True when `poses` satisfies Eq. 4.
    pub fn is_valid(&self, poses: &[Pose]) -> bool {
        (0..poses.len()).all(|i| self.object_clear(i, &poses[i], poses))
    }

    /// True when pushing object `i` with `primitive` from its pose in `poses` to `to` is
    /// feasible: the object's interpolated motion stays on the table and clear, and the pusher
    /// disk, held at the contact point, is clear of every other object and obstacle from the
    /// approach to the end.
    pub fn push_valid(&self, poses: &[Pose], i: usize, primitive: Primitive, to: &Pose) -> bool {
        let from = poses[i];
        // Only what the object or its pusher can reach anywhere along the motion is checked
        // at each step; the rest could never pass the bounding-disk test there.
        let sweep = Sweep::new(self, poses, i, primitive, &from, to);
        if !sweep.pusher_clear(self, &Placed::new(&from), poses) {
            return false;
        }
        let travel =
            planar_distance(&from, to) + self.bodies[i].radius * (to.theta - from.theta).abs();
        let steps = (travel / MOTION_RESOLUTION).ceil().max(1.0) as usize;
        // The heading turns by the same angle each step: its sine and cosine follow by one
        // rotation a step rather than a fresh sin_cos.
        let (step_sin, step_cos) = ((to.theta - from.theta) / steps as f64).sin_cos();
        let (mut sin, mut cos) = from.theta.sin_cos();
        for s in 1..=steps {
            (sin, cos) = (
                sin * step_cos + cos * step_sin,
                cos * step_cos - sin * step_sin,
            );
            let p = from.lerp(to, s as f64 / steps as f64);
            if !sweep.clear_at(self, i, &p, &Placed::turned(&p, sin, cos), poses) {
                return false;
            }
        }
        self.keeps_clearance(i, &from, to, poses)
    }

    /// True when object `i`, moved from `from` to `to`, ends at least the clearance from the
    /// table's edge and from everything else — or farther than it started.
    fn keeps_clearance(&self, i: usize, from: &Pose, to: &Pose, poses: &[Pose]) -> bool {
        let c = self.clearance;
        if c <= 0.0 {
            return true;
        }
        // Outside the clearance zone a push must stay outside; inside it, it must move out by
        // at least a millimetre, so an object never creeps along an edge it nearly leaves.
        let enough = |before: f64, after: f64| after >= c - LENGTH_EPS || after >= before + 1e-3;
        let edge = |p: &Pose| {
            let b = self.bodies[i].shape.aabb(p);
            let t = &self.table;
            (b[0] - t.x_min)
                .min(t.x_max - b[1])
                .min(b[2] - t.y_min)
                .min(t.y_max - b[3])
        };
        if !enough(edge(from), edge(to)) {
            return false;
        }
        let a = &self.bodies[i];
        let gap = |p: &Pose, q: &Pose, collider: &SharedShape| {
            parry2d::query::distance(
                &parry_pose(p),
                a.collider.as_ref(),
                &parry_pose(q),
                collider.as_ref(),
            )
            .map_or(0.0, |d| f64::from(d.distance))
        };
        let near = |q: &Pose, radius: f64| within(to, q, a.radius + radius + c);
        let objects_ok = poses.iter().enumerate().all(|(j, q)| {
            j == i || !near(q, self.bodies[j].radius) || {
                let collider = &self.bodies[j].collider;
                enough(gap(from, q, collider), gap(to, q, collider))
            }
        });
        objects_ok
            && self.obstacles.iter().all(|o| {
                !near(&o.pose, o.radius)
                    || enough(
                        gap(from, &o.pose, &o.collider),
                        gap(to, &o.pose, &o.collider),
                    )
            })
    }

    /// True when the pusher disk, touching object `i` at `pose` where `primitive` pushes, is
    /// clear of every other object and obstacle. It may hang over the table's edge: the
    /// end-effector moves above the table.
    pub fn pusher_clear(
        &self,
        i: usize,
        pose: &Pose,
        primitive: Primitive,
        poses: &[Pose],
    ) -> bool {
        let body = &self.bodies[i];
        let [x, y] = pose.to_world(primitive.pusher_centre(&body.shape, self.pusher_radius));
        let at = Pose::new(x, y, 0.0);
        let r = self.pusher_radius;
        let hits_object = poses.iter().enumerate().any(|(j, q)| {
            j != i
                && within(&at, q, r + self.bodies[j].radius)
                && self.pusher.overlaps(&at, &self.bodies[j].footprint, q)
        });
        let hits_obstacle = self.obstacles.iter().any(|o| {
            within(&at, &o.pose, r + o.radius) && self.pusher.overlaps(&at, &o.footprint, &o.pose)
        });
        !hits_object && !hits_obstacle
    }

    /// Penetrations of object `i` at `pose` into the others and the obstacles, each as
    /// `(other, unit normal pointing from i toward the other, depth)`; for repairing states in
    /// gradient descent. `margin` counts near misses closer than it as penetrations.
    pub fn penetrations(
        &self,
        i: usize,
        pose: &Pose,
        poses: &[Pose],
        margin: f64,
    ) -> Vec<(Other, [f64; 2], f64)> {
        self.others(i, poses)
            .filter_map(|(other, q, collider, radius)| {
                self.penetration(i, pose, q, collider, radius, margin)
                    .map(|(normal, depth)| (other, normal, depth))
            })
            .collect()
    }

    /// True when object `i` at `pose` is on the table and at least `margin` from every other
    /// object (at `poses`) and obstacle: [`Constraints::penetrations`] is empty, found without
    /// listing them.
    pub fn clear_by(&self, i: usize, pose: &Pose, poses: &[Pose], margin: f64) -> bool {
        self.on_table(i, pose)
            && self.others(i, poses).all(|(_, q, collider, radius)| {
                self.penetration(i, pose, q, collider, radius, margin)
                    .is_none()
            })
    }

    /// The other objects (at `poses`) and the obstacles, with their pose, collider and
    /// bounding radius.
    fn others<'a>(
        &'a self,
        i: usize,
        poses: &'a [Pose],
    ) -> impl Iterator<Item = (Other, &'a Pose, &'a SharedShape, f64)> + 'a {
        let objects = poses
            .iter()
            .enumerate()
            .filter(move |&(j, _)| j != i)
            .map(|(j, q)| {
                let b = &self.bodies[j];
                (Other::Object(j), q, &b.collider, b.radius)
            });
        let obstacles = self
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| (Other::Obstacle(k), &o.pose, &o.collider, o.radius));
        objects.chain(obstacles)
    }

    /// How far object `i` at `pose` comes within `margin` of a body at `q` (its `collider`
    /// and bounding `radius`): the unit normal from `i` toward it and the depth, or `None`.
    fn penetration(
        &self,
        i: usize,
        pose: &Pose,
        q: &Pose,
        collider: &SharedShape,
        radius: f64,
        margin: f64,
    ) -> Option<([f64; 2], f64)> {
        let a = &self.bodies[i];
        if !within(pose, q, a.radius + radius + margin) {
            return None;
        }
        let c = parry2d::query::contact(
            &parry_pose(pose),
            a.collider.as_ref(),
            &parry_pose(q),
            collider.as_ref(),
            margin as f32,
        )
        .ok()??;
        let depth = margin - c.dist as f64;
        (depth > 0.0).then_some(([c.normal1.x as f64, c.normal1.y as f64], depth))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Object, Obstacle};
    use rand::{Rng, SeedableRng};

    fn scene() -> Scene {
        Scene {
            table: crate::scene::unit_table(),
            objects: vec![
                Object {
                    id: "box".into(),
                    class: "b".into(),
                    shape: Shape::Box {
                        length: 0.2,
                        width: 0.1,
                    },
                },
                Object {
                    id: "disk".into(),
                    class: "d".into(),
                    shape: Shape::Disk { radius: 0.05 },
                },
            ],
            obstacles: vec![
                Obstacle {
                    id: "wall".into(),
                    shape: Shape::Box {
                        length: 0.02,
                        width: 0.4,
                    },
                    pose: Pose::new(0.8, 0.85, 0.0),
                },
                Obstacle {
                    id: "wall2".into(),
                    shape: Shape::Box {
                        length: 0.4,
                        width: 0.02,
                    },
                    pose: Pose::new(0.8, 0.85, 0.0),
                },
            ],
        }
    }

    /// [`Constraints::push_valid`] without the broad phase: every step against everything.
    fn push_valid_everywhere(
        c: &Constraints,
        poses: &[Pose],
        i: usize,
        pr: Primitive,
        to: &Pose,
    ) -> bool {
        let from = poses[i];
        if !c.pusher_clear(i, &from, pr, poses) {
            return false;
        }
        let travel =
            planar_distance(&from, to) + c.bodies[i].radius * (to.theta - from.theta).abs();
        let steps = (travel / MOTION_RESOLUTION).ceil().max(1.0) as usize;
        (1..=steps).all(|s| {
            let p = from.lerp(to, s as f64 / steps as f64);
            c.object_clear(i, &p, poses) && c.pusher_clear(i, &p, pr, poses)
        }) && c.keeps_clearance(i, &from, to, poses)
    }

    #[test]
    fn the_broad_phase_never_changes_a_push_s_validity() {
        let scene = scene();
        let mut c = Constraints::new(&scene, DEFAULT_PUSHER_RADIUS);
        c.set_clearance(0.005);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let mut seen = [0usize; 2];
        for _ in 0..20_000 {
            let poses: Vec<Pose> = (0..2)
                .map(|_| Pose::new(rng.random(), rng.random(), rng.random_range(-4.0..4.0)))
                .collect();
            let i = rng.random_range(0..2);
            let pr = Primitive::ALL[rng.random_range(0..6)];
            let to = Pose::new(
                poses[i].x + rng.random_range(-0.1..0.1),
                poses[i].y + rng.random_range(-0.1..0.1),
                poses[i].theta + rng.random_range(-0.5..0.5),
            );
            let want = push_valid_everywhere(&c, &poses, i, pr, &to);
            assert_eq!(
                c.push_valid(&poses, i, pr, &to),
                want,
                "{poses:?} {i} {pr:?} {to:?}"
            );
            seen[want as usize] += 1;
        }
        assert!(seen.iter().all(|&n| n > 2_000), "{seen:?}");
    }

    #[test]
    fn a_footprint_across_the_way_blocks_the_corridor() {
        let c = Constraints::new(&scene(), DEFAULT_PUSHER_RADIUS);
        // The disk (r 5 cm) goes from x 0.1 to 0.7 along y 0.3; the box (20 × 10 cm) is 1 = j.
        let (from, to) = (Pose::new(0.1, 0.3, 0.0), Pose::new(0.7, 0.3, 0.0));
        let across = |y: f64, theta: f64| {
            c.blocks_corridor(1, &from, &to, 0, &Pose::new(0.4, y, theta), 0.0)
        };
        // Lying along the way, 11 cm off its line: its half-width 5 cm + the disk's 5 cm clear.
        assert!(!across(0.41, 0.0));
        // Turned across the way, its half-length 10 cm reaches into the corridor.
        assert!(across(0.41, std::f64::consts::FRAC_PI_2));
        // Beyond the way's end it is clear however it turns.
        let past = Pose::new(0.95, 0.3, std::f64::consts::FRAC_PI_2);
        assert!(!c.blocks_corridor(1, &from, &to, 0, &past, 0.0));
        // A margin widens the corridor.
        assert!(c.blocks_corridor(1, &from, &to, 0, &Pose::new(0.4, 0.41, 0.0), 0.02));
    }

    #[test]
    fn footprints_must_lie_wholly_on_the_table() {
        let c = Constraints::new(&scene(), 0.01);
        assert!(c.on_table(0, &Pose::new(0.11, 0.5, 0.0)));
        assert!(!c.on_table(0, &Pose::new(0.09, 0.5, 0.0)));
        // Turned upright the box is only 0.05 wide along x.
        assert!(c.on_table(0, &Pose::new(0.06, 0.5, std::f64::consts::FRAC_PI_2)));
    }

    #[test]
    fn overlaps_between_objects_and_with_obstacles() {
        let c = Constraints::new(&scene(), 0.01);
        let apart = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.2, 0.4, 0.0)];
        assert!(c.is_valid(&apart));
        let touching_corner = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.34, 0.29, 0.0)];
        assert!(c.is_valid(&touching_corner), "disk clear of the box corner");
        let overlapping = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.32, 0.26, 0.0)];
        assert_eq!(
            c.violations(&overlapping),
            vec![Violation::Overlap {
                object: 0,
                other: Other::Object(1)
            }]
        );
        let into_wall = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.8, 0.62, 0.0)];
        assert_eq!(
            c.violations(&into_wall),
            vec![Violation::Overlap {
                object: 1,
                other: Other::Obstacle(0)
            }]
        );
    }

    #[test]
    fn obstacles_may_overlap_each_other() {
        // The two walls cross at (0.8, 0.85): no violation in itself, only what movable
        // objects touch counts.
        let c = Constraints::new(&scene(), 0.01);
        let in_the_corner = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.87, 0.92, 0.0)];
        assert!(c.violations(&in_the_corner).is_empty());
        // 4 cm from both walls, the disk (5 cm) overlaps each of them — and that is all: the
        // walls' own overlap is not a violation.
        let on_both = [Pose::new(0.2, 0.2, 0.0), Pose::new(0.85, 0.90, 0.0)];
        let overlap = |k| Violation::Overlap {
            object: 1,
            other: Other::Obstacle(k),
        };
        assert_eq!(c.violations(&on_both), vec![overlap(0), overlap(1)]);
    }

    #[test]
    fn a_push_through_another_object_is_invalid_even_if_it_ends_clear() {
        let c = Constraints::new(&scene(), 0.01);
        // The disk sits in the box's way; the box jumps past it in one (large) push.
        let poses = [Pose::new(0.2, 0.5, 0.0), Pose::new(0.4, 0.5, 0.0)];
        let to = Pose::new(0.6, 0.5, 0.0);
        assert!(
            c.object_clear(0, &to, &poses),
            "the end state alone is clear"
        );
        assert!(!c.push_valid(&poses, 0, Primitive::PushPosX, &to));
    }

    #[test]
    fn the_pusher_needs_room_at_the_contact_point() {
        let c = Constraints::new(&scene(), 0.01);
        // The disk sits just behind the box's −x face, where push+x puts the pusher.
        let poses = [Pose::new(0.3, 0.5, 0.0), Pose::new(0.145, 0.5, 0.0)];
        assert!(c.is_valid(&poses));
        let to = Pose::new(0.34, 0.5, 0.0);
        assert!(!c.push_valid(&poses, 0, Primitive::PushPosX, &to));
        let free = [Pose::new(0.3, 0.5, 0.0), Pose::new(0.3, 0.2, 0.0)];
        assert!(c.push_valid(&free, 0, Primitive::PushPosX, &to));
    }

    #[test]
    fn clearance_keeps_pushes_off_the_edge_and_lets_objects_out() {
        let mut c = Constraints::new(&scene(), 0.01);
        c.set_clearance(0.02);
        let poses = [Pose::new(0.5, 0.3, 0.0), Pose::new(0.3, 0.12, 0.0)];
        // The disk (radius 0.05) may not end 1 cm from the bottom edge…
        assert!(!c.push_valid(&poses, 1, Primitive::PushNegY, &Pose::new(0.3, 0.06, 0.0)));
        // …but may end 3 cm from it.
        assert!(c.push_valid(&poses, 1, Primitive::PushNegY, &Pose::new(0.3, 0.08, 0.0)));
        // Starting 1 cm from the edge, it may move away from it, but not along it.
        let close = [Pose::new(0.5, 0.3, 0.0), Pose::new(0.3, 0.06, 0.0)];
        assert!(!c.push_valid(&close, 1, Primitive::PushPosX, &Pose::new(0.34, 0.06, 0.0)));
        assert!(c.push_valid(&close, 1, Primitive::PushPosY, &Pose::new(0.3, 0.065, 0.0)));
        // Between objects too: the box's +x face is at 0.6; the disk may not stop 1 cm short.
        let pair = [Pose::new(0.5, 0.3, 0.0), Pose::new(0.7, 0.3, 0.0)];
        assert!(!c.push_valid(&pair, 1, Primitive::PushNegX, &Pose::new(0.66, 0.3, 0.0)));
        assert!(c.push_valid(&pair, 1, Primitive::PushNegX, &Pose::new(0.68, 0.3, 0.0)));
    }

    #[test]
    fn clear_by_a_margin_is_no_penetration_within_it() {
        let c = Constraints::new(&scene(), 0.01);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut seen = [0; 2];
        for _ in 0..2000 {
            let mut draw = || {
                Pose::new(
                    rng.random_range(0.0..1.0),
                    rng.random_range(0.0..1.0),
                    rng.random_range(-3.0..3.0),
                )
            };
            let poses = [draw(), draw()];
            let margin = 0.02;
            let clear = c.clear_by(1, &poses[1], &poses, margin);
            let expected =
                c.on_table(1, &poses[1]) && c.penetrations(1, &poses[1], &poses, margin).is_empty();
            assert_eq!(clear, expected, "{poses:?}");
            seen[clear as usize] += 1;
        }
        assert!(
            seen.iter().all(|&n| n > 100),
            "both answers drawn: {seen:?}"
        );
    }

    #[test]
    fn penetration_normals_point_toward_the_other() {
        let c = Constraints::new(&scene(), 0.01);
        let poses = [Pose::new(0.2, 0.5, 0.0), Pose::new(0.32, 0.5, 0.0)];
        let p = c.penetrations(0, &poses[0], &poses, 0.0);
        assert_eq!(p.len(), 1);
        let (other, n, depth) = p[0];
        assert_eq!(other, Other::Object(1));
        assert!(n[0] > 0.99 && (depth - 0.03).abs() < 1e-5);
    }
}
