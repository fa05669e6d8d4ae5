//! A kept target: the arrangement an earlier plan committed to, sent back with a replan from an
//! observed state so the planner *repairs* toward it instead of starting over (the closed loop,
//! Sect. IV: replanning when execution drifts from the prediction).

use crate::pose::Pose;
use crate::tree::Action;

/// What a repair is given: where every movable object should end, and the pushes of the earlier
/// plan not yet executed (its order of work).
#[derive(Clone, Debug, PartialEq)]
pub struct KeptTarget {
    /// One pose per movable object, indexed like the scene's objects.
    pub poses: Vec<Pose>,
    /// The earlier plan's remaining pushes, tried first from the new start: if they are still
    /// valid and still reach the target, they are the repair.
    pub warm_start: Vec<Action>,
}
