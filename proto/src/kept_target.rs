//! `PlanRequest.target_poses` and `warm_start` → the core's [`KeptTarget`], validated: one
//! pose per movable object, by id, and warm-start pushes of known objects.

use crate::error::{FieldError, clip, required};
use crate::models::primitive_from;
use crate::scene::pose_from;
use crate::v1;
use taskspace_core::{Action, KeptTarget, Pose, Scene};

/// Most warm-start pushes a request may carry.
pub const MAX_WARM_START: usize = 10_000;

/// The kept target of a request, `None` when it gives no `target_poses`.
pub fn kept_target_from(
    scene: &Scene,
    target_poses: &[v1::ObjectPose],
    warm_start: &[v1::Step],
) -> Result<Option<KeptTarget>, FieldError> {
    if target_poses.is_empty() {
        return Ok(None);
    }
    let mut poses: Vec<Option<Pose>> = vec![None; scene.objects.len()];
    for (k, o) in target_poses.iter().enumerate() {
        let path = format!("target_poses[{k}]");
        let v1::ObjectPose { id, pose } = o;
        let i = movable_index(scene, id, &format!("{path}.id"))?;
        if poses[i].is_some() {
            return Err(FieldError::new(
                format!("{path}.id"),
                format!("duplicate id {:?}", clip(id)),
            ));
        }
        let pose = required(format!("{path}.pose"), pose.as_ref())?;
        poses[i] = Some(pose_from(&format!("{path}.pose"), pose)?);
    }
    let poses = poses
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            p.ok_or_else(|| {
                FieldError::new(
                    "target_poses",
                    format!(
                        "must give a pose for every movable object; {:?} has none",
                        clip(&scene.objects[i].id)
                    ),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(KeptTarget {
        poses,
        warm_start: warm_start_from(scene, warm_start)?,
    }))
}

fn warm_start_from(scene: &Scene, steps: &[v1::Step]) -> Result<Vec<Action>, FieldError> {
    if steps.len() > MAX_WARM_START {
        return Err(FieldError::new(
            "warm_start",
            format!("{} steps exceed the limit of {MAX_WARM_START}", steps.len()),
        ));
    }
    steps
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let v1::Step {
                object_id,
                primitive,
                predicted: _,
                predicted_cost: _,
                fraction,
            } = s;
            Ok(Action::partial(
                movable_index(scene, object_id, &format!("warm_start[{k}].object_id"))?,
                primitive_from(&format!("warm_start[{k}].primitive"), *primitive)?,
                fraction_from(&format!("warm_start[{k}].fraction"), *fraction)?,
            ))
        })
        .collect()
}

/// A step's `fraction`: 0 (unset) is a whole push; otherwise it must lie in (0, 1].
pub fn fraction_from(path: &str, fraction: f64) -> Result<f64, FieldError> {
    if fraction == 0.0 {
        return Ok(1.0);
    }
    if !(fraction.is_finite() && fraction > 0.0 && fraction <= 1.0) {
        return Err(FieldError::new(
            path,
            format!("must lie in (0, 1] (0 for a whole push), got {fraction}"),
        ));
    }
    Ok(fraction)
}

fn movable_index(scene: &Scene, id: &str, path: &str) -> Result<usize, FieldError> {
    scene
        .objects
        .iter()
        .position(|o| o.id == id)
        .ok_or_else(|| {
            FieldError::new(
                path,
                format!("{:?} is not a movable object of the scene", clip(id)),
            )
        })
}
