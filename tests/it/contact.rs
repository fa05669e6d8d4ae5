//! The planner and the sim push at the same point: the planner's pusher-clearance check
//! (`taskspace-core`) and the sim's tip path (`taskspace-physics`) both place the pusher from
//! the one contact geometry of `taskspace-domain` — checked on a polygon whose origin is not
//! its centre, where the two once disagreed by 10 cm.

use taskspace_core::pose::Pose;
use taskspace_core::{Primitive, Shape};
use taskspace_physics::primitive::{APPROACH_GAP, tip_path};

#[test]
fn planner_and_sim_put_the_pusher_at_the_same_contact_of_an_off_centre_polygon() {
    // x from -0.05 to 0.15 about the origin: a symmetric box would put the -x face at -0.15.
    let shape = Shape::Polygon {
        points: vec![[-0.05, -0.1], [0.15, -0.1], [0.15, 0.1], [-0.05, 0.1]],
    };
    let pose = Pose::new(0.5, 0.3, 0.7);
    let radius = 0.01;
    for primitive in Primitive::ALL {
        // The planner: the pusher's centre touching the contact point, in the table frame.
        let planner = pose.to_world(primitive.pusher_centre(&shape, radius));
        // The sim: the tip is lowered APPROACH_GAP before that, along the push direction.
        let path = tip_path(primitive, &shape, pose, radius, 0.05, 0.05);
        let start = path.waypoints.first().expect("a path");
        let d = pose.rotate(primitive.contact(&shape).1);
        let sim = [start.x + d[0] * APPROACH_GAP, start.y + d[1] * APPROACH_GAP];
        assert!(
            (planner[0] - sim[0]).abs() < 1e-12 && (planner[1] - sim[1]).abs() < 1e-12,
            "{primitive}: planner {planner:?}, sim {sim:?}"
        );
    }
    // And the -x face is where the polygon is: 5 cm behind the origin, not 15.
    let (c, _) = Primitive::PushPosX.contact(&shape);
    assert_eq!(c, [-0.05, 0.0]);
}
