//! The world: a fixed table (and a floor below it, where fallen objects land), each object a
//! dynamic rigid body standing on evenly spread support points, fixed obstacles as fixed bodies,
//! and the end-effector as a kinematic ball. Pushes run the ball along a tip path, lift it and
//! let the world settle.
//!
//! Its rooms, in the order a world is built and used: `units` (meters to engine units),
//! `build` (the table, the floor and each object's body), `apart` (objects must start apart),
//! `tip` (the end-effector: its body, its friction, its path), `bound` (what bounds a call's
//! work, and the one place the world steps), `settle`, `push` (the two kinds of push and what
//! they report) and `observe` (poses, the camera's view and its picture).

use rapier3d::prelude::*;

use crate::error::{PhysicsError, Result};
use crate::geometry::wrap_angle;
use crate::observe::Camera;
use crate::scene::{SceneSpec, WorldSettings};

mod apart;
mod bound;
mod build;
#[cfg(test)]
mod fixtures;
mod observe;
mod push;
mod settle;
mod tip;
mod units;

pub use bound::StepBound;
pub use push::PushOutcome;

use apart::check_apart;
use build::{Body, add_ground, add_object, new_physics};
use tip::{TipFriction, add_tip};

/// A tabletop world: build it from a scene, observe it, push objects in it.
///
/// Every call that steps the physics — [`World::new`], [`World::reset`],
/// [`World::apply_primitive`] and [`World::apply_tip_path`] — runs within the [`StepBound`] it
/// is given: a server passes each request's simulated-time limit, deadline, cancel and shutdown
/// flags; replays, benches and tests pass [`StepBound::UNBOUNDED`].
pub struct World {
    scene: SceneSpec,
    settings: WorldSettings,
    physics: PhysicsWorld,
    bodies: Vec<Body>,
    tip: RigidBodyHandle,
    tip_collider: ColliderHandle,
    hooks: TipFriction,
    camera: Camera,
    /// Pictures taken since the world was built or reset: each draws its own sensor noise.
    frames: u64,
    sim_time: f64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("objects", &self.scene.objects.len())
            .field("settings", &self.settings)
            .field("sim_time", &self.sim_time)
            .finish_non_exhaustive()
    }
}

impl World {
    /// Builds a world from a scene: validates both, puts every object at rest on the table,
    /// settling within `bound`'s deadline, cancel and shutdown flags (its simulated-time limit
    /// is for pushes): objects started inside each other or off a sliver of a table can make
    /// each settling step cost seconds of CPU.
    pub fn new(scene: SceneSpec, settings: WorldSettings, bound: &StepBound) -> Result<Self> {
        scene.validate()?;
        settings.validate()?;
        let mut physics = new_physics(&settings);
        add_ground(&mut physics, &scene.table);
        let bodies = scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, spec)| add_object(&mut physics, i, spec, &settings))
            .collect::<Result<Vec<_>>>()?;
        check_apart(&physics, &scene, &bodies)?;
        let t = scene.table;
        let centre = [(t.x_min + t.x_max) / 2.0, (t.y_min + t.y_max) / 2.0];
        let (tip, tip_collider) = add_tip(&mut physics, &settings, centre);

        let mut world = Self {
            camera: Camera::new(settings.position_noise, settings.angle_noise, settings.seed),
            hooks: TipFriction {
                mu: settings.tip_friction as Real,
            },
            scene,
            settings,
            physics,
            bodies,
            tip,
            tip_collider,
            frames: 0,
            sim_time: 0.0,
        };
        // Let the objects find their contacts with the table and come to rest.
        let settling = StepBound {
            max_sim_s: None,
            ..bound.clone()
        };
        world.settle(&settling, 0.0)?;
        world.sim_time = 0.0;
        Ok(world)
    }

    /// Rebuilds the world from its scene as created (or from `scene`), with the camera reseeded
    /// (with `seed` if given, else the world's seed), settling within `bound` as
    /// [`World::new`] does. Simulated time restarts at 0. The world is left as it was when it
    /// fails.
    pub fn reset(
        &mut self,
        scene: Option<SceneSpec>,
        seed: Option<u64>,
        bound: &StepBound,
    ) -> Result<()> {
        let mut settings = self.settings;
        if let Some(s) = seed {
            settings.seed = s;
        }
        let scene = scene.unwrap_or_else(|| self.scene.clone());
        *self = World::new(scene, settings, bound)?;
        Ok(())
    }

    /// The scene the world was built from.
    pub fn scene(&self) -> &SceneSpec {
        &self.scene
    }

    /// The world's settings.
    pub fn settings(&self) -> &WorldSettings {
        &self.settings
    }

    /// Simulated seconds since the world was built or reset.
    pub fn sim_time(&self) -> f64 {
        self.sim_time
    }

    /// The index of an object, by id.
    fn index_of(&self, id: &str) -> Result<usize> {
        self.scene
            .objects
            .iter()
            .position(|o| o.id == id)
            .ok_or_else(|| PhysicsError::UnknownObject(id.to_owned()))
    }
}

/// Heading difference `a - b` wrapped into `(-pi, pi]`.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(a - b)
}

#[cfg(test)]
mod tests {
    use super::fixtures::{boxed, table};
    use crate::primitive::Primitive;
    use crate::scene::{SceneSpec, WorldSettings};
    use crate::world::{StepBound, World};

    #[test]
    fn reset_puts_the_world_back() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        w.apply_primitive("a", Primitive::PushPosX, None, &StepBound::UNBOUNDED)
            .unwrap();
        assert!(w.true_pose("a").unwrap().x > 0.53);
        w.reset(None, Some(5), &StepBound::UNBOUNDED).unwrap();
        assert!((w.true_pose("a").unwrap().x - 0.5).abs() < 1e-4);
        assert_eq!(w.sim_time(), 0.0);
        assert_eq!(w.settings().seed, 5);
    }
}
