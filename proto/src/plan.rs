//! Core results → wire messages.

use crate::error::clip;
use crate::models::primitive_to;
use crate::v1;
use taskspace_core::{
    Objective, Other, Plan, PlannerStatus, Pose, Reliability, Scene, StopReason, TermKind,
    Violation,
};

/// The wire pose of a core pose.
pub fn pose_to(p: &Pose) -> v1::Pose2 {
    v1::Pose2 {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// The wire term kind.
pub fn term_kind_to(k: TermKind) -> v1::TermKind {
    match k {
        TermKind::Spread => v1::TermKind::Spread,
        TermKind::Distance => v1::TermKind::Distance,
        TermKind::Centroid => v1::TermKind::Centroid,
        TermKind::Align => v1::TermKind::Align,
    }
}

/// The weighted cost of each term at `poses`.
pub fn term_costs(objective: &Objective, poses: &[Pose]) -> Vec<v1::TermCost> {
    objective
        .breakdown(poses)
        .into_iter()
        .enumerate()
        .map(|(i, (kind, cost))| v1::TermCost {
            index: i as u32,
            kind: term_kind_to(kind) as i32,
            cost,
        })
        .collect()
}

/// The wire reliability.
pub fn reliability_to(r: &Reliability) -> v1::Reliability {
    v1::Reliability {
        probability: r.probability,
        tolerance: r.tolerance,
        samples: r.samples as u32,
    }
}

/// A plan with object ids, predicted poses, step costs, its cost breakdown and, when
/// estimated, its reliability.
pub fn plan_to(
    scene: &Scene,
    objective: &Objective,
    plan: &Plan,
    reliability: Option<&Reliability>,
) -> v1::Plan {
    v1::Plan {
        steps: plan
            .steps
            .iter()
            .map(|s| v1::Step {
                object_id: scene.objects[s.action.object].id.clone(),
                primitive: primitive_to(s.action.primitive) as i32,
                predicted: Some(pose_to(&s.predicted)),
                predicted_cost: s.cost,
                fraction: if s.action.is_partial() {
                    s.action.fraction
                } else {
                    0.0
                },
            })
            .collect(),
        cost: plan.cost,
        terms: term_costs(objective, &plan.end),
        final_poses: scene
            .objects
            .iter()
            .zip(&plan.end)
            .map(|(o, p)| v1::ObjectPose {
                id: o.id.clone(),
                pose: Some(pose_to(p)),
            })
            .collect(),
        reliability: reliability.map(reliability_to),
    }
}

/// The wire status.
pub fn status_to(s: PlannerStatus) -> v1::PlannerStatus {
    match s {
        PlannerStatus::ExactSolution => v1::PlannerStatus::ExactSolution,
        PlannerStatus::ApproximateSolution => v1::PlannerStatus::ApproximateSolution,
        PlannerStatus::NoImprovement => v1::PlannerStatus::NoImprovement,
        PlannerStatus::Timeout => v1::PlannerStatus::Timeout,
        PlannerStatus::InvalidStart => v1::PlannerStatus::InvalidStart,
        PlannerStatus::Cancelled => v1::PlannerStatus::Cancelled,
    }
}

/// The wire stop reason.
pub fn reason_to(r: StopReason) -> v1::StopReason {
    match r {
        StopReason::Budget => v1::StopReason::Budget,
        StopReason::MaxNodes => v1::StopReason::MaxNodes,
        StopReason::TargetCost => v1::StopReason::TargetCost,
        StopReason::Cancelled => v1::StopReason::CancelledByClient,
        StopReason::NotStarted => v1::StopReason::NotStarted,
        StopReason::Stalled => v1::StopReason::Stalled,
    }
}

/// Most violations listed in one response (`PlanFinished`, `EvaluateResponse`): an invalid
/// start of 500 overlapping objects has 124 750 pairs, which would make one message far larger
/// than a client accepts. The first ones are listed; `valid` and the status say the rest.
pub const MAX_VIOLATIONS: usize = 100;

/// The first [`MAX_VIOLATIONS`] broken constraints on the wire.
pub fn violations_to(scene: &Scene, violations: &[Violation]) -> Vec<v1::Violation> {
    violations
        .iter()
        .take(MAX_VIOLATIONS)
        .map(|v| violation_to(scene, v))
        .collect()
}

/// A broken constraint, with ids and a readable message.
pub fn violation_to(scene: &Scene, v: &Violation) -> v1::Violation {
    match *v {
        Violation::OffTable { object } => {
            let id = scene.objects[object].id.clone();
            v1::Violation {
                kind: v1::ViolationKind::OffTable as i32,
                message: format!("{} is not wholly on the table", clip(&id)),
                object_id: id,
                other_id: String::new(),
            }
        }
        Violation::Overlap { object, other } => {
            let id = scene.objects[object].id.clone();
            let other_id = match other {
                Other::Object(j) => scene.objects[j].id.clone(),
                Other::Obstacle(k) => scene.obstacles[k].id.clone(),
            };
            v1::Violation {
                kind: v1::ViolationKind::Overlap as i32,
                message: format!("{} overlaps {}", clip(&id), clip(&other_id)),
                object_id: id,
                other_id,
            }
        }
    }
}
