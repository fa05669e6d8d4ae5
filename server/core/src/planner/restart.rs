//! Multi-start DIRECTGD: where a descent starts decides which local minimum it finds (TSet 6's
//! plates stop at mid-edges rather than corners when descending from the start). Restarts
//! perturb the best minimum found so far — a few objects dropped somewhere else on the table
//! (basin hopping) — and the planner keeps the best of the minima. Before connecting, targets
//! of interchangeable objects are reassigned so that each object has the least way to go.

use crate::metric::planar_distance;
use crate::planner::direct_gd::project;
use crate::pose::{Pose, wrap_angle};
use crate::problem::Problem;
use rand::{Rng, RngCore};
use std::f64::consts::PI;

/// `base` with one or two objects moved to random poses on the table, projected onto the
/// constraints with `margin`; `None` when the projection leaves it invalid.
pub fn perturb(
    problem: &Problem,
    base: &[Pose],
    margin: f64,
    rng: &mut dyn RngCore,
) -> Option<Vec<Pose>> {
    let mut poses = base.to_vec();
    let moved = if poses.len() > 1 && rng.random_bool(0.5) {
        2
    } else {
        1
    };
    for _ in 0..moved {
        let i = rng.random_range(0..poses.len());
        poses[i] = random_pose(problem, i, rng);
    }
    project(problem, &mut poses, margin);
    problem.constraints.is_valid(&poses).then_some(poses)
}

/// A pose of object `i` drawn uniformly where its bounding disk fits on the table.
pub fn random_pose(problem: &Problem, i: usize, rng: &mut dyn RngCore) -> Pose {
    let t = problem.scene.table;
    let r = problem.scene.objects[i]
        .shape
        .bounding_radius()
        .min((t.x_max - t.x_min) / 2.0)
        .min((t.y_max - t.y_min) / 2.0);
    Pose::new(
        rng.random_range(t.x_min + r..=t.x_max - r),
        rng.random_range(t.y_min + r..=t.y_max - r),
        rng.random_range(-PI..PI),
    )
}

/// `target` made cheaper to reach from `from` at the same cost: a disk keeps its own
/// orientation (it is symmetric), a box takes the one of its two identical half-turns nearer
/// its own, and objects of one class and shape swap targets when that shortens their way.
pub fn assign(problem: &Problem, from: &[Pose], target: &[Pose]) -> Vec<Pose> {
    let cost = problem.objective.cost(target);
    let mut out = target.to_vec();
    for (i, t) in out.iter_mut().enumerate() {
        *t = nearest_equivalent(problem, i, &from[i], t);
    }
    let objects = &problem.scene.objects;
    for i in 0..out.len() {
        for j in i + 1..out.len() {
            if objects[i].class != objects[j].class || objects[i].shape != objects[j].shape {
                continue;
            }
            let now = planar_distance(&from[i], &out[i]) + planar_distance(&from[j], &out[j]);
            let swapped = planar_distance(&from[i], &out[j]) + planar_distance(&from[j], &out[i]);
            if swapped < now - 1e-9 {
                let mut trial = out.clone();
                trial[i] = nearest_equivalent(problem, i, &from[i], &out[j]);
                trial[j] = nearest_equivalent(problem, j, &from[j], &out[i]);
                if problem.objective.cost(&trial) <= cost + 1e-12 {
                    out = trial;
                }
            }
        }
    }
    if problem.objective.cost(&out) <= cost + 1e-12 {
        out
    } else {
        target.to_vec()
    }
}

/// The pose with `target`'s footprint nearest `from` in orientation.
fn nearest_equivalent(problem: &Problem, i: usize, from: &Pose, target: &Pose) -> Pose {
    let shape = &problem.scene.objects[i].shape;
    let mut t = *target;
    if shape.is_rotationally_symmetric() {
        t.theta = from.theta;
    } else if matches!(shape, crate::shape::Shape::Box { .. })
        && wrap_angle(t.theta - from.theta).abs() > PI / 2.0
    {
        t.theta = wrap_angle(t.theta + PI);
    }
    t
}
