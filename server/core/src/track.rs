//! Feedback toward a waypoint: the push that brings one object nearest a pose a plan predicted
//! for it. The closed loop chooses each executed push this way from the *observed* pose, so
//! execution error does not compound along a plan. Not in the paper, whose plans are executed
//! open loop.

use crate::fraction::best_fraction;
use crate::pose::{Pose, wrap_angle};
use crate::primitive::Primitive;
use crate::problem::Problem;
use crate::tree::Action;

/// The push [`toward`] chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Toward {
    /// The push: the object, its primitive and the fraction of its length.
    pub action: Action,
    /// The object's predicted pose after it.
    pub to: Pose,
    /// How far `to` is from the waypoint, in pushes ([`off_path`]).
    pub off: f64,
}

/// How far `pose` of `object` is from `waypoint`, in pushes: the distance over the object's
/// longest push plus the turn over its largest turn. A disk counts the distance alone: its turn
/// is not in the objective, and feedback re-chooses its push axis at every step anyway, so its
/// turn says nothing about how far it is from where the plan needs it (docs/design.md, "The
/// loop's clearances").
pub fn off_path(problem: &Problem, object: usize, pose: &Pose, waypoint: &Pose) -> f64 {
    let model = &problem.models[object];
    let d = (pose.x - waypoint.x).hypot(pose.y - waypoint.y) / model.max_translation().max(1e-9);
    if problem.scene.objects[object]
        .shape
        .is_rotationally_symmetric()
    {
        d
    } else {
        d + wrap_angle(pose.theta - waypoint.theta).abs() / model.max_turn().max(1e-9)
    }
}

/// Of the pushes of `object` from `poses` that are valid along their motion — each primitive
/// at the fraction of its length (at least `min_fraction`) that lands nearest — the one whose
/// prediction (Eq. 7) lands nearest `waypoint`. `None` when no push is valid.
pub fn toward(
    problem: &Problem,
    poses: &[Pose],
    object: usize,
    waypoint: &Pose,
    min_fraction: f64,
) -> Option<Toward> {
    let model = &problem.models[object];
    let mut best: Option<Toward> = None;
    for p in Primitive::ALL {
        let (fraction, off) = best_fraction(min_fraction, |f| {
            off_path(
                problem,
                object,
                &model.predict_fraction(&poses[object], p, f),
                waypoint,
            )
        });
        if best.is_some_and(|b| off >= b.off) {
            continue;
        }
        let action = Action::partial(object, p, fraction);
        let to = problem.predict(poses, action);
        if problem.push_valid(poses, action, &to) {
            best = Some(Toward { action, to, off });
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;

    #[test]
    fn the_push_that_lands_nearest_is_chosen_at_its_best_length() {
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.9, 0.3, 0.0)],
            false,
        );
        let start = p.start.poses.clone();
        let whole = p.predict(&start, Action::whole(0, Primitive::ALL[0]));
        // A waypoint 60 % of the way along the first primitive's push.
        let waypoint = Pose::new(
            start[0].x + 0.6 * (whole.x - start[0].x),
            start[0].y + 0.6 * (whole.y - start[0].y),
            start[0].theta + 0.6 * (whole.theta - start[0].theta),
        );
        let t = toward(&p, &start, 0, &waypoint, 0.1).expect("a push is valid");
        assert_eq!(t.action.primitive, Primitive::ALL[0]);
        assert!(
            (t.action.fraction - 0.6).abs() < 0.02,
            "{}",
            t.action.fraction
        );
        assert!(t.off < 0.05, "lands on the waypoint: {}", t.off);
        assert!(off_path(&p, 0, &start[0], &waypoint) > 0.5);
    }

    #[test]
    fn none_when_every_push_is_invalid() {
        // The object is far off the table: every push ends off it too.
        let p = problem(
            vec![Pose::new(-5.0, -5.0, 0.0), Pose::new(0.9, 0.3, 0.0)],
            false,
        );
        let start = p.start.poses.clone();
        assert!(toward(&p, &start, 0, &Pose::new(0.5, 0.5, 0.0), 0.1).is_none());
    }
}
