//! Multi-start DIRECTGD: where a descent starts decides which local minimum it finds (TSet 6's
//! plates stop at mid-edges rather than corners when descending from the start). Restarts
//! perturb the best minimum found so far — a few objects dropped somewhere else on the table
//! (basin hopping) — and the planner keeps the best of the minima. Before connecting, targets
//! of interchangeable objects are reassigned so that each object has the least way to go.

use crate::metric::planar_distance;
use crate::planner::direct_gd::{DescentSettings, descend, project};
use crate::pose::{Pose, wrap_angle};
use crate::problem::Problem;
use crate::tolerance::{GAIN_EPS, MIN_STEP};
use rand::{Rng, RngCore};
use std::f64::consts::PI;

/// Random poses tried when one object is relocated to the best of them.
const RELOCATION_TRIES: usize = 64;

/// Basin hopping from the minimum `base`: `hops` times, [`perturb`] the best minimum so far and
/// descend again. Of the minima found, those within [`NEAR_EQUAL`] of the cheapest (as a share
/// of its gain over the start) are ranked by how cheaply they are reached from the start — the
/// pushes [`assign`] estimates — and the cheapest to reach is returned: TSet 6's platters may
/// sit anywhere along a segment at equal cost, and where they sit decides what must move
/// out of their way. Run before the first connect, so that the first plan heads for a good
/// minimum rather than the one nearest the start (plates at mid-edges rather than corners).
pub fn basin_hop(
    problem: &Problem,
    base: Vec<Pose>,
    hops: usize,
    settings: &DescentSettings,
    rng: &mut dyn RngCore,
    stop: &dyn Fn() -> bool,
) -> Vec<Pose> {
    let minima = hop(problem, base, hops, settings, rng, stop);
    let best_cost = minima.iter().map(|m| m.0).fold(f64::INFINITY, f64::min);
    let start = &problem.start.poses;
    let near = NEAR_EQUAL * (problem.objective.cost(start) - best_cost).max(0.0);
    minima
        .into_iter()
        .filter(|(c, _)| *c <= best_cost + near)
        .map(|(_, m)| (reach(problem, start, &m, stop), m))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, m)| m)
        .expect("the base is among the minima")
}

/// The cheapest cost of DIRECTGD from `from` followed by [`hop`] (`hops` relocations, default
/// descent settings) until `stop`: the best minimum known, reachable or not — a benchmark's
/// reference optimum, or the closed loop's yardstick for a first plan that stopped short.
pub fn cheapest_minimum(
    problem: &Problem,
    from: &[Pose],
    hops: usize,
    rng: &mut dyn RngCore,
    stop: &dyn Fn() -> bool,
) -> f64 {
    let settings = DescentSettings::default();
    let base = descend(problem, from, &settings, stop);
    hop(problem, base, hops, &settings, rng, stop)
        .iter()
        .map(|m| m.0)
        .fold(f64::INFINITY, f64::min)
}

/// The minima basin hopping visits from the minimum `base`, each with its cost, `base` first:
/// `hops` times, [`perturb`] the cheapest minimum so far and descend again.
pub fn hop(
    problem: &Problem,
    base: Vec<Pose>,
    hops: usize,
    settings: &DescentSettings,
    rng: &mut dyn RngCore,
    stop: &dyn Fn() -> bool,
) -> Vec<(f64, Vec<Pose>)> {
    let mut best_cost = problem.objective.cost(&base);
    let mut minima = vec![(best_cost, base.clone())];
    let mut best = base;
    for _ in 0..hops {
        if stop() {
            break;
        }
        let Some(seed) = perturb(problem, &best, settings.margin, rng) else {
            continue;
        };
        let found = descend(problem, &seed, settings, stop);
        let cost = problem.objective.cost(&found);
        minima.push((cost, found.clone()));
        if cost < best_cost - GAIN_EPS {
            best = found;
            best_cost = cost;
        }
    }
    minima
}

/// How far above the cheapest minimum (as a share of its gain over the start) a minimum still
/// counts as equal in cost, to be ranked by how cheaply it is reached.
const NEAR_EQUAL: f64 = 0.01;

