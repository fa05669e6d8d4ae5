//! Plan shortcutting: re-routes objects whose pushes wander, drops pushes that do not help and
//! pairs of pushes that undo each other, re-validating every remaining step — so plans stay
//! short (the paper needed 114 pushes for TSet 6; a tree path wanders).

use crate::fraction::best_partial;
use crate::plan::Plan;
use crate::planner::restart::nearest_equivalent;
use crate::planner::route::{Route, RouteSettings, route};
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::problem::Problem;
use crate::tolerance::{COST_EPS, FRACTION_EPS};
use crate::tree::Action;

/// Most cost-lowering pushes a re-routed object takes at the end of its new route.
const POLISH_PUSHES: usize = 6;

/// A shorter plan, every step valid, no costlier than `plan` but for re-routes that give back
/// at most 1 % of its gain.
/// Ends early, with what it has, once `stop()` turns true.
pub fn shortcut(problem: &Problem, plan: Plan, min_fraction: f64, stop: &dyn Fn() -> bool) -> Plan {
    let mut actions = plan.actions();
    let mut cost = plan.cost;
    let gain = (problem.objective.cost(&problem.start.poses) - cost).max(0.0);
    for _ in 0..4 {
        let before = actions.len();
        reroute_objects(problem, &mut actions, &mut cost, min_fraction, stop);
        if stop() {
            break;
        }
        drop_single(problem, &mut actions, &mut cost, stop);
        drop_opposite_pairs(problem, &mut actions, &mut cost, stop);
        let slack = MERGE_SLACK * gain;
        merge_overshoots(problem, &mut actions, &mut cost, min_fraction, slack, stop);
        if actions.len() == before {
            break;
        }
    }
    Plan::replay(problem, &actions).unwrap_or(plan)
}

/// For each object with more pushes than its straight-line bound needs, most wasteful first:
/// takes all its pushes out and routes it afresh from its start to (the footprint-equivalent
/// of) where the plan left it — at the end of the plan, the others at their final poses —
/// then lets it take a few cost-lowering pushes, whole or of at least `min_fraction` (so it
/// lands where the route only came near); kept when valid, shorter, and giving back at most
/// 1 % of the plan's gain.
fn reroute_objects(
    problem: &Problem,
    actions: &mut Vec<Action>,
    cost: &mut f64,
    min_fraction: f64,
    stop: &dyn Fn() -> bool,
) {
    let settings = RouteSettings {
        partial: false,
        position_tolerance: 0.35,
        turn_tolerance: 0.35,
        max_expansions: 800,
        ..RouteSettings::default()
    };
    // A re-route may give back at most 1 % of what the plan gained: far fewer pushes for a
    // hair of the objective.
    let slack = 0.01 * (problem.objective.cost(&problem.start.poses) - *cost).max(0.0);
    let start = &problem.start.poses;
    let mut order: Vec<(f64, usize)> = (0..problem.objects())
        .map(|i| {
            let end = states(problem, actions)
                .pop()
                .expect("states holds the start");
            let pushes = actions.iter().filter(|a| a.object == i).count() as f64;
            (
                pushes - problem.models[i].straight_line_pushes(&start[i], &end[i]),
                i,
            )
        })
        .filter(|&(waste, _)| waste >= 2.0)
        .collect();
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for (_, i) in order {
        if stop() {
            return;
        }
        let end = states(problem, actions)
            .pop()
            .expect("states holds the start");
        let mut without: Vec<Action> = actions.iter().copied().filter(|a| a.object != i).collect();
        let Some(mut last) = replay_end(problem, start, &without) else {
            continue;
        };
        let goal = nearest_equivalent(problem, i, &start[i], &end[i]);
        let counts_turn = !problem.scene.objects[i].shape.is_rotationally_symmetric();
        let Route::Reached(path) = route(problem, &last, i, &goal, counts_turn, &settings) else {
            continue;
        };
        for (action, to) in &path {
            without.push(*action);
            last[i] = *to;
        }
        polish(problem, &mut without, &mut last, i, min_fraction);
        if without.len() >= actions.len() {
            continue;
        }
        if let Some(c) = replay_cost(problem, start, &without).filter(|c| *c <= *cost + slack) {
            *actions = without;
            *cost = c;
        }
    }
}

