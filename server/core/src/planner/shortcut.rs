//! Plan shortcutting: drops pushes that do not help, and pairs of pushes that undo each other,
//! re-validating every remaining step — so plans stay short (the paper needed 114 pushes for
//! TSet 6; a tree path wanders).

use crate::plan::Plan;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::problem::Problem;
use crate::tree::Action;

/// A shorter plan no costlier than `plan`, every step valid.
pub fn shortcut(problem: &Problem, plan: Plan) -> Plan {
    let mut actions = plan.actions();
    let mut cost = plan.cost;
    for _ in 0..4 {
        let before = actions.len();
        drop_single(problem, &mut actions, &mut cost);
        drop_opposite_pairs(problem, &mut actions, &mut cost);
        if actions.len() == before {
            break;
        }
    }
    Plan::replay(problem, &actions).unwrap_or(plan)
}

/// Configurations before each step (and after the last).
fn states(problem: &Problem, actions: &[Action]) -> Vec<Vec<Pose>> {
    let mut out = Vec::with_capacity(actions.len() + 1);
    let mut poses = problem.start.poses.clone();
    out.push(poses.clone());
    for &a in actions {
        poses[a.object] = problem.predict(&poses, a);
        out.push(poses.clone());
    }
    out
}

/// Replays `actions` from `poses`; the end cost if every push stays valid.
fn replay_cost(problem: &Problem, poses: &[Pose], actions: &[Action]) -> Option<f64> {
    let mut poses = poses.to_vec();
    for &a in actions {
        let to = problem.predict(&poses, a);
        if !problem.push_valid(&poses, a, &to) {
            return None;
        }
        poses[a.object] = to;
    }
    Some(problem.objective.cost(&poses))
}

/// One pass from the last step to the first, dropping each step whose removal keeps the plan
/// valid and no costlier. Steps before the one tried are unchanged, so their states are reused.
fn drop_single(problem: &Problem, actions: &mut Vec<Action>, cost: &mut f64) {
    let before = states(problem, actions);
    for k in (0..actions.len()).rev() {
        if let Some(c) = replay_cost(problem, &before[k], &actions[k + 1..])
            && c <= *cost + 1e-12
        {
            actions.remove(k);
            *cost = c;
        }
    }
}

/// Drops pairs of pushes on one object by opposite primitives (push+x then push−x, …), which
/// nearly cancel, when the plan stays valid and no costlier without them.
fn drop_opposite_pairs(problem: &Problem, actions: &mut Vec<Action>, cost: &mut f64) {
    let mut k = actions.len();
    while k > 0 {
        k -= 1;
        if k >= actions.len() {
            continue;
        }
        let a = actions[k];
        let Some(l) = (k + 1..actions.len()).find(|&l| {
            actions[l].object == a.object && actions[l].primitive == opposite(a.primitive)
        }) else {
            continue;
        };
        let mut without = actions.clone();
        without.remove(l);
        without.remove(k);
        let start = states(problem, &actions[..k])
            .pop()
            .expect("states holds the start");
        if let Some(c) = replay_cost(problem, &start, &without[k..])
            && c <= *cost + 1e-12
        {
            *actions = without;
            *cost = c;
        }
    }
}

fn opposite(p: Primitive) -> Primitive {
    match p {
        Primitive::PushPosX => Primitive::PushNegX,
        Primitive::PushNegX => Primitive::PushPosX,
        Primitive::PushPosY => Primitive::PushNegY,
        Primitive::PushNegY => Primitive::PushPosY,
        Primitive::RotPos => Primitive::RotNeg,
        Primitive::RotNeg => Primitive::RotPos,
    }
}
