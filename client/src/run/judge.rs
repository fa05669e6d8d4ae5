//! The loop's own judgement of a state, with the planner core and the learned models: the
//! objective, the constraints (with the plans' clearance), and one-push predictions (Eq. 7).
//! The loop uses it to re-predict the remaining plan from each observed state, which needs no
//! round trip to the planner.

use crate::scenario::{PoseSpec, Scenario};
use std::collections::BTreeMap;
use taskspace_core::{Action, Pose, Primitive, Problem};
use taskspace_proto::{PlanJob, v1};

/// The scenario's problem with the learned models.
pub struct Judge {
    problem: Problem,
}

impl Judge {
    /// The judge of `request` (the loop's first plan request: scene, objective, models and
    /// clearance).
    pub fn new(request: &v1::PlanRequest) -> anyhow::Result<Judge> {
        let job = PlanJob::try_from(request)?;
        Ok(Judge {
            problem: job.problem,
        })
    }

    /// The poses in the problem's object order; objects not observed keep their start pose.
    fn poses(&self, observed: &BTreeMap<String, PoseSpec>) -> Vec<Pose> {
        self.problem
            .scene
            .objects
            .iter()
            .zip(&self.problem.start.poses)
            .map(|(o, start)| {
                observed
                    .get(&o.id)
                    .map_or(*start, |p| Pose::new(p.x, p.y, p.theta))
            })
            .collect()
    }

    fn index(&self, id: &str) -> Option<usize> {
        self.problem.scene.objects.iter().position(|o| o.id == id)
    }

    /// The objective at `observed`.
    pub fn cost(&self, observed: &BTreeMap<String, PoseSpec>) -> f64 {
        self.problem.objective.cost(&self.poses(observed))
    }

    /// True when `observed` satisfies the constraints (Eq. 4).
    pub fn valid(&self, observed: &BTreeMap<String, PoseSpec>) -> bool {
        self.problem.constraints.is_valid(&self.poses(observed))
    }

