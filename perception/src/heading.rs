//! "The position and orientation parameters were taken as the centroid and the angle of the box
//! from horizontal" — with the two things the box alone cannot say taken from the last-seen
//! pose: a box's axis is the same after half a turn (a square's after a quarter), so the heading
//! is the turn of the axis nearest the prior; and a disk has no heading, so it keeps the prior's.

use crate::footprint::Footprint;
use taskspace_domain::Pose;

/// The pose of an object whose footprint looks like `look`, seen as a region with centroid
/// `centroid` and long axis at `axis` (table frame), its last-seen pose `prior`.
///
/// The heading is not wrapped: it is the prior's plus the smallest turn that fits the axis, so
/// a pose keeps counting the turns the object has made. A disk's heading is the prior's.
pub(crate) fn pose_from(centroid: [f64; 2], axis: f64, look: &Footprint, prior: &Pose) -> Pose {
    let theta = match look.period {
        None => prior.theta,
        Some(period) => nearest_turn(axis - look.axis, period, prior.theta),
    };
    let (s, c) = theta.sin_cos();
    let [ox, oy] = look.centroid;
    Pose::new(
        centroid[0] - (c * ox - s * oy),
        centroid[1] - (s * ox + c * oy),
        theta,
    )
}

/// Of the angles `angle + k·period`, the one nearest `prior`.
pub(crate) fn nearest_turn(angle: f64, period: f64, prior: f64) -> f64 {
    let d = angle - prior;
    prior + d - period * (d / period).round()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footprint::footprint;
    use std::f64::consts::{FRAC_PI_2, PI};
    use taskspace_domain::Shape;

    #[test]
    fn a_box_turned_175_degrees_reads_on_the_prior_side() {
        let look = footprint(&Shape::Box {
            length: 0.4,
            width: 0.26,
        })
        .unwrap();
        let prior = Pose::new(0.5, 0.4, 0.3);
        // The object turned by 175°: its axis (mod π) is 0.3 + 175° − 180° = 0.3 − 5°.
        let axis = (0.3 + 175f64.to_radians()).rem_euclid(PI);
        let p = pose_from([0.5, 0.4], axis, &look, &prior);
        assert!(
            (p.theta - (0.3 - 5f64.to_radians())).abs() < 1e-9,
            "{}",
            p.theta
        );
        // An object that has turned twice round keeps its count.
        let wound = Pose::new(0.5, 0.4, 0.3 + 4.0 * PI);
        let q = pose_from([0.5, 0.4], 0.32, &look, &wound);
        assert!((q.theta - (0.32 + 4.0 * PI)).abs() < 1e-9);
    }

    #[test]
    fn a_square_box_reads_the_quarter_turn_nearest_the_prior() {
        let look = footprint(&Shape::Box {
            length: 0.2,
            width: 0.2,
        })
        .unwrap();
        let prior = Pose::new(0.0, 0.0, FRAC_PI_2 + 0.1);
        let p = pose_from([0.0, 0.0], 0.12, &look, &prior);
        assert!((p.theta - (FRAC_PI_2 + 0.12)).abs() < 1e-9, "{}", p.theta);
    }

    #[test]
    fn a_disk_keeps_the_prior_heading() {
        let look = footprint(&Shape::Disk { radius: 0.11 }).unwrap();
        let prior = Pose::new(0.2, 0.3, 1.234);
        let p = pose_from([0.25, 0.31], 0.7, &look, &prior);
        assert_eq!(p, Pose::new(0.25, 0.31, 1.234));
    }

    #[test]
    fn a_polygon_is_placed_by_its_area_centroid() {
        // A 0.3 × 0.1 rectangle with its origin at a corner, turned a quarter.
        let shape = Shape::Polygon {
            points: vec![[0.0, 0.0], [0.3, 0.0], [0.3, 0.1], [0.0, 0.1]],
        };
        let look = footprint(&shape).unwrap();
        let prior = Pose::new(1.0, 1.0, FRAC_PI_2);
        // Seen with its centroid at (1, 1) and its axis vertical.
        let p = pose_from([1.0, 1.0], FRAC_PI_2, &look, &prior);
        assert!((p.theta - FRAC_PI_2).abs() < 1e-9);
        assert!(
            (p.x - 1.05).abs() < 1e-9 && (p.y - 0.85).abs() < 1e-9,
            "{p:?}"
        );
    }
}
