//! DIRECTGD (Sect. III-C): gradient descent on the objective directly, within the constraints,
//! to find the local minimum near a configuration. RRT-CONNECT then tries to reach it with
//! pushes.
//!
//! Each step moves along −∇C (scaled so the fastest object moves `step` meters or radians),
//! then projects back onto the constraints: footprints are shifted onto the table and
//! overlapping pairs pushed apart along the contact normal. A step is kept only if the
//! projected state is valid and cheaper; otherwise the step halves. Objects are kept a small
//! `margin` apart (and from the table's edges) so that a plan, which moves in whole pushes,
//! has room to stop near the minimum.

use crate::constraints::Other;
use crate::pose::Pose;
use crate::problem::Problem;
use crate::tolerance::COST_EPS;

/// Settings of one descent.
#[derive(Clone, Copy, Debug)]
pub struct DescentSettings {
    /// Most gradient steps.
    pub max_iterations: usize,
    /// First step length (m or rad of the fastest coordinate).
    pub initial_step: f64,
    /// Stop when the step falls below this.
    pub min_step: f64,
    /// Clearance kept between footprints, and from the table's edges (m).
    pub margin: f64,
}

impl Default for DescentSettings {
    fn default() -> Self {
        DescentSettings {
            max_iterations: 150,
            initial_step: 0.05,
            min_step: 1e-3,
            margin: 0.01,
        }
    }
}

/// Descends from `start` (a valid configuration) to a nearby constrained local minimum of the
/// objective, or as far as it got when `stop()` turns true. Returns a valid configuration no
/// costlier than `start`.
pub fn descend(
    problem: &Problem,
    start: &[Pose],
    settings: &DescentSettings,
    stop: &dyn Fn() -> bool,
) -> Vec<Pose> {
    let mut x = start.to_vec();
    let mut fx = problem.objective.cost(&x);
    let mut grad = vec![0.0; 3 * x.len()];
    let all: Vec<usize> = (0..x.len()).collect();
    // Joint steps first; then, since a kink in one term (an object sitting on its target)
    // stalls a joint line search, object by object until none improves.
    let mut budget = settings.max_iterations;
    let mut step = settings.initial_step;
    while budget > 0
        && !stop()
        && line_search(
            problem, &mut x, &mut fx, &mut grad, &all, &mut step, settings,
        )
    {
        budget -= 1;
    }
    let mut steps = vec![settings.initial_step; x.len()];
    let mut improved = true;
    while improved && budget > 0 {
        improved = false;
        for (i, step) in steps.iter_mut().enumerate() {
            while budget > 0
                && !stop()
                && line_search(problem, &mut x, &mut fx, &mut grad, &[i], step, settings)
            {
                budget -= 1;
                improved = true;
            }
        }
    }
    x
}

/// What a one-object descent ([`descend_one`]) makes of the other objects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Others {
    /// They stay where they are, and the object must keep clear of them.
    Frozen,
    /// They are not there: only the table and the fixed obstacles bound the object.
    Absent,
}

/// DIRECTGD for object `i` alone from its pose in `poses`, the other objects fixed (or absent,
/// see [`Others`]): `i` is first projected clear of what `others` leaves in its way, then
/// descends to the constrained local minimum of the objective in its pose nearest there.
/// Returns that pose — or `i`'s pose in `poses` when the projection cannot clear it.
pub fn descend_one(
    problem: &Problem,
    poses: &[Pose],
    i: usize,
    others: Others,
    settings: &DescentSettings,
    stop: &dyn Fn() -> bool,
) -> Pose {
    let mut x = poses.to_vec();
    let bounds = Bounds {
        project: &|y: &mut Vec<Pose>| project_one(problem, y, i, others, settings.margin),
        valid: &|y: &[Pose]| clear_of(problem, y, i, others),
    };
    (bounds.project)(&mut x);
    if !(bounds.valid)(&x) {
        return poses[i];
    }
    let mut fx = problem.objective.cost(&x);
    let mut grad = vec![0.0; 3 * x.len()];
    let mut step = settings.initial_step;
    let mut budget = settings.max_iterations;
    while budget > 0
        && !stop()
        && line_search_with(
            problem,
            &mut x,
            &mut fx,
            &mut grad,
            &[i],
            &mut step,
            settings,
            &bounds,
        )
    {
        budget -= 1;
    }
    x[i]
}

