//! A push the planner may take, as the greedy steps rate it.

use crate::pose::Pose;
use crate::tree::Action;

/// A push the planner may take from a node: what it gains under the step's rating, the action,
/// and where the model says it leaves the pushed object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Candidate {
    /// The gain the rating gives it (larger is better).
    pub(crate) gain: f64,
    /// The push.
    pub(crate) action: Action,
    /// The pushed object's pose after it.
    pub(crate) to: Pose,
}
