//! ESTIMATE: the configuration a noisy observation stands for. A camera with millimetres of
//! noise sees two rigid objects that touch overlapping half the time, and an object at the
//! table's edge a hair over it; Eq. 4 then calls the state invalid although the world cannot be
//! in it, and a planner asked to plan from it refuses (an invalid start). The estimate is the
//! observation with every such violation — none deeper than a tolerance, the camera's noise —
//! undone by the smallest moves: overlapping objects backed apart along their contact normal,
//! half each (all of it against an obstacle), an object over the edge shifted back onto the
//! table. A deeper violation is real, and the observation is left to say so. (Not in the paper,
//! whose poses came from a motion-capture system.)

use crate::constraints::{Constraints, Other};
use crate::pose::Pose;

/// How far past touching the moves go (m), so that the estimate is valid, not on the boundary.
const SEPARATION: f64 = 1e-4;
/// Rounds of moves before giving up (each can push an object into a third).
const ROUNDS: usize = 8;

/// The nearest valid configuration to `observed` when every constraint it breaks does so by at
/// most `tolerance` (m); `observed` itself when it is valid; `None` when a violation is deeper
/// or the moves do not converge.
pub fn estimate(constraints: &Constraints, observed: &[Pose], tolerance: f64) -> Option<Vec<Pose>> {
    let mut poses = observed.to_vec();
    for _ in 0..ROUNDS {
        if constraints.is_valid(&poses) {
            return Some(poses);
        }
        for i in 0..poses.len() {
            if !shift_onto_table(constraints, &mut poses, i, tolerance)
                || !back_apart(constraints, &mut poses, i, tolerance)
            {
                return None;
            }
        }
    }
    constraints.is_valid(&poses).then_some(poses)
}

/// Shifts object `i` back onto the table if it hangs over an edge by at most `tolerance`;
/// false when it hangs over by more.
fn shift_onto_table(
    constraints: &Constraints,
    poses: &mut [Pose],
    i: usize,
    tolerance: f64,
) -> bool {
    let aabb = constraints.shape(i).aabb(&poses[i]);
    let Some([dx, dy]) = constraints.table().shift_onto(&aabb) else {
        return false;
    };
    if dx.hypot(dy) > tolerance {
        return false;
    }
    poses[i].x += past(dx);
    poses[i].y += past(dy);
    true
}

/// A shift of `d` carried [`SEPARATION`] further, none when `d` is none.
fn past(d: f64) -> f64 {
    if d == 0.0 {
        0.0
    } else {
        d + d.signum() * SEPARATION
    }
}

/// Backs object `i` out of every object and obstacle it overlaps by at most `tolerance`;
/// false when an overlap is deeper.
fn back_apart(constraints: &Constraints, poses: &mut [Pose], i: usize, tolerance: f64) -> bool {
    let overlaps = constraints.penetrations(i, &poses[i], poses, 0.0);
    for (other, [nx, ny], depth) in overlaps {
        if depth > tolerance {
            return false;
        }
        let (mine, theirs) = match other {
            Other::Object(_) => (0.5, 0.5),
            Other::Obstacle(_) => (1.0, 0.0),
        };
        let step = depth + SEPARATION;
        poses[i].x -= nx * step * mine;
        poses[i].y -= ny * step * mine;
        if let Other::Object(j) = other {
            poses[j].x += nx * step * theirs;
            poses[j].y += ny * step * theirs;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;

    #[test]
    fn a_valid_observation_is_its_own_estimate() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let seen = p.start.poses.clone();
        assert_eq!(estimate(&p.constraints, &seen, 0.003), Some(seen));
    }

    #[test]
    fn touching_disks_seen_overlapping_are_backed_apart_half_each() {
        // Disks of radius 5 cm, seen 0.8 mm into each other.
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.3992, 0.3, 0.0)],
            false,
        );
        let seen = p.start.poses.clone();
        assert!(!p.constraints.is_valid(&seen));
        let est = estimate(&p.constraints, &seen, 0.003).expect("within the noise");
        assert!(p.constraints.is_valid(&est));
        let moved = |k: usize| (est[k].x - seen[k].x).hypot(est[k].y - seen[k].y);
        assert!((moved(0) - moved(1)).abs() < 1e-5, "{est:?}");
        assert!(moved(0) < 0.0006, "{est:?}");
        assert!(est[0].x < seen[0].x && est[1].x > seen[1].x);
    }

    #[test]
    fn an_object_a_hair_over_the_edge_is_shifted_back() {
        // The table is 1.0 x 0.6; a disk of radius 5 cm at x = 0.951 is 1 mm over its edge.
        let p = problem(
            vec![Pose::new(0.951, 0.3, 0.0), Pose::new(0.5, 0.3, 0.0)],
            false,
        );
        let est = estimate(&p.constraints, &p.start.poses, 0.003).expect("within the noise");
        assert!(p.constraints.is_valid(&est));
        assert!((est[0].x - 0.95).abs() < 2e-4, "{:?}", est[0]);
        assert_eq!(est[1], p.start.poses[1]);
    }

    #[test]
    fn a_violation_deeper_than_the_noise_is_real() {
        let over = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.39, 0.3, 0.0)],
            false,
        );
        assert_eq!(estimate(&over.constraints, &over.start.poses, 0.003), None);
        let off = problem(
            vec![Pose::new(0.96, 0.3, 0.0), Pose::new(0.5, 0.3, 0.0)],
            false,
        );
        assert_eq!(estimate(&off.constraints, &off.start.poses, 0.003), None);
    }
}
