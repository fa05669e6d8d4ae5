//! Pushes: a primitive applied as the robot would, or a tip path replayed; each lets the world
//! settle and reports what the camera saw and how far the named object moved.

use std::time::Instant;

use super::World;
use super::bound::StepBound;
use crate::error::{PhysicsError, Result};
use crate::observe::{Displacement, Observation};
use crate::primitive::Primitive;
use crate::scene::{Pose2, WorldSettings};
use crate::tip_path::TipPath;

/// What one push did.
#[derive(Debug, Clone, PartialEq)]
pub struct PushOutcome {
    /// The displacement of the pushed (or named) object in its own frame at the start of the
    /// push (Eq. 8), from the observed poses before and after; `None` if no object was named.
    pub displacement: Option<Displacement>,
    /// The observation after the world settled.
    pub observation: Observation,
    /// Wall-clock time the physics took on its (single) thread, seconds.
    pub cpu_s: f64,
}

impl World {
    /// The index of a movable object still on the table, by id.
    fn pushable(&self, id: &str) -> Result<usize> {
        let i = self.index_of(id)?;
        if !self.scene.objects[i].movable {
            return Err(PhysicsError::FixedObstacle(id.to_owned()));
        }
        if !self.on_table(i) {
            return Err(PhysicsError::OffTable(id.to_owned()));
        }
        Ok(i)
    }

    /// Applies a primitive to an object as the robot would: observes the object, lowers the
    /// ball before the face of the observed bounding box, pushes `distance` (default: the
    /// world's push distance) along the primitive's direction, lifts, lets the world settle
    /// and observes again. Within `bound`: a push whose path lasts longer than the bound's
    /// simulated time is refused before it starts (naming `distance`, or `settings.push_speed`
    /// for the world's own push distance), and the push stops at the first step after its
    /// deadline passes or a flag is set.
    pub fn apply_primitive(
        &mut self,
        id: &str,
        primitive: Primitive,
        distance: Option<f64>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        let i = self.pushable(id)?;
        let field = if distance.is_some() {
            "distance"
        } else {
            "settings.push_speed"
        };
        let distance = distance.unwrap_or(self.settings.push_distance);
        if !(distance.is_finite() && distance > 0.0 && distance <= 1.0) {
            return Err(PhysicsError::invalid(
                "distance",
                format!("must be in (0, 1] m, got {distance}"),
            ));
        }
        let before = self.observe();
        let seen = before.objects[i].pose;
        let spec = &self.scene.objects[i];
        let mut path = crate::primitive::tip_path(
            primitive,
            &spec.shape,
            seen,
            self.settings.pusher_radius,
            distance,
            self.settings.push_speed,
        );
        path.height = Some(self.bodies[i].height / 2.0);
        bound.admit(&path, field, || {
            format!("a {distance} m push at {} m/s", self.settings.push_speed)
        })?;
        self.push_and_report(&path, Some((i, seen)), bound)
    }

    /// The longest push of this world's settings, simulated seconds: its push distance (plus
    /// the approach) at its push speed.
    pub fn push_duration(settings: &WorldSettings) -> f64 {
        (settings.push_distance + crate::primitive::APPROACH_GAP) / settings.push_speed
    }

    /// Moves the tip along a path (lowered at the first waypoint, lifted after the last), lets
    /// the world settle, and reports the displacement of `object_id` if given. Within `bound`
    /// as [`World::apply_primitive`] is; a path too long is refused naming its last
    /// waypoint's time.
    pub fn apply_tip_path(
        &mut self,
        path: &TipPath,
        object_id: Option<&str>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        path.validate()?;
        let last = path.waypoints.len() - 1;
        bound.admit(path, &format!("waypoints[{last}].t"), || {
            "the tip path".to_string()
        })?;
        let report = match object_id {
            Some(id) => {
                let i = self.pushable(id)?;
                let seen = self.observe().objects[i].pose;
                Some((i, seen))
            }
            None => None,
        };
        self.push_and_report(path, report, bound)
    }