/// Moves object `i` alone toward the constraints with `margin` of clearance — onto the table
/// and out of whatever `others` leaves in its way, along contact normals — a few rounds.
fn project_one(problem: &Problem, poses: &mut [Pose], i: usize, others: Others, margin: f64) {
    let c = &problem.constraints;
    for _ in 0..12 {
        let mut moved = shift_onto_table(problem, i, &mut poses[i], margin);
        for (_, n, depth) in c.penetrations(i, &poses[i], others.seen(poses), margin) {
            poses[i].x -= n[0] * (depth + 1e-5);
            poses[i].y -= n[1] * (depth + 1e-5);
            moved = true;
        }
        if !moved {
            return;
        }
    }
}

/// Shifts object `i`'s `pose` onto the table with `margin` from its edges (or, where the
/// table is too small for that, just onto it); true if it moved.
fn shift_onto_table(problem: &Problem, i: usize, pose: &mut Pose, margin: f64) -> bool {
    let c = &problem.constraints;
    let t = c.table();
    let b = c.shape(i).aabb(pose);
    let grown = [b[0] - margin, b[1] + margin, b[2] - margin, b[3] + margin];
    match t.shift_onto(&grown).or_else(|| t.shift_onto(&b)) {
        Some([dx, dy]) if dx != 0.0 || dy != 0.0 => {
            pose.x += dx;
            pose.y += dy;
            true
        }
        _ => false,
    }
}

/// True when object `i` is on the table and clear of what `others` leaves in its way.
fn clear_of(problem: &Problem, poses: &[Pose], i: usize, others: Others) -> bool {
    problem
        .constraints
        .object_clear(i, &poses[i], others.seen(poses))
}

impl Others {
    /// The other objects a one-object descent must keep clear of, as the `poses` the
    /// constraints take (none when they are absent).
    fn seen(self, poses: &[Pose]) -> &[Pose] {
        match self {
            Others::Frozen => poses,
            Others::Absent => &[],
        }
    }
}

/// How a line search brings a step back onto the constraints, and judges it there.
struct Bounds<'a> {
    /// Moves a stepped state toward the constraints.
    project: &'a dyn Fn(&mut Vec<Pose>),
    /// True when a projected state satisfies them.
    valid: &'a dyn Fn(&[Pose]) -> bool,
}

/// One backtracking step along −∇C restricted to `objects`, starting from twice the last
/// accepted `step`; true if it lowered the cost.
fn line_search(
    problem: &Problem,
    x: &mut Vec<Pose>,
    fx: &mut f64,
    grad: &mut [f64],
    objects: &[usize],
    last_step: &mut f64,
    settings: &DescentSettings,
) -> bool {
    let bounds = Bounds {
        project: &|y: &mut Vec<Pose>| project(problem, y, settings.margin),
        valid: &|y: &[Pose]| problem.constraints.is_valid(y),
    };
    line_search_with(problem, x, fx, grad, objects, last_step, settings, &bounds)
}

