//! What bounds the work of one call that steps the physics ([`StepBound`]), and the one place
//! the world steps, checking it first.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::World;
use crate::error::{Interruption, PhysicsError, Result};
use crate::tip_path::TipPath;

/// What bounds the work of one call that steps the physics, checked before every step: a
/// push's simulated time, a wall-clock deadline, and flags set from outside (the caller went
/// away, the server shuts down). [`StepBound::UNBOUNDED`] (also `Default`): none of them, as
/// for local replays, benches and tests.
#[derive(Clone, Debug, Default)]
pub struct StepBound {
    /// Longest tip path accepted, simulated seconds (checked before stepping), and the bound
    /// on the whole push's simulated time with the lift and settling (checked while stepping).
    pub max_sim_s: Option<f64>,
    /// Stop when this instant has passed.
    pub deadline: Option<Instant>,
    /// Stop when set: the caller went away.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Stop when set: the server is shutting down.
    pub shutdown: Option<Arc<AtomicBool>>,
}

/// Longest settling after a push (or after building a world), simulated seconds.
pub(super) const MAX_SETTLE: f64 = 3.0;
/// Simulated seconds a push may take beyond its tip path: the lift and the settling.
const AFTER_PATH_S: f64 = MAX_SETTLE + 1.0;

impl StepBound {
    /// No bound at all: no simulated-time limit, no deadline, no flags.
    pub const UNBOUNDED: StepBound = StepBound {
        max_sim_s: None,
        deadline: None,
        cancel: None,
        shutdown: None,
    };

    /// Refuses to go on `sim_s` simulated seconds into the work when a flag is set, the
    /// deadline has passed or the simulated time is spent.
    fn check(&self, sim_s: f64) -> Result<()> {
        let why = if self
            .shutdown
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            Interruption::Shutdown
        } else if self
            .cancel
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            Interruption::Cancelled
        } else if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Interruption::Deadline
        } else if self.max_sim_s.is_some_and(|m| sim_s > m + AFTER_PATH_S) {
            Interruption::SimTime
        } else {
            return Ok(());
        };
        Err(PhysicsError::Interrupted { why, sim_s })
    }

    /// Refuses a tip path longer than `max_sim_s` before any step, naming `field`.
    pub(super) fn admit(
        &self,
        path: &TipPath,
        field: &str,
        what: impl FnOnce() -> String,
    ) -> Result<()> {
        match self.max_sim_s {
            Some(max) if path.duration() > max => Err(PhysicsError::invalid(
                field,
                format!(
                    "{} lasts {:.4e} s simulated, more than this server's limit of {max} s",
                    what(),
                    path.duration()
                ),
            )),
            _ => Ok(()),
        }
    }
}

impl World {
    /// One physics step, unless `bound` says stop (`t0`: the simulated time the push began).
    pub(super) fn step(&mut self, bound: &StepBound, t0: f64) -> Result<()> {
        bound.check(self.sim_time - t0)?;
        self.physics.step_with_events(&self.hooks, &());
        self.sim_time += self.settings.dt;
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
    use crate::tip_path::TipPath;
    use crate::world::{StepBound, World};

    #[test]
    fn a_bounded_push_is_refused_when_too_long_and_stops_when_told() {
        let scene = SceneSpec {
            table: table(),
            objects: vec![boxed("a", 0.5, 0.5, 0.0)],
        };
        let mut w = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED).unwrap();
        let bound = StepBound {
            max_sim_s: Some(60.0),
            ..StepBound::UNBOUNDED
        };
        let slow = TipPath::straight([0.5, 0.3], [0.5, 0.48], 1e-6);
        let e = w.apply_tip_path(&slow, None, &bound).unwrap_err();
        assert!(e.to_string().starts_with("waypoints[1].t"), "{e}");
        assert_eq!(w.sim_time(), 0.0, "refused before any step");

        let flag = Arc::new(AtomicBool::new(true));
        let cancelled = StepBound {
            cancel: Some(flag),
            ..StepBound::UNBOUNDED
        };
        let path = TipPath::straight([0.5, 0.3], [0.5, 0.48], 0.1);
        let e = w.apply_tip_path(&path, Some("a"), &cancelled).unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Cancelled,
                ..
            }
        ));
        let late = StepBound {
            deadline: Some(Instant::now()),
            ..StepBound::UNBOUNDED
        };
        let e = w
            .apply_primitive("a", Primitive::PushPosX, None, &late)
            .unwrap_err();
        assert!(matches!(
            e,
            PhysicsError::Interrupted {
                why: Interruption::Deadline,
                ..
            }
        ));
        // The world still pushes afterwards.
        w.apply_primitive("a", Primitive::PushPosX, None, &StepBound::UNBOUNDED)
            .unwrap();
    }
}
