//! ORDER: in what order RRT-CONNECT routes the objects to a target arrangement — the
//! dependency graph of the tabletop-rearrangement literature (e.g. TRLB). Object j must move
//! before object i when j now sits on i's target or on i's way there; i must move before j
//! when j's target lies on i's way (j arriving first would wall i off). The graph is ordered
//! topologically, farthest first among the free; a cycle is broken at the object fewest others
//! wait on, whose route then only takes it nearer (RRT-CONNECT's partial route, a buffer).

use crate::pose::Pose;
use crate::problem::Problem;

/// The objects of `pending` in routing order, from `config` to `target`; `far[i]` is how far
/// object i is from its target (the tie-break: farthest first).
pub(crate) fn routing_order(
    problem: &Problem,
    config: &[Pose],
    target: &[Pose],
    pending: &[usize],
    far: &[f64],
) -> Vec<usize> {
    let n = pending.len();
    // before[a][b]: pending[a] must be routed before pending[b].
    let mut before = vec![vec![false; n]; n];
    for (a, &i) in pending.iter().enumerate() {
        for (b, &j) in pending.iter().enumerate() {
            if a == b {
                continue;
            }
            if sits_in_the_way(problem, i, config, target, &config[j], j) {
                before[b][a] = true;
            }
            if sits_in_the_way(problem, i, config, target, &target[j], j) {
                before[a][b] = true;
            }
        }
    }
    let mut waiting_on: Vec<usize> = (0..n)
        .map(|b| (0..n).filter(|&a| before[a][b]).count())
        .collect();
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
        out.push(pending[next]);
        for b in 0..n {
            if before[next][b] && !placed[b] {
                waiting_on[b] -= 1;
            }
        }
    }
    out
}

/// True when object `j` at `at` lies on object i's target or on its straight way there from
/// `config[i]`: within the two footprints' inner radii of the segment.
fn sits_in_the_way(
    problem: &Problem,
    i: usize,
    config: &[Pose],
    target: &[Pose],
    at: &Pose,
    j: usize,
) -> bool {
    let reach = inner_radius(problem, i) + inner_radius(problem, j);
    segment_distance(&config[i], &target[i], at) < reach
        || problem.constraints.objects_overlap(i, &target[i], j, at)
}

/// The radius of the largest origin-centred disk inside object i's bounding box: the least
/// room it needs to pass.
fn inner_radius(problem: &Problem, i: usize) -> f64 {
    let [hx, hy] = problem.constraints.shape(i).half_extents();
    hx.min(hy)
}

/// Distance from `p` to the segment from `a` to `b`, in the plane.
fn segment_distance(a: &Pose, b: &Pose, p: &Pose) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a.x + t * dx - p.x).hypot(a.y + t * dy - p.y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;

    #[test]
    fn the_segment_distance_is_to_the_nearest_point() {
        let (a, b) = (Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0));
        assert!((segment_distance(&a, &b, &Pose::new(0.5, 0.3, 0.0)) - 0.3).abs() < 1e-12);
        assert!((segment_distance(&a, &b, &Pose::new(1.3, 0.4, 0.0)) - 0.5).abs() < 1e-12);
    }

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
        assert_eq!(order, vec![1, 0]);
        // Farther first is the tie-break when nothing is in the way.
        let apart = [Pose::new(0.2, 0.1, 0.0), Pose::new(0.5, 0.5, 0.0)];
        let order = routing_order(&p, &p.start.poses, &apart, &[0, 1], &[0.1, 0.2]);
        assert_eq!(order, vec![1, 0]);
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
        assert_eq!(order, vec![0, 1]);
    }
}
