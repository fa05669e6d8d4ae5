//! What there is to see: an object's true pose and whether it is on the table, the camera's
//! noisy poses, the ground truth, and the camera's picture.

use rapier3d::prelude::*;

use super::World;
use super::units::SCALE;
use crate::error::{PhysicsError, Result};
use crate::observe::{Observation, ObservedObject};
use crate::scene::Pose2;

impl World {
    /// Object `i`'s true pose and the height of its centre above the table.
    pub(super) fn pose_of(&self, i: usize) -> (Pose2, f64) {
        let b = &self.physics.bodies[self.bodies[i].handle];
        let p = b.position();
        let x_axis = p.rotation * Vector::X;
        let theta = (x_axis.y as f64).atan2(x_axis.x as f64);
        (
            Pose2::new(
                p.translation.x as f64 / SCALE,
                p.translation.y as f64 / SCALE,
                theta,
            ),
            p.translation.z as f64 / SCALE,
        )
    }

    /// Whether object `i` is over the table and not below its top.
    pub(super) fn on_table(&self, i: usize) -> bool {
        let (pose, z) = self.pose_of(i);
        self.scene.table.contains(pose.x, pose.y) && z > -0.01
    }

    /// The true (noise-free) pose of an object, heading wrapped into `(-pi, pi]`.
    pub fn true_pose(&self, id: &str) -> Result<Pose2> {
        Ok(self.pose_of(self.index_of(id)?).0)
    }

    /// Whether an object is still on the table.
    pub fn is_on_table(&self, id: &str) -> Result<bool> {
        Ok(self.on_table(self.index_of(id)?))
    }

    /// What the overhead camera sees now: every object's pose with noise, and whether it is
    /// still on the table. Each call draws fresh noise.
    pub fn observe(&mut self) -> Observation {
        let objects = (0..self.bodies.len())
            .map(|i| {
                let (truth, _) = self.pose_of(i);
                ObservedObject {
                    id: self.scene.objects[i].id.clone(),
                    pose: self.camera.observe(truth),
                    on_table: self.on_table(i),
                }
            })
            .collect();
        Observation {
            objects,
            sim_time_s: self.sim_time,
        }
    }

    /// What the world really is now: every object's true pose, no noise — the sim's ground
    /// truth, which a real robot's bridge does not have.
    pub fn truth(&self) -> Observation {
        let objects = (0..self.bodies.len())
            .map(|i| ObservedObject {
                id: self.scene.objects[i].id.clone(),
                pose: self.pose_of(i).0,
                on_table: self.on_table(i),
            })
            .collect();
        Observation {
            objects,
            sim_time_s: self.sim_time,
        }
    }

    /// A picture from the overhead camera at `pixel_size` (m): the table and every object's
    /// top face at its true pose, under the world's lighting
    /// ([`WorldSettings::camera`](crate::scene::WorldSettings::camera)), with fresh sensor
    /// noise each call. Objects off the table are not in the picture.
    pub fn capture(&mut self, pixel_size: f64) -> Result<taskspace_domain::Frame> {
        use crate::render::{MAX_PIXEL_SIZE, MAX_PIXELS, MIN_PIXEL_SIZE, Painted};
        if !(pixel_size.is_finite() && (MIN_PIXEL_SIZE..=MAX_PIXEL_SIZE).contains(&pixel_size)) {
            return Err(PhysicsError::invalid(
                "pixel_size",
                format!("must be within {MIN_PIXEL_SIZE}-{MAX_PIXEL_SIZE} m, got {pixel_size}"),
            ));
        }
        let (w, h) = crate::render::frame_size(&self.scene.table, pixel_size);
        if w as u64 * h as u64 > MAX_PIXELS {
            return Err(PhysicsError::invalid(
                "pixel_size",
                format!(
                    "{pixel_size} m makes a {w} x {h} picture of this table, over the {MAX_PIXELS} pixels a frame may have"
                ),
            ));
        }
        self.frames += 1;
        let seed = self.settings.seed ^ self.frames.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let painted: Vec<Painted<'_>> = (0..self.bodies.len())
            .filter(|&i| self.on_table(i))
            .map(|i| Painted {
                shape: &self.scene.objects[i].shape,
                pose: self.pose_of(i).0,
                brightness: self.scene.objects[i].brightness_or_default(),
            })
            .collect();
        Ok(crate::render::render(
            &self.scene.table,
            &painted,
            pixel_size,
            &self.settings.camera,
            seed,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{boxed, table};
    use crate::error::PhysicsError;
    use crate::primitive::Primitive;
    use crate::scene::{SceneSpec, WorldSettings};
    use crate::world::{StepBound, World};

    #[test]
    fn an_object_pushed_over_the_edge_is_reported_off_the_table() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.95, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        let out = w
            .apply_primitive("a", Primitive::PushPosX, Some(0.15), &StepBound::UNBOUNDED)
            .unwrap();
        let seen = out.observation.get("a").unwrap();
        assert!(!seen.on_table, "{seen:?}");
        assert_eq!(out.observation.objects.len(), 1);
        assert!(!w.is_on_table("a").unwrap());
        assert_eq!(
            w.apply_primitive("a", Primitive::PushPosX, None, &StepBound::UNBOUNDED)
                .unwrap_err(),
            PhysicsError::OffTable("a".into())
        );
    }

    #[test]
    fn same_seed_same_outcome_and_noise_depends_on_the_seed() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.3), boxed("b", 0.55, 0.5, 0.0)],
        };
        let settings = WorldSettings {
            position_noise: 0.002,
            angle_noise: 0.02,
            seed: 42,
            ..WorldSettings::default()
        };
        let run = |settings: WorldSettings| {
            let mut w = World::new(scene.clone(), settings, &StepBound::UNBOUNDED).unwrap();
            let mut outs = Vec::new();
            for p in [Primitive::PushPosX, Primitive::RotPos, Primitive::PushNegY] {
                let o = w
                    .apply_primitive("a", p, None, &StepBound::UNBOUNDED)
                    .unwrap();
                outs.push((o.displacement, o.observation));
            }
            (outs, w.true_pose("a").unwrap(), w.true_pose("b").unwrap())
        };
        let first = run(settings);
        assert_eq!(first, run(settings));
        assert_ne!(
            first.0,
            run(WorldSettings {
                seed: 43,
                ..settings
            })
            .0
        );
    }
}
