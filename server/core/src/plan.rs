//! Plans: ordered pushes with the poses they are predicted to reach.

use crate::pose::Pose;
use crate::problem::Problem;
use crate::tree::Action;

/// One push of a plan and the pose its object is predicted to reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// What to push, with which primitive.
    pub action: Action,
    /// The pushed object's predicted pose after the push.
    pub predicted: Pose,
    /// The objective at the predicted state after the push: a plan whose step costs climb
    /// passes through disorder, which execution error makes risky.
    pub cost: f64,
}

/// A sequence of pushes from the start, validated step by step against the constraints.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The pushes, in order.
    pub steps: Vec<Step>,
    /// The predicted configuration at the end.
    pub end: Vec<Pose>,
    /// The objective at the end.
    pub cost: f64,
}

impl Plan {
    /// The empty plan: stay at the start.
    pub fn empty(problem: &Problem) -> Plan {
        let end = problem.start.poses.clone();
        let cost = problem.objective.cost(&end);
        Plan {
            steps: Vec::new(),
            end,
            cost,
        }
    }

    /// Replays `actions` from the start with the models; `None` if any push breaks the
    /// constraints along its motion.
    pub fn replay(problem: &Problem, actions: &[Action]) -> Option<Plan> {
        let plan = Plan::replay_prefix(problem, actions);
        (plan.len() == actions.len()).then_some(plan)
    }

    /// The longest valid prefix of `actions` replayed from the start: the warm start of a
    /// repair, whose later pushes may have been invalidated by execution error.
    pub fn replay_prefix(problem: &Problem, actions: &[Action]) -> Plan {
        let mut poses = problem.start.poses.clone();
        let mut steps = Vec::with_capacity(actions.len());
        for &action in actions {
            let to = problem.predict(&poses, action);
            if !problem.push_valid(&poses, action, &to) {
                break;
            }
            poses[action.object] = to;
            steps.push(Step {
                action,
                predicted: to,
                cost: problem.objective.cost(&poses),
            });
        }
        let cost = problem.objective.cost(&poses);
        Plan {
            steps,
            end: poses,
            cost,
        }
    }

    /// The actions of the plan.
    pub fn actions(&self) -> Vec<Action> {
        self.steps.iter().map(|s| s.action).collect()
    }

    /// Number of pushes.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// True for the empty plan.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }
}
