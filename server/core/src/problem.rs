//! A planning problem: a scene, its start, the objective and the models, with the constraints
//! built once.

use crate::action_model::ActionModel;
use crate::constraints::Constraints;
use crate::kept_target::KeptTarget;
use crate::objective::Objective;
use crate::pose::Pose;
use crate::scene::{Configuration, Scene};
use crate::tree::Action;

/// Why a problem cannot be assembled (the edge validates requests first; these guard the
/// core's own invariants).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// The start has a different number of poses than the scene has movable objects.
    #[error("the start has {got} poses for {want} movable objects")]
    StartSize {
        /// Poses given.
        got: usize,
        /// Objects in the scene.
        want: usize,
    },
    /// The kept target has a different number of poses than the scene has movable objects.
    #[error("the kept target has {got} poses for {want} movable objects")]
    TargetSize {
        /// Poses given.
        got: usize,
        /// Objects in the scene.
        want: usize,
    },
    /// The models are not one per movable object.
    #[error("{got} action models for {want} movable objects")]
    ModelCount {
        /// Models given.
        got: usize,
        /// Objects in the scene.
        want: usize,
    },
    /// There is nothing to push.
    #[error("the scene has no movable object")]
    NothingMovable,
}

/// Everything the planner needs to know.
pub struct Problem {
    /// The table, objects and obstacles.
    pub scene: Scene,
    /// The start configuration.
    pub start: Configuration,
    /// What to minimise.
    pub objective: Objective,
    /// One action model per movable object, indexed like the scene's objects.
    pub models: Vec<ActionModel>,
    /// Eq. 4, with the pusher disk.
    pub constraints: Constraints,
    /// The arrangement to repair toward, when this is a replan of an earlier plan.
    pub kept_target: Option<KeptTarget>,
}

impl Problem {
    /// Assembles a problem, checking that the start and the models fit the scene.
    pub fn new(
        scene: Scene,
        start: Configuration,
        objective: Objective,
        models: Vec<ActionModel>,
        pusher_radius: f64,
    ) -> Result<Problem, ProblemError> {
        let want = scene.objects.len();
        if want == 0 {
            return Err(ProblemError::NothingMovable);
        }
        if start.len() != want {
            return Err(ProblemError::StartSize {
                got: start.len(),
                want,
            });
        }
        if models.len() != want {
            return Err(ProblemError::ModelCount {
                got: models.len(),
                want,
            });
        }
        let constraints = Constraints::new(&scene, pusher_radius);
        Ok(Problem {
            scene,
            start,
            objective,
            models,
            constraints,
            kept_target: None,
        })
    }

    /// Makes this a repair toward `target` (see [`KeptTarget`]).
    pub fn set_kept_target(&mut self, target: KeptTarget) -> Result<(), ProblemError> {
        let want = self.objects();
        if target.poses.len() != want {
            return Err(ProblemError::TargetSize {
                got: target.poses.len(),
                want,
            });
        }
        self.kept_target = Some(target);
        Ok(())
    }

    /// Keeps every push at least `clearance` from the table's edge and from everything else
    /// (see [`Constraints::set_clearance`]).
    pub fn set_clearance(&mut self, clearance: f64) {
        self.constraints.set_clearance(clearance);
    }

    /// Number of movable objects.
    pub fn objects(&self) -> usize {
        self.scene.objects.len()
    }

    /// The pose `action` is predicted to move its object to from `poses` (Eq. 7).
    pub fn predict(&self, poses: &[Pose], action: Action) -> Pose {
        self.models[action.object].predict_fraction(
            &poses[action.object],
            action.primitive,
            action.fraction,
        )
    }

    /// True when `action` from `poses`, ending at `to`, satisfies the constraints all along.
    pub fn push_valid(&self, poses: &[Pose], action: Action, to: &Pose) -> bool {
        self.constraints
            .push_valid(poses, action.object, action.primitive, to)
    }
}