/// The pushes an arrangement needs at least from `from`, objects assigned as [`assign`] does.
fn reach(problem: &Problem, from: &[Pose], target: &[Pose], stop: &dyn Fn() -> bool) -> f64 {
    let assigned = assign(problem, from, target, stop);
    (0..from.len())
        .map(|i| pushes_between(problem, i, &from[i], &assigned[i]))
        .sum()
}

/// `base` with one or two objects moved to random poses on the table — or, half the time, one
/// object moved to the cheapest free pose of [`RELOCATION_TRIES`] random ones (a plate stuck
/// at a mid-edge finds the empty corner) — projected onto the constraints with `margin`;
/// `None` when the projection leaves it invalid.
pub fn perturb(
    problem: &Problem,
    base: &[Pose],
    margin: f64,
    rng: &mut dyn RngCore,
) -> Option<Vec<Pose>> {
    let mut poses = base.to_vec();
    if rng.random_bool(0.5) {
        let i = rng.random_range(0..poses.len());
        poses[i] = best_relocation(problem, &poses, i, rng)?;
    } else {
        let moved = if poses.len() > 1 && rng.random_bool(0.5) {
            2
        } else {
            1
        };
        for _ in 0..moved {
            let i = rng.random_range(0..poses.len());
            poses[i] = random_pose(problem, i, rng);
        }
    }
    project(problem, &mut poses, margin);
    problem.constraints.is_valid(&poses).then_some(poses)
}

