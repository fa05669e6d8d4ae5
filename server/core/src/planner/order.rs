//! ORDER: in what order ARRANGE routes the objects to a target arrangement — the dependency
//! graph of the tabletop-rearrangement literature (e.g. TRLB). Object j must move before
//! object i when j now sits on i's target or across i's way there; i must move before j when
//! j's target lies across i's way (j arriving first would wall i off). The graph is ordered
//! topologically, farthest first among the free; a cycle is broken at the object fewest others
//! wait on. Each object comes with whether it is free now: ARRANGE routes free objects first
//! and breaks what is left with a buffer.
use crate::pose::Pose;
use crate::problem::Problem;

/// The objects of `pending` in routing order, from `config` to `target`, each with whether it
/// is free now (no other pending object must move first); `far[i]` is how far object i is from
/// its target (the tie-break: farthest first).
pub(crate) fn routing_order(
    problem: &Problem,
    config: &[Pose],
    target: &[Pose],
    pending: &[usize],
    far: &[f64],
) -> Vec<(usize, bool)> {
    let n = pending.len();
    // before[a][b]: pending[a] must be routed before pending[b].
    let mut before = vec![vec![false; n]; n];
    for (a, &i) in pending.iter().enumerate() {
        for (b, &j) in pending.iter().enumerate() {
            if a == b {
                continue;
            }
            if sits_in_the_way(problem, i, config, target, &config[j], j, 0.0) {
                before[b][a] = true;
            }
            if sits_in_the_way(problem, i, config, target, &target[j], j, 0.0) {
                before[a][b] = true;
            }
        }
    }
    let mut waiting_on: Vec<usize> = (0..n)
        .map(|b| (0..n).filter(|&a| before[a][b]).count())
        .collect();
    let free: Vec<bool> = waiting_on.iter().map(|&w| w == 0).collect();
    let mut placed = vec![false; n];
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        // The free object farthest from its target, or — in a cycle — the one with the fewest
        // unmet dependencies.
        let next = (0..n)
            .filter(|&a| !placed[a])
            .min_by(|&a, &b| {
                waiting_on[a]
                    .cmp(&waiting_on[b])
                    .then(far[pending[b]].total_cmp(&far[pending[a]]))
                    .then(a.cmp(&b))
            })
            .expect("an object is left");
        placed[next] = true;
        out.push((pending[next], free[next]));
        for b in 0..n {
            if before[next][b] && !placed[b] {
                waiting_on[b] -= 1;
            }
        }
    }
    out
}

/// True when object `j` at `at` lies on object i's target or across its straight way there
/// from `config[i]` (the corridor of [`crate::constraints::Constraints::blocks_corridor`],
/// grown by `margin`).
pub(crate) fn sits_in_the_way(
    problem: &Problem,
    i: usize,
    config: &[Pose],
    target: &[Pose],
    at: &Pose,
    j: usize,
    margin: f64,
) -> bool {
    let constraints = &problem.constraints;
    constraints.blocks_corridor(i, &config[i], &target[i], j, at, margin)
        || constraints.objects_overlap(i, &target[i], j, at)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;

    #[test]
    fn an_object_on_anothers_target_moves_first() {
        // Disk a goes to where b is; b goes far away to the right.
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.5, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.5, 0.3, 0.0), Pose::new(0.9, 0.3, 0.0)];
        let far = [0.3, 0.4];
        let order = routing_order(&p, &p.start.poses, &target, &[0, 1], &far);
        // a waits for b: not free until b has moved.
        assert_eq!(order, vec![(1, true), (0, false)]);
        // Farther first is the tie-break when nothing is in the way.
        let apart = [Pose::new(0.2, 0.1, 0.0), Pose::new(0.5, 0.5, 0.0)];
        let order = routing_order(&p, &p.start.poses, &apart, &[0, 1], &[0.1, 0.2]);
        assert_eq!(order, vec![(1, true), (0, true)]);
    }

    #[test]
    fn an_object_whose_target_walls_another_off_moves_last() {
        // a goes right past where b will end; b's target is on a's way, so a goes first
        // although b is farther from its target.
        let p = problem(
            vec![Pose::new(0.1, 0.3, 0.0), Pose::new(0.5, 0.55, 0.0)],
            false,
        );
        let target = [Pose::new(0.9, 0.3, 0.0), Pose::new(0.5, 0.3, 0.0)];
        let far = [0.1, 0.9];
        let order = routing_order(&p, &p.start.poses, &target, &[0, 1], &far);
        assert_eq!(order, vec![(0, true), (1, false)]);
    }

    #[test]
    fn a_cycle_is_broken_at_an_object_that_is_not_free() {
        // Each sits on the other's target: a swap, which needs a buffer.
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.6, 0.3, 0.0), Pose::new(0.3, 0.3, 0.0)];
        let order = routing_order(&p, &p.start.poses, &target, &[0, 1], &[0.3, 0.3]);
        assert_eq!(order, vec![(0, false), (1, false)]);
    }
}
