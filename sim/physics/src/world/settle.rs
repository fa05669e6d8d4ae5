//! Settling: after a push (and when a world is built), the world steps until every object is
//! at rest.

use rapier3d::prelude::*;

use super::World;
use super::bound::{MAX_SETTLE, StepBound};
use super::units::SCALE;
use crate::error::Result;

/// Speeds below which the world counts as settled (m/s, rad/s).
const REST_LINEAR: f64 = 0.002;
const REST_ANGULAR: f64 = 0.02;

impl World {
    /// Steps until every awake object is (nearly) at rest for a few steps, then stops them.
    /// They fall asleep by rapier's own rule (0.2 s at rest, set in `build::add_object`): put
    /// to sleep by hand, a body could lose its contacts with the table and fall through it when
    /// the next push woke it.
    pub(super) fn settle(&mut self, bound: &StepBound, t0: f64) -> Result<()> {
        let dt = self.settings.dt;
        let quiet_needed = (0.05 / dt).ceil() as usize;
        let mut quiet = 0;
        let mut t = 0.0;
        while t < MAX_SETTLE {
            let moving = self.bodies.iter().any(|b| {
                let rb = &self.physics.bodies[b.handle];
                rb.is_dynamic()
                    && !rb.is_sleeping()
                    && (rb.linvel().length() as f64 > REST_LINEAR * SCALE
                        || rb.angvel().length() as f64 > REST_ANGULAR)
            });
            if !moving {
                quiet += 1;
                if quiet >= quiet_needed {
                    break;
                }
            } else {
                quiet = 0;
            }
            self.step(bound, t0)?;
            t += dt;
        }
        for b in &self.bodies {
            if let Some(rb) = self.physics.bodies.get_mut(b.handle)
                && rb.is_dynamic()
            {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    use std::time::Instant;

    use super::super::fixtures::{boxed, table};
    use crate::error::{Interruption, PhysicsError};
    use crate::primitive::Primitive;
    use crate::scene::{SceneSpec, WorldSettings};
    use crate::world::{StepBound, World};

    #[test]
    fn settling_a_new_or_reset_world_stops_when_told() {
        // A fuzzed CreateWorld -- plates on a 2.5 cm wide table and a 7.7e-9 m platter -- settled
        // for 38 s of CPU before World::new returned; its settling now honours the bound.
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let cancelled = StepBound {
            cancel: Some(Arc::new(AtomicBool::new(true))),
            ..StepBound::UNBOUNDED
        };
        let Err(e) = World::new(scene.clone(), WorldSettings::default(), &cancelled) else {
            panic!("a cancelled settling still built the world");
        };
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Cancelled,
                ..
            }
        ));
        // A world's push-time limit does not apply to its settling.
        let pushes_only = StepBound {
            max_sim_s: Some(0.0),
            ..StepBound::UNBOUNDED
        };
        let mut w = World::new(scene, WorldSettings::default(), &pushes_only).unwrap();
        let before = w.observe();
        let late = StepBound {
            deadline: Some(Instant::now()),
            ..StepBound::UNBOUNDED
        };
        let e = w.reset(None, Some(9), &late).unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Deadline,
                ..
            }
        ));
        assert_eq!(
            w.observe(),
            before,
            "a failed reset leaves the world as it was"
        );
    }

    #[test]
    fn objects_woken_by_a_push_stay_on_the_table() {
        // Six pushes on tset6's start, found by a random-push stress run: while `settle` put
        // bodies to sleep by hand, rapier lost the sleeping plate's contacts with the table
        // and the next push that woke it let it fall through the middle of the table (74 of
        // 6000 random pushes; 2 of 40 closed-loop runs of tset6 ended "object lost").
        let path = format!("{}/../../scenarios/tset6.json", env!("CARGO_MANIFEST_DIR"));
        let scene = SceneSpec::from_scenario_json(&std::fs::read_to_string(path).unwrap()).unwrap();
        let settings = WorldSettings {
            position_noise: 0.002,
            angle_noise: 0.01,
            seed: 7,
            ..WorldSettings::default()
        };
        let mut w = World::new(scene, settings, &StepBound::UNBOUNDED).unwrap();
        let pushes = [
            ("plate-3", Primitive::PushNegX, 0.047),
            ("plate-1", Primitive::PushNegX, 0.050),
            ("plate-1", Primitive::PushNegY, 0.035),
            ("plate-4", Primitive::RotNeg, 0.050),
            ("plate-4", Primitive::PushNegX, 0.050),
            ("plate-3", Primitive::RotPos, 0.050),
        ];
        for (k, (id, primitive, distance)) in pushes.into_iter().enumerate() {
            let out = w
                .apply_primitive(id, primitive, Some(distance), &StepBound::UNBOUNDED)
                .unwrap();
            for o in &out.observation.objects {
                assert!(
                    o.on_table,
                    "push {k} ({id} {primitive}): {} fell at {:?}",
                    o.id, o.pose
                );
            }
        }
    }
}
