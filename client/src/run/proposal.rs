//! The plans a planner proposes to the loop, typed: the stream's improvements and final
//! message with primitives as [`Primitive`]s and the status as the wire enum, not strings.
//! A [`Proposal`] is what the loop weighs (`choice.rs`), holds while it asks again, and
//! adopts as its remaining plan; it is neither the wire's `Plan`, the planner core's, nor
//! PLAN.json (`PlanFile`).

use crate::plan::pose_of;
use crate::scenario::Pose;
use std::collections::BTreeMap;
use taskspace_core::Primitive;
use taskspace_proto::kept_target::fraction_from;
use taskspace_proto::models::primitive_from;
use taskspace_proto::v1;

/// One push of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedStep {
    /// The object pushed.
    pub object: String,
    /// The primitive.
    pub primitive: Primitive,
    /// The pushed object's pose the plan predicts after this push.
    pub predicted: Pose,
    /// The objective the plan predicts after this push.
    pub cost: f64,
    /// The share of the primitive's full push, in (0, 1] (1: a whole push).
    pub fraction: f64,
}

impl PlannedStep {
    /// The step as a request's warm start carries it.
    pub fn to_wire(&self) -> v1::Step {
        v1::Step {
            object_id: self.object.clone(),
            primitive: taskspace_proto::models::primitive_to(self.primitive) as i32,
            predicted: Some(pose_to(&self.predicted)),
            predicted_cost: self.cost,
            fraction: if self.fraction < 1.0 {
                self.fraction
            } else {
                0.0
            },
        }
    }
}

/// A plan the planner proposed, as the loop weighs and executes it.
#[derive(Clone, Debug)]
pub struct Proposal {
    /// The planner's status.
    pub status: v1::PlannerStatus,
    /// Why the planner stopped.
    pub reason: v1::StopReason,
    /// The pushes, in order.
    pub steps: Vec<PlannedStep>,
    /// The predicted cost at the end: the target arrangement's.
    pub cost: f64,
    /// The target arrangement: every movable object's predicted pose at the end.
    pub target: BTreeMap<String, Pose>,
    /// The planner's Monte Carlo reliability estimate, if asked for.
    pub reliability: Option<v1::Reliability>,
    /// The planner's own time, seconds.
    pub seconds: f64,
}

impl TryFrom<v1::PlanFinished> for Proposal {
    type Error = anyhow::Error;

    fn try_from(f: v1::PlanFinished) -> anyhow::Result<Proposal> {
        let mut plan = Proposal::from_wire(f.plan.unwrap_or_default())?;
        plan.status = v1::PlannerStatus::try_from(f.status).unwrap_or_default();
        plan.reason = v1::StopReason::try_from(f.reason).unwrap_or_default();
        plan.seconds = f.elapsed_s;
        Ok(plan)
    }
}

impl Proposal {
    /// A plan as the stream carries it (an improvement or the final plan), with the status of
    /// an improvement: a plan that lowers the cost, the search still going.
    pub fn from_wire(plan: v1::Plan) -> anyhow::Result<Proposal> {
        let steps = plan
            .steps
            .iter()
            .enumerate()
            .map(|(k, s)| {
                Ok(PlannedStep {
                    object: s.object_id.clone(),
                    primitive: primitive_from(&format!("plan.steps[{k}].primitive"), s.primitive)?,
                    predicted: pose_of(s.predicted),
                    cost: s.predicted_cost,
                    fraction: fraction_from(&format!("plan.steps[{k}].fraction"), s.fraction)?,
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Proposal {
            status: v1::PlannerStatus::ApproximateSolution,
            reason: v1::StopReason::Unspecified,
            steps,
            cost: plan.cost,
            target: plan
                .final_poses
                .iter()
                .map(|o| (o.id.clone(), pose_of(o.pose)))
                .collect(),
            reliability: plan.reliability,
            seconds: 0.0,
        })
    }

    /// The highest predicted cost on the plan's path, the state it starts from (`now`)
    /// included: where the loop would be left if it had to stop mid-plan.
    pub fn peak(&self, now: f64) -> f64 {
        self.steps.iter().map(|s| s.cost).fold(now, f64::max)
    }

    /// The Monte Carlo reliability, 0 when the planner gave none.
    pub fn probability(&self) -> f64 {
        self.reliability.map_or(0.0, |r| r.probability)
    }
}

/// The wire pose.
pub fn pose_to(p: &Pose) -> v1::Pose2 {
    v1::Pose2 {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// The wire form of a target arrangement.
pub fn target_to(target: &BTreeMap<String, Pose>) -> Vec<v1::ObjectPose> {
    target
        .iter()
        .map(|(id, p)| v1::ObjectPose {
            id: id.clone(),
            pose: Some(pose_to(p)),
        })
        .collect()
}