    /// Runs the tip along `path` and lets the world settle, within `bound` (the tip is parked
    /// if that fails), then observes; `report`: the object whose displacement to report, with
    /// its pose as seen before the push.
    fn push_and_report(
        &mut self,
        path: &TipPath,
        report: Option<(usize, Pose2)>,
        bound: &StepBound,
    ) -> Result<PushOutcome> {
        let started = Instant::now();
        let t0 = self.sim_time;
        if let Err(e) = self
            .run_tip_path(path, bound, t0)
            .and_then(|()| self.settle(bound, t0))
        {
            self.park_tip();
            return Err(e);
        }
        let cpu_s = started.elapsed().as_secs_f64();
        let observation = self.observe();
        let displacement =
            report.map(|(i, before)| before.displacement_to(&observation.objects[i].pose));
        Ok(PushOutcome {
            displacement,
            observation,
            cpu_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{boxed, table};
    use crate::error::PhysicsError;
    use crate::primitive::Primitive;
    use crate::scene::{SceneSpec, WorldSettings};
    use crate::tip_path::TipPath;
    use crate::world::{StepBound, World};

    #[test]
    fn push_moves_an_isolated_box_along_the_push_about_the_distance() {
        for theta in [0.0, 1.0, -2.5] {
            let scene = SceneSpec {
                table: table(),
                objects: vec![boxed("a", 0.5, 0.5, theta)],
            };
            let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
            let out = w
                .apply_primitive("a", Primitive::PushPosX, None, &StepBound::UNBOUNDED)
                .unwrap();
            let d = out.displacement.unwrap();
            assert!((d.dx - 0.05).abs() < 0.01, "theta {theta}: {d:?}");
            assert!(d.dy.abs() < 0.003, "theta {theta}: {d:?}");
            assert!(d.dtheta.abs() < 0.03, "theta {theta}: {d:?}");
            let p = w.true_pose("a").unwrap();
            let moved = ((p.x - 0.5).powi(2) + (p.y - 0.5).powi(2)).sqrt();
            assert!((moved - 0.05).abs() < 0.01);
            // In the table frame, along the object's x axis.
            assert!(((p.x - 0.5) * theta.cos() + (p.y - 0.5) * theta.sin() - moved).abs() < 0.003);
        }
    }

    #[test]
    fn push_minus_y_moves_toward_minus_y_and_rot_plus_turns_counter_clockwise() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        // Each primitive on a fresh world.
        let push = |primitive: Primitive| {
            let settings = WorldSettings::default();
            let mut w = World::new(scene.clone(), settings, &StepBound::UNBOUNDED).unwrap();
            w.apply_primitive("a", primitive, None, &StepBound::UNBOUNDED)
                .unwrap()
                .displacement
                .unwrap()
        };
        let d = push(Primitive::PushNegY);
        assert!(d.dy < -0.03 && d.dx.abs() < 0.005, "{d:?}");
        let d = push(Primitive::RotPos);
        assert!(d.dtheta > 0.1, "rot+ {d:?}");
        let d = push(Primitive::RotNeg);
        assert!(d.dtheta < -0.1, "rot- {d:?}");
    }

    #[test]
    fn pushing_one_object_into_another_moves_both() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.4, 0.5, 0.0), boxed("b", 0.4 + 0.125, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        let out = w
            .apply_primitive("a", Primitive::PushPosX, Some(0.06), &StepBound::UNBOUNDED)
            .unwrap();
        let a = w.true_pose("a").unwrap();
        let b = w.true_pose("b").unwrap();
        assert!(a.x - 0.4 > 0.04, "a {a:?}");
        assert!(b.x - 0.525 > 0.03, "b {b:?}");
        assert!(b.x - a.x >= 0.119, "overlap {a:?} {b:?}");
        assert!(out.observation.objects.iter().all(|o| o.on_table));
    }

    #[test]
    fn fixed_obstacles_stay_and_cannot_be_pushed() {
        let mut wall = boxed("wall", 0.6, 0.5, 0.0);
        wall.movable = false;
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.45, 0.5, 0.0), wall],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        assert_eq!(
            w.apply_primitive("wall", Primitive::PushNegX, None, &StepBound::UNBOUNDED)
                .unwrap_err(),
            PhysicsError::FixedObstacle("wall".into())
        );
        w.apply_primitive("a", Primitive::PushPosX, Some(0.08), &StepBound::UNBOUNDED)
            .unwrap();
        let wall = w.true_pose("wall").unwrap();
        assert!(
            (wall.x - 0.6).abs() < 1e-6 && (wall.y - 0.5).abs() < 1e-6,
            "{wall:?}"
        );
        let a = w.true_pose("a").unwrap();
        assert!(a.x < 0.6 - 0.119, "pushed through the wall: {a:?}");
        assert_eq!(
            w.apply_primitive("nope", Primitive::PushPosX, None, &StepBound::UNBOUNDED)
                .unwrap_err(),
            PhysicsError::UnknownObject("nope".into())
        );
    }

    #[test]
    fn tip_path_pushes_what_it_meets() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        let path = TipPath::straight([0.5, 0.3], [0.5, 0.48], 0.1);
        let out = w
            .apply_tip_path(&path, Some("a"), &StepBound::UNBOUNDED)
            .unwrap();
        let d = out.displacement.unwrap();
        assert!((d.dy - 0.03).abs() < 0.006 && d.dx.abs() < 0.003, "{d:?}");
    }
}