/// Pushes of object `i` appended to `actions` ([`POLISH_PUSHES`] at most), each the valid
/// one that lowers the cost most: a whole push or, when `min_fraction` is in (0, 1), one of the
/// length in `[min_fraction, 1)` that lowers it most along its primitive.
fn polish(
    problem: &Problem,
    actions: &mut Vec<Action>,
    poses: &mut [Pose],
    i: usize,
    min_fraction: f64,
) {
    let fractions = min_fraction > 0.0 && min_fraction < 1.0;
    for _ in 0..POLISH_PUSHES {
        let now = problem.objective.cost(poses);
        let mut best: Option<(f64, Action, Pose)> = None;
        for primitive in Primitive::ALL {
            let whole = Action::whole(i, primitive);
            let mut tries = vec![whole];
            if fractions {
                let (f, _) = best_partial(problem, poses, whole, min_fraction);
                if f < 1.0 {
                    tries.push(Action::partial(i, primitive, f));
                }
            }
            for action in tries {
                let to = problem.predict(poses, action);
                let keep = std::mem::replace(&mut poses[i], to);
                let c = problem.objective.cost(poses);
                poses[i] = keep;
                if c < now - COST_EPS
                    && best.is_none_or(|b| c < b.0)
                    && problem.push_valid(poses, action, &to)
                {
                    best = Some((c, action, to));
                }
            }
        }
        let Some((_, action, to)) = best else { return };
        actions.push(action);
        poses[i] = to;
    }
}

/// Replays `actions` from `poses`; the end configuration if every push stays valid.
fn replay_end(problem: &Problem, poses: &[Pose], actions: &[Action]) -> Option<Vec<Pose>> {
    let mut poses = poses.to_vec();
    for &a in actions {
        let to = problem.predict(&poses, a);
        if !problem.push_valid(&poses, a, &to) {
            return None;
        }
        poses[a.object] = to;
    }
    Some(poses)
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
    replay_end(problem, poses, actions).map(|end| problem.objective.cost(&end))
}

/// One pass from the last step to the first, dropping each step whose removal keeps the plan
/// valid and no costlier. Steps before the one tried are unchanged, so their states are reused.
fn drop_single(
    problem: &Problem,
    actions: &mut Vec<Action>,
    cost: &mut f64,
    stop: &dyn Fn() -> bool,
) {
    let before = states(problem, actions);
    for k in (0..actions.len()).rev() {
        if stop() {
            return;
        }
        if let Some(c) = replay_cost(problem, &before[k], &actions[k + 1..])
            && c <= *cost + COST_EPS
        {
            actions.remove(k);
            *cost = c;
        }
    }
}