/// [`line_search`] within its own [`Bounds`].
#[allow(clippy::too_many_arguments)]
fn line_search_with(
    problem: &Problem,
    x: &mut Vec<Pose>,
    fx: &mut f64,
    grad: &mut [f64],
    objects: &[usize],
    last_step: &mut f64,
    settings: &DescentSettings,
    bounds: &Bounds,
) -> bool {
    problem.objective.gradient(x, grad);
    let scale = objects
        .iter()
        .flat_map(|&i| &grad[3 * i..3 * i + 3])
        .fold(0.0f64, |m, g| m.max(g.abs()));
    if scale < COST_EPS {
        return false;
    }
    let mut step = (*last_step * 2.0).min(settings.initial_step);
    while step >= settings.min_step {
        let mut y = x.clone();
        for &i in objects {
            y[i].x -= step * grad[3 * i] / scale;
            y[i].y -= step * grad[3 * i + 1] / scale;
            y[i].theta -= step * grad[3 * i + 2] / scale;
        }
        (bounds.project)(&mut y);
        let fy = problem.objective.cost(&y);
        if fy < *fx - COST_EPS && (bounds.valid)(&y) {
            *x = y;
            *fx = fy;
            *last_step = step;
            return true;
        }
        step *= 0.5;
    }
    false
}

/// Moves `poses` toward the constraints with `margin` of clearance: onto the table, then apart
/// pairwise along contact normals, a few rounds.
pub fn project(problem: &Problem, poses: &mut [Pose], margin: f64) {
    let c = &problem.constraints;
    for _ in 0..12 {
        let mut moved = false;
        for i in 0..poses.len() {
            moved |= shift_onto_table(problem, i, &mut poses[i], margin);
            for (other, n, depth) in c.penetrations(i, &poses[i], poses, margin) {
                let push = depth + 1e-5;
                match other {
                    Other::Object(j) if j > i => {
                        poses[i].x -= n[0] * push / 2.0;
                        poses[i].y -= n[1] * push / 2.0;
                        poses[j].x += n[0] * push / 2.0;
                        poses[j].y += n[1] * push / 2.0;
                        moved = true;
                    }
                    Other::Object(_) => {}
                    Other::Obstacle(_) => {
                        poses[i].x -= n[0] * push;
                        poses[i].y -= n[1] * push;
                        moved = true;
                    }
                }
            }
        }
        if !moved {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;

    #[test]
    fn descends_to_a_valid_cheaper_minimum_clear_of_the_edges() {
        // Spread of two 5 cm disks side by side on a 1 x 0.6 table: they move apart to the
        // table's far sides, `margin` from the edges.
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.55, 0.3, 0.0)],
            false,
        );
        let settings = DescentSettings::default();
        let x = descend(&p, &p.start.poses, &settings, &|| false);
        assert!(p.constraints.is_valid(&x));
        let (before, after) = (p.objective.cost(&p.start.poses), p.objective.cost(&x));
        assert!(after < before - 0.5, "{before} -> {after}");
        for q in &x {
            let t = p.constraints.table();
            let room = (q.x - t.x_min)
                .min(t.x_max - q.x)
                .min(q.y - t.y_min)
                .min(t.y_max - q.y)
                - 0.05;
            assert!(
                room >= settings.margin - 1e-6,
                "{q:?} is {room} from an edge"
            );
        }
        // A minimum stays put.
        let again = descend(&p, &x, &settings, &|| false);
        assert!((p.objective.cost(&again) - after).abs() < 1e-3);
    }

    #[test]
    fn a_stop_before_the_first_step_returns_the_start() {
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.55, 0.3, 0.0)],
            false,
        );
        let x = descend(&p, &p.start.poses, &DescentSettings::default(), &|| true);
        assert_eq!(x, p.start.poses);
    }

    #[test]
    fn projection_separates_overlaps_and_pulls_onto_the_table() {
        let p = problem(
            vec![Pose::new(0.5, 0.3, 0.0), Pose::new(0.52, 0.3, 0.0)],
            false,
        );
        let mut poses = vec![Pose::new(0.5, 0.3, 0.0), Pose::new(0.52, 0.3, 0.0)];
        project(&p, &mut poses, 0.01);
        assert!(p.constraints.is_valid(&poses), "{poses:?}");
        let mut off = vec![Pose::new(-0.2, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)];
        project(&p, &mut off, 0.01);
        assert!(p.constraints.is_valid(&off), "{off:?}");
        assert!(
            (off[0].x - 0.06).abs() < 1e-6,
            "pulled on with its margin: {:?}",
            off[0]
        );
    }
}
