//! Objects must start apart: a movable object may not start inside another object or an
//! obstacle.

use rapier3d::prelude::*;

use super::build::{Body, G_FEET};
use super::units::len;
use crate::error::{PhysicsError, Result};
use crate::scene::SceneSpec;

/// Deepest overlap two objects may start with (m): touching is fine, one inside another is not.
const MAX_START_OVERLAP: f64 = 0.001;

/// Refuses a scene where a movable object starts inside another object or an obstacle: the
/// contact solver would fling them apart, and with many convex pieces stacked in one place
/// every physics step costs seconds (the bridge fuzzer found 4–5 s per step), so a deadline
/// checked between steps could not bound the call. A real robot's table has no such state.
pub(super) fn check_apart(
    physics: &PhysicsWorld,
    scene: &SceneSpec,
    bodies: &[Body],
) -> Result<()> {
    // Bounding boxes once per piece and per object: pairs of objects apart cost one box test.
    let all: Vec<Pieces> = bodies.iter().map(|b| Pieces::of(physics, b)).collect();
    for j in 0..bodies.len() {
        for i in 0..j {
            if !(scene.objects[i].movable || scene.objects[j].movable) {
                continue;
            }
            if all[i].overlap(&all[j]) {
                return Err(PhysicsError::invalid(
                    format!("objects[{j}].pose"),
                    format!(
                        "starts inside objects[{i}] ({:?}); objects must start apart",
                        scene.objects[i].id
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// An object's pieces (its feet aside), each with its bounding box, and the box of them all.
struct Pieces<'a> {
    bounds: Option<Aabb>,
    pieces: Vec<(&'a Collider, Aabb)>,
}

impl<'a> Pieces<'a> {
    fn of(physics: &'a PhysicsWorld, b: &Body) -> Pieces<'a> {
        let pieces: Vec<(&Collider, Aabb)> = physics.bodies[b.handle]
            .colliders()
            .iter()
            .filter_map(|&c| physics.colliders.get(c))
            .filter(|c| !c.collision_groups().memberships.contains(G_FEET))
            .map(|c| (c, c.compute_aabb()))
            .collect();
        let bounds = pieces.iter().map(|p| p.1).reduce(|a, b| a.merged(&b));
        Pieces { bounds, pieces }
    }

    /// True when some piece of `self` penetrates some piece of `other` deeper than
    /// [`MAX_START_OVERLAP`].
    fn overlap(&self, other: &Pieces) -> bool {
        let (Some(a), Some(b)) = (self.bounds, other.bounds) else {
            return false;
        };
        a.intersects(&b)
            && self.pieces.iter().any(|(ca, aa)| {
                other.pieces.iter().any(|(cb, ab)| {
                    aa.intersects(ab)
                        && rapier3d::parry::query::contact(
                            ca.position(),
                            ca.shape(),
                            cb.position(),
                            cb.shape(),
                            0.0,
                        )
                        .ok()
                        .flatten()
                        .is_some_and(|c| (c.dist as f64) < -len(MAX_START_OVERLAP) as f64)
                })
            })
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{boxed, table};
    use crate::scene::{SceneSpec, WorldSettings};
    use crate::world::{StepBound, World};

    #[test]
    fn objects_must_start_apart() {
        // 12 cm boxes 10 cm apart overlap by 2 cm; 12.05 cm apart they do not.
        let inside = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.5, 0.5, 0.0)],
        };
        let Err(e) = World::new(inside, WorldSettings::default(), &StepBound::UNBOUNDED) else {
            panic!("overlapping objects were accepted");
        };
        assert!(e.to_string().starts_with("objects[1].pose"), "{e}");
        assert!(e.to_string().contains("\"a\""), "{e}");
        let apart = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.5205, 0.5, 0.0)],
        };
        World::new(apart, WorldSettings::default(), &StepBound::UNBOUNDED)
            .expect("objects just apart are fine");
    }
}
