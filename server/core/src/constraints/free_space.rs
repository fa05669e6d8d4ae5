//! Where an object's centre may be, as far as the fixed obstacles and the table's edge can
//! tell without its heading: the free space a [`crate::wavefront::Wavefront`] is spread over.

use super::Constraints;
use crate::pose::Pose;
use crate::shape::parry_pose;
use parry2d::shape::Ball;

impl Constraints {
    /// Object `i`'s inner radius: half its footprint's smaller extent, the least room it needs
    /// to pass between two walls at its best heading.
    pub fn inner_radius(&self, i: usize) -> f64 {
        let [hx, hy] = self.bodies[i].half_extents;
        hx.min(hy)
    }

    /// True when a disk of radius `r` at (`x`, `y`) lies on the table and clear of every
    /// fixed obstacle: object `i`'s centre may be there at some heading only if this holds
    /// for its [`Constraints::inner_radius`].
    pub fn disk_free(&self, x: f64, y: f64, r: f64) -> bool {
        let t = &self.table;
        if x - r < t.x_min || x + r > t.x_max || y - r < t.y_min || y + r > t.y_max {
            return false;
        }
        let at = Pose::new(x, y, 0.0);
        let disk = Ball::new(r as f32);
        self.obstacles.iter().all(|o| {
            !crate::metric::within(&at, &o.pose, r + o.radius)
                || parry2d::query::intersection_test(
                    &parry_pose(&at),
                    &disk,
                    &parry_pose(&o.pose),
                    o.collider.as_ref(),
                )
                .is_ok_and(|hit| !hit.intersecting)
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::planner::route::tests::problem;
    use crate::pose::Pose;

    #[test]
    fn a_disk_is_free_off_the_wall_and_on_the_table_only() {
        // A wall 2 cm thick at x = 0.5 from y = 0.02 to 0.38 on a 1 × 0.6 table.
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)],
            true,
        );
        let c = &p.constraints;
        assert!((c.inner_radius(0) - 0.05).abs() < 1e-12, "a disk of 5 cm");
        assert!(c.disk_free(0.2, 0.2, 0.05));
        assert!(!c.disk_free(0.5, 0.2, 0.05), "on the wall");
        assert!(!c.disk_free(0.46, 0.2, 0.05), "touching it");
        assert!(c.disk_free(0.5, 0.5, 0.05), "past its end");
        assert!(!c.disk_free(0.03, 0.3, 0.05), "over the table's edge");
    }
}
