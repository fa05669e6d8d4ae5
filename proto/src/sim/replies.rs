//! What the bridge sends back: poses, observations and push outcomes, to the wire.

use taskspace_physics as phys;

use crate::v1;

/// A pose to the wire.
pub fn pose_to(p: phys::Pose2) -> v1::Pose2 {
    v1::Pose2 {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// An observation to the wire.
pub fn observation_to(o: &phys::Observation) -> v1::Observation {
    let phys::Observation {
        objects,
        sim_time_s,
    } = o;
    v1::Observation {
        objects: objects
            .iter()
            .map(|o| {
                let phys::ObservedObject { id, pose, on_table } = o;
                v1::ObservedObject {
                    id: id.clone(),
                    pose: Some(pose_to(*pose)),
                    on_table: *on_table,
                }
            })
            .collect(),
        sim_time_s: *sim_time_s,
    }
}

/// A push's outcome to the wire.
pub fn outcome_to(o: &phys::PushOutcome) -> v1::PushOutcome {
    let phys::PushOutcome {
        displacement,
        observation,
        cpu_s,
    } = o;
    v1::PushOutcome {
        displacement: displacement.map(|d| {
            let phys::Displacement { dx, dy, dtheta } = d;
            v1::Displacement { dx, dy, dtheta }
        }),
        observation: Some(observation_to(observation)),
        cpu_s: *cpu_s,
    }
}