/// The cheapest of [`RELOCATION_TRIES`] random poses of object `i` where it is clear of the
/// others at `poses`; `None` when none is.
fn best_relocation(
    problem: &Problem,
    poses: &[Pose],
    i: usize,
    rng: &mut dyn RngCore,
) -> Option<Pose> {
    let mut trial = poses.to_vec();
    let mut best: Option<(f64, Pose)> = None;
    for _ in 0..RELOCATION_TRIES {
        let p = random_pose(problem, i, rng);
        if !problem.constraints.object_clear(i, &p, poses) {
            continue;
        }
        trial[i] = p;
        let c = problem.objective.cost(&trial);
        if best.is_none_or(|b| c < b.0) {
            best = Some((c, p));
        }
    }
    best.map(|(_, p)| p)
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
/// its own, and interchangeable objects — same class and shape, selected by the same terms,
/// so that permuting their targets leaves the cost as it is — take the slots that an
/// assignment solve ([`crate::assignment::assign`]) finds cheapest in estimated pushes.
///
/// When `stop()` turns true mid-way, the groups not yet solved keep their listed slots.
pub fn assign(
    problem: &Problem,
    from: &[Pose],
    target: &[Pose],
    stop: &dyn Fn() -> bool,
) -> Vec<Pose> {
    let cost = problem.objective.cost(target);
    let mut out: Vec<Pose> = (0..target.len())
        .map(|i| nearest_equivalent(problem, i, &from[i], &target[i]))
        .collect();
    for group in interchangeable_groups(problem) {
        if stop() {
            break;
        }
        let matrix: Vec<Vec<f64>> = group
            .iter()
            .map(|&a| {
                group
                    .iter()
                    .map(|&b| pushes_between(problem, a, &from[a], &target[b]))
                    .collect()
            })
            .collect();
        let Some(slots) = crate::assignment::assign_until(&matrix, stop) else {
            break;
        };
        let mut trial = out.clone();
        for (k, &a) in group.iter().enumerate() {
            trial[a] = nearest_equivalent(problem, a, &from[a], &target[group[slots[k]]]);
        }
        if problem.objective.cost(&trial) <= cost + GAIN_EPS {
            out = trial;
        }
    }
    if problem.objective.cost(&out) <= cost + GAIN_EPS {
        out
    } else {
        target.to_vec()
    }
}

/// The groups (of two or more) of interchangeable movable objects: same class, same shape,
/// selected by the same terms.
fn interchangeable_groups(problem: &Problem) -> Vec<Vec<usize>> {
    let objects = &problem.scene.objects;
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for i in 0..objects.len() {
        let same = |g: &Vec<usize>| {
            let r = g[0];
            objects[r].class == objects[i].class
                && objects[r].shape == objects[i].shape
                && problem.objective.interchangeable(r, i)
        };
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    groups.retain(|g| g.len() > 1);
    groups
}

/// The pushes object `i` needs at least from `from` to (the nearest equivalent of) `to`: the
/// larger of distance over its longest push and, where its orientation matters, turn over its
/// largest turn.
fn pushes_between(problem: &Problem, i: usize, from: &Pose, to: &Pose) -> f64 {
    let model = &problem.models[i];
    let to = nearest_equivalent(problem, i, from, to);
    let moves = planar_distance(from, &to) / model.max_translation().max(MIN_STEP);
    if problem.scene.objects[i].shape.is_rotationally_symmetric() {
        moves
    } else {
        moves.max(wrap_angle(to.theta - from.theta).abs() / model.max_turn().max(MIN_STEP))
    }
}

/// The pose with `target`'s footprint nearest `from` in orientation.
pub(crate) fn nearest_equivalent(problem: &Problem, i: usize, from: &Pose, target: &Pose) -> Pose {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;
    use rand::SeedableRng;

    #[test]
    fn interchangeable_objects_swap_targets_when_that_is_shorter() {
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.5), Pose::new(0.8, 0.3, 1.0)],
            false,
        );
        let target = [Pose::new(0.9, 0.3, 0.0), Pose::new(0.1, 0.3, 0.0)];
        let out = assign(&p, &p.start.poses, &target, &|| false);
        assert_eq!((out[0].x, out[1].x), (0.1, 0.9));
        // Disks keep their own orientation.
        assert_eq!((out[0].theta, out[1].theta), (0.5, 1.0));
        assert!((p.objective.cost(&out) - p.objective.cost(&target)).abs() < 1e-12);
    }

    #[test]
    fn a_relocated_object_goes_to_a_cheap_free_pose() {
        // Spread: b relocated far from a, which sits in a corner.
        let p = problem(
            vec![Pose::new(0.1, 0.1, 0.0), Pose::new(0.25, 0.1, 0.0)],
            false,
        );
        for seed in 0..10 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let b = best_relocation(&p, &p.start.poses, 1, &mut rng).expect("room for b");
            assert!(p.constraints.object_clear(1, &b, &p.start.poses));
            let apart = planar_distance(&b, &p.start.poses[0]);
            assert!(apart > 0.6, "seed {seed}: only {apart:.2} m apart");
        }
    }

    #[test]
    fn basin_hopping_leaves_the_minimum_nearest_the_start() {
        // Spread of two disks: descending from side by side ends at the mid-edges (0.9 m apart);
        // opposite corners are farther apart.
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.55, 0.3, 0.0)],
            false,
        );
        let settings = DescentSettings::default();
        let base = descend(&p, &p.start.poses, &settings, &|| false);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let hopped = basin_hop(&p, base.clone(), 16, &settings, &mut rng, &|| false);
        assert!(p.constraints.is_valid(&hopped));
        let (before, after) = (p.objective.cost(&base), p.objective.cost(&hopped));
        assert!(after < before - 0.05, "{before:.3} -> {after:.3}");
        // No hops: the base itself.
        let none = basin_hop(&p, base.clone(), 0, &settings, &mut rng, &|| false);
        assert_eq!(none, base);
    }

    #[test]
    fn reach_counts_pushes_after_assignment() {
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)],
            false,
        );
        let start = p.start.poses.clone();
        assert_eq!(reach(&p, &start, &start, &|| false), 0.0);
        // The fixture's longest push is 4 cm: 0.1 m each is 2.5 pushes each.
        let near = [Pose::new(0.1, 0.3, 0.0), Pose::new(0.9, 0.3, 0.0)];
        assert!((reach(&p, &start, &near, &|| false) - 5.0).abs() < 1e-9);
        // The same slots listed the other way round cost the same: the disks are assigned.
        let swapped = [near[1], near[0]];
        assert!((reach(&p, &start, &swapped, &|| false) - 5.0).abs() < 1e-9);
    }

    #[test]
    fn perturbations_are_valid_and_differ_from_the_base() {
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)],
            true,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut seen = 0;
        for _ in 0..50 {
            if let Some(q) = perturb(&p, &p.start.poses, 0.01, &mut rng) {
                assert!(p.constraints.is_valid(&q));
                assert_ne!(q, p.start.poses);
                seen += 1;
            }
        }
        assert!(seen > 10, "most perturbations project onto the constraints");
    }
}