/// Drops pairs of pushes on one object by opposite primitives (push+x then push−x, …), which
/// nearly cancel, when the plan stays valid and no costlier without them.
fn drop_opposite_pairs(
    problem: &Problem,
    actions: &mut Vec<Action>,
    cost: &mut f64,
    stop: &dyn Fn() -> bool,
) {
    let mut k = actions.len();
    while k > 0 && !stop() {
        k -= 1;
        if k >= actions.len() {
            continue;
        }
        let a = actions[k];
        let Some(l) = (k + 1..actions.len()).find(|&l| {
            actions[l].object == a.object && actions[l].primitive == a.primitive.opposite()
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
            && c <= *cost + COST_EPS
        {
            *actions = without;
            *cost = c;
        }
    }
}

/// What one push fewer may give back when an overshoot is merged, as a share of the plan's
/// gain over the start: the merged push ends a hair off where the pair did.
const MERGE_SLACK: f64 = 0.01;

/// Merges a push and a later fractional push of the opposite primitive on the same object —
/// a whole turn past the goal, then a fraction back, as landing leaves them — into the first
/// push, shortened by what the second took back, when the plan stays valid and gives back at
/// most `slack`; the shortened push keeps at least `min_fraction` of its length.
fn merge_overshoots(
    problem: &Problem,
    actions: &mut Vec<Action>,
    cost: &mut f64,
    min_fraction: f64,
    slack: f64,
    stop: &dyn Fn() -> bool,
) {
    let mut l = actions.len();
    while l > 0 && !stop() {
        l -= 1;
        if l >= actions.len() || actions[l].fraction >= 1.0 {
            continue;
        }
        let back = actions[l];
        let Some(k) = (0..l).rev().find(|&k| {
            actions[k].object == back.object && actions[k].primitive == back.primitive.opposite()
        }) else {
            continue;
        };
        let model = &problem.models[back.object];
        let (m_back, m_fwd) = (
            &model.primitive(back.primitive).mean,
            &model.primitive(actions[k].primitive).mean,
        );
        let along = |m: &crate::pose::Displacement| m.dx.hypot(m.dy).hypot(m.dtheta);
        let shortened =
            actions[k].fraction - back.fraction * along(m_back) / along(m_fwd).max(1e-12);
        if shortened < min_fraction.max(FRACTION_EPS) {
            continue;
        }
        let mut merged = actions.clone();
        merged.remove(l);
        merged[k].fraction = shortened;
        let start = states(problem, &actions[..k])
            .pop()
            .expect("states holds the start");
        if let Some(c) = replay_cost(problem, &start, &merged[k..])
            && c <= *cost + slack
        {
            *actions = merged;
            *cost = c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::planar_distance;
    use crate::planner::route::tests::problem;

    fn spread_pair() -> Problem {
        problem(
            vec![Pose::new(0.4, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        )
    }

    #[test]
    fn a_push_past_the_goal_and_a_fraction_back_become_one_shorter_push() {
        let p = spread_pair();
        let mut actions = vec![
            Action::whole(0, Primitive::PushNegX),
            Action::whole(1, Primitive::PushPosX),
            Action::partial(0, Primitive::PushPosX, 0.3),
        ];
        let mut cost = Plan::replay(&p, &actions).unwrap().cost;
        let pair_end = Plan::replay(&p, &actions).unwrap().end;
        merge_overshoots(&p, &mut actions, &mut cost, 0.1, 0.0, &|| false);
        assert_eq!(actions.len(), 2, "{actions:?}");
        assert_eq!(actions[0].primitive, Primitive::PushNegX);
        assert!((actions[0].fraction - 0.7).abs() < 1e-9, "{actions:?}");
        let merged = Plan::replay(&p, &actions).expect("still valid");
        assert!((merged.cost - cost).abs() < 1e-12);
        assert!(planar_distance(&merged.end[0], &pair_end[0]) < 1e-9);
        // Not below the least fraction: push−x 0.05 then push+x 0.3 back stays as it is.
        let mut short = vec![
            Action::partial(0, Primitive::PushNegX, 0.35),
            Action::partial(0, Primitive::PushPosX, 0.3),
        ];
        let mut c = Plan::replay(&p, &short).unwrap().cost;
        merge_overshoots(&p, &mut short, &mut c, 0.1, 1.0, &|| false);
        assert_eq!(short.len(), 2);
    }

    #[test]
    fn a_wandering_plan_comes_back_shorter_valid_and_no_costlier() {
        let p = spread_pair();
        use Primitive::*;
        // Disk a goes left, but wanders: right and back, up and back, between the useful pushes.
        let a = |prim| Action::whole(0, prim);
        let actions = vec![
            a(PushNegX),
            a(PushPosX),
            a(PushNegX),
            a(PushPosY),
            a(PushNegX),
            a(PushNegY),
            a(PushNegX),
            a(PushNegX),
        ];
        let plan = Plan::replay(&p, &actions).expect("a valid plan");
        let short = shortcut(&p, plan.clone(), 0.1, &|| false);
        assert!(
            short.len() < plan.len(),
            "{} -> {} pushes",
            plan.len(),
            short.len()
        );
        assert!(
            short.cost <= plan.cost + 1e-9,
            "{} -> {}",
            plan.cost,
            short.cost
        );
        // Replayed independently, every step is valid and predicted as the plan says.
        let again = Plan::replay(&p, &short.actions()).expect("every step valid");
        assert!((again.cost - short.cost).abs() < 1e-12);
    }

    #[test]
    fn a_straight_plan_is_left_as_it_is() {
        let p = spread_pair();
        let actions = vec![Action::whole(0, Primitive::PushNegX); 4];
        let plan = Plan::replay(&p, &actions).unwrap();
        let short = shortcut(&p, plan.clone(), 0.1, &|| false);
        assert_eq!(short.len(), plan.len());
        assert!((short.cost - plan.cost).abs() < 1e-12);
    }
}