    /// The ids of the objects in a broken constraint.
    pub fn culprits(&self, observed: &BTreeMap<String, PoseSpec>) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for v in self.problem.constraints.violations(&self.poses(observed)) {
            let objects = match v {
                taskspace_core::Violation::OffTable { object } => vec![object],
                taskspace_core::Violation::Overlap { object, other } => match other {
                    taskspace_core::Other::Object(j) => vec![object, j],
                    taskspace_core::Other::Obstacle(_) => vec![object],
                },
            };
            for i in objects {
                let id = &self.problem.scene.objects[i].id;
                if !out.contains(id) {
                    out.push(id.clone());
                }
            }
        }
        out
    }

    /// Where one push of `primitive` moves `object` from its observed pose.
    pub fn predict(
        &self,
        observed: &BTreeMap<String, PoseSpec>,
        object: &str,
        primitive: Primitive,
    ) -> Option<PoseSpec> {
        let i = self.index(object)?;
        let p = self.problem.models[i].predict(&self.poses(observed)[i], primitive);
        Some(PoseSpec {
            x: p.x,
            y: p.y,
            theta: p.theta,
        })
    }

    /// A push of an object in a broken constraint whose predicted end is a valid state, the
    /// cheapest such: `(object, primitive)`.
    pub fn recovery_push(
        &self,
        scenario: &Scenario,
        observed: &BTreeMap<String, PoseSpec>,
    ) -> Option<(String, Primitive)> {
        let mut best: Option<(f64, String, Primitive)> = None;
        for id in self.culprits(observed) {
            if !scenario.objects.iter().any(|o| o.id == id && o.movable) {
                continue;
            }
            for p in Primitive::ALL {
                let Some(to) = self.predict(observed, &id, p) else {
                    continue;
                };
                let mut trial = observed.clone();
                trial.insert(id.clone(), to);
                let cost = self.cost(&trial);
                if self.valid(&trial) && best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, id.clone(), p));
                }
            }
        }
        best.map(|(_, id, p)| (id, p))
    }

    /// Feedback toward a waypoint: the valid push of `object` from its observed pose whose
    /// one-push prediction lands nearest `waypoint` (a world pose the plan predicted), with
    /// that prediction and its distance in pushes (position over the object's longest push,
    /// plus turn over its largest turn; disks have no turn). `None` when no push is valid.
    pub fn track(
        &self,
        observed: &BTreeMap<String, PoseSpec>,
        object: &str,
        waypoint: &PoseSpec,
    ) -> Option<(Primitive, PoseSpec, f64)> {
        let i = self.index(object)?;
        let poses = self.poses(observed);
        let model = &self.problem.models[i];
        let step = model.max_translation().max(1e-9);
        let turn = model.max_turn().max(1e-9);
        let disk = matches!(
            self.problem.scene.objects[i].shape,
            taskspace_core::Shape::Disk { .. }
        );
        let w = Pose::new(waypoint.x, waypoint.y, waypoint.theta);
        let mut best: Option<(Primitive, PoseSpec, f64)> = None;
        for p in Primitive::ALL {
            let action = Action {
                object: i,
                primitive: p,
            };
            let to = self.problem.predict(&poses, action);
            if !self.problem.push_valid(&poses, action, &to) {
                continue;
            }
            let mut d = (to.x - w.x).hypot(to.y - w.y) / step;
            if !disk {
                d += taskspace_core::pose::wrap_angle(to.theta - w.theta).abs() / turn;
            }
            if best.as_ref().is_none_or(|b| d < b.2) {
                let spec = PoseSpec {
                    x: to.x,
                    y: to.y,
                    theta: to.theta,
                };
                best = Some((p, spec, d));
            }
        }
        best
    }

    /// Closed-loop descent on the objective: the first push of the best sequence of one or two
    /// valid pushes (any objects) from `observed`, by predicted cost, with its predicted
    /// gain. Two pushes find pairs a single push cannot (a turn and a counter-turn that leave a
    /// smaller net turn); the first push must not raise the predicted cost, so a run stopped
    /// between the two is no worse. `None` when nothing lowers the predicted cost.
    pub fn descent(
        &self,
        observed: &BTreeMap<String, PoseSpec>,
    ) -> Option<(String, Primitive, f64)> {
        let poses = self.poses(observed);
        let now = self.problem.objective.cost(&poses);
        let mut best: Option<(Action, f64)> = None;
        let mut consider = |first: Action, cost: f64| {
            if cost < now - 1e-12 && best.is_none_or(|b| cost < b.1) {
                best = Some((first, cost));
            }
        };
        for first in self.valid_pushes(&poses) {
            let mut one = poses.clone();
            one[first.0.object] = first.1;
            let after_one = self.problem.objective.cost(&one);
            if after_one > now {
                continue;
            }
            consider(first.0, after_one);
            for second in self.valid_pushes(&one) {
                let mut two = one.clone();
                two[second.0.object] = second.1;
                consider(first.0, self.problem.objective.cost(&two));
            }
        }
        best.map(|(a, cost)| {
            (
                self.problem.scene.objects[a.object].id.clone(),
                a.primitive,
                now - cost,
            )
        })
    }

    /// Every push valid from `poses`, with where it ends.
    fn valid_pushes(&self, poses: &[Pose]) -> Vec<(Action, Pose)> {
        let mut out = Vec::new();
        for object in 0..poses.len() {
            for primitive in Primitive::ALL {
                let action = Action { object, primitive };
                let to = self.problem.predict(poses, action);
                if self.problem.push_valid(poses, action, &to) {
                    out.push((action, to));
                }
            }
        }
        out
    }

    /// The largest distance (m) of any object from its pose in `target`.
    pub fn distance(&self, a: &BTreeMap<String, PoseSpec>, b: &BTreeMap<String, PoseSpec>) -> f64 {
        a.iter()
            .filter_map(|(id, p)| b.get(id).map(|q| (p.x - q.x).hypot(p.y - q.y)))
            .fold(0.0, f64::max)
    }
}
