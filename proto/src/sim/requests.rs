//! Each Bridge call's request from the wire, validated: create and reset a world, the two
//! pushes, observe and capture.

use taskspace_physics as phys;

use super::scene::scene_from;
use super::settings::settings_from;
use super::{MAX_TIP_HEIGHT, Result, SimRequestError, invalid, object_id_from, rooted};
use super::{sim_coordinate, world_id};
use crate::error::{positive, required, within};
use crate::v1;

/// A primitive from the wire (`PRIMITIVE_UNSPECIFIED` and unknown values are invalid).
pub fn primitive_from(field: &str, value: i32) -> Result<phys::Primitive> {
    match v1::Primitive::try_from(value) {
        Ok(v1::Primitive::PushPosX) => Ok(phys::Primitive::PushPosX),
        Ok(v1::Primitive::PushNegX) => Ok(phys::Primitive::PushNegX),
        Ok(v1::Primitive::PushPosY) => Ok(phys::Primitive::PushPosY),
        Ok(v1::Primitive::PushNegY) => Ok(phys::Primitive::PushNegY),
        Ok(v1::Primitive::RotPos) => Ok(phys::Primitive::RotPos),
        Ok(v1::Primitive::RotNeg) => Ok(phys::Primitive::RotNeg),
        Ok(v1::Primitive::Unspecified) => Err(invalid(field, "must be specified")),
        Err(_) => Err(invalid(field, format!("unknown primitive {value}"))),
    }
}

/// A validated `CreateWorld` request.
#[derive(Debug, Clone)]
pub struct CreateWorld {
    /// The scene to build.
    pub scene: phys::SceneSpec,
    /// The world's settings.
    pub settings: phys::WorldSettings,
}

impl TryFrom<&v1::CreateWorldRequest> for CreateWorld {
    type Error = SimRequestError;

    fn try_from(msg: &v1::CreateWorldRequest) -> Result<Self> {
        let v1::CreateWorldRequest { scene, settings } = msg;
        Ok(CreateWorld {
            scene: scene_from(required("scene", scene.as_ref())?)?,
            settings: settings_from(settings.as_ref())?,
        })
    }
}

/// A validated `ResetWorld` request.
#[derive(Debug, Clone)]
pub struct ResetWorld {
    /// The world.
    pub world_id: String,
    /// A new scene, if given.
    pub scene: Option<phys::SceneSpec>,
    /// A new seed, if given.
    pub seed: Option<u64>,
}

impl TryFrom<&v1::ResetWorldRequest> for ResetWorld {
    type Error = SimRequestError;

    fn try_from(msg: &v1::ResetWorldRequest) -> Result<Self> {
        let v1::ResetWorldRequest {
            world_id: id,
            scene,
            seed,
        } = msg;
        Ok(ResetWorld {
            world_id: world_id(id)?,
            scene: scene.as_ref().map(scene_from).transpose()?,
            seed: *seed,
        })
    }
}

/// A validated `ApplyPrimitive` request.
#[derive(Debug, Clone)]
pub struct ApplyPrimitive {
    /// The world.
    pub world_id: String,
    /// The object to push.
    pub object_id: String,
    /// The push.
    pub primitive: phys::Primitive,
    /// The push distance, if overridden (meters, in (0, 1]).
    pub distance: Option<f64>,
}

impl TryFrom<&v1::ApplyPrimitiveRequest> for ApplyPrimitive {
    type Error = SimRequestError;

    fn try_from(msg: &v1::ApplyPrimitiveRequest) -> Result<Self> {
        let v1::ApplyPrimitiveRequest {
            world_id: id,
            object_id,
            primitive,
            distance,
        } = msg;
        let object_id = object_id_from(object_id)?;
        let distance = distance.map(|d| positive("distance", d)).transpose()?;
        if let Some(d) = distance
            && d > 1.0
        {
            return Err(invalid("distance", format!("must be at most 1 m, got {d}")));
        }
        Ok(ApplyPrimitive {
            world_id: world_id(id)?,
            object_id,
            primitive: primitive_from("primitive", *primitive)?,
            distance,
        })
    }
}

/// A validated `ApplyTipPath` request.
#[derive(Debug, Clone)]
pub struct ApplyTipPath {
    /// The world.
    pub world_id: String,
    /// The tip's path.
    pub path: phys::TipPath,
    /// The object whose displacement to report, if any.
    pub object_id: Option<String>,
}

impl TryFrom<&v1::ApplyTipPathRequest> for ApplyTipPath {
    type Error = SimRequestError;

    fn try_from(msg: &v1::ApplyTipPathRequest) -> Result<Self> {
        let v1::ApplyTipPathRequest {
            world_id: id,
            waypoints,
            object_id,
            height,
        } = msg;
        let path = phys::TipPath {
            waypoints: waypoints
                .iter()
                .map(|w| {
                    let v1::TipWaypoint { t, x, y } = w;
                    phys::TipWaypoint {
                        t: *t,
                        x: *x,
                        y: *y,
                    }
                })
                .collect(),
            height: *height,
        };
        path.validate().map_err(|e| rooted(e, ""))?;
        for (i, w) in path.waypoints.iter().enumerate() {
            sim_coordinate(format!("waypoints[{i}].x"), w.x)?;
            sim_coordinate(format!("waypoints[{i}].y"), w.y)?;
        }
        if let Some(h) = path.height {
            within("height", h, MAX_TIP_HEIGHT)?;
        }
        Ok(ApplyTipPath {
            world_id: world_id(id)?,
            path,
            object_id: if object_id.is_empty() {
                None
            } else {
                Some(object_id_from(object_id)?)
            },
        })
    }
}

/// A validated `Observe` request.
#[derive(Debug, Clone)]
pub struct Observe {
    /// The world.
    pub world_id: String,
    /// True for the sim's true poses instead of the camera's noisy ones.
    pub ground_truth: bool,
}

impl TryFrom<&v1::ObserveRequest> for Observe {
    type Error = SimRequestError;

    fn try_from(msg: &v1::ObserveRequest) -> Result<Self> {
        let v1::ObserveRequest {
            world_id: id,
            ground_truth,
        } = msg;
        Ok(Observe {
            world_id: world_id(id)?,
            ground_truth: *ground_truth,
        })
    }
}

/// The pixel of a picture when a `Capture` request names none: 2 mm.
pub const DEFAULT_PIXEL_SIZE: f64 = 0.002;

/// A validated `Capture` request. The pixel's range (and the picture's size it makes with the
/// world's table) is [`phys::World::capture`]'s own check, named `pixel_size`.
#[derive(Debug, Clone)]
pub struct Capture {
    /// The world.
    pub world_id: String,
    /// Meters per pixel side.
    pub pixel_size: f64,
}

impl TryFrom<&v1::CaptureRequest> for Capture {
    type Error = SimRequestError;

    fn try_from(msg: &v1::CaptureRequest) -> Result<Self> {
        let v1::CaptureRequest {
            world_id: id,
            pixel_size,
        } = msg;
        Ok(Capture {
            world_id: world_id(id)?,
            pixel_size: pixel_size.unwrap_or(DEFAULT_PIXEL_SIZE),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_convert_and_tip_paths_are_checked() {
        let r = v1::ApplyPrimitiveRequest {
            world_id: "w".into(),
            object_id: "a".into(),
            primitive: v1::Primitive::PushNegY as i32,
            distance: Some(0.02),
        };
        let a = ApplyPrimitive::try_from(&r).unwrap();
        assert_eq!(a.primitive, phys::Primitive::PushNegY);
        let r = v1::ApplyPrimitiveRequest {
            distance: Some(f64::NAN),
            ..r
        };
        assert!(
            ApplyPrimitive::try_from(&r)
                .unwrap_err()
                .to_string()
                .starts_with("distance")
        );
        let t = v1::ApplyTipPathRequest {
            world_id: "w".into(),
            waypoints: vec![
                v1::TipWaypoint {
                    t: 0.0,
                    x: 0.0,
                    y: 0.0,
                },
                v1::TipWaypoint {
                    t: 0.0,
                    x: 0.1,
                    y: 0.0,
                },
            ],
            object_id: String::new(),
            height: None,
        };
        let e = ApplyTipPath::try_from(&t).unwrap_err();
        assert!(e.to_string().starts_with("waypoints[1].t"), "{e}");
        let e = world_id("").unwrap_err();
        assert_eq!(tonic::Status::from(e).code(), tonic::Code::InvalidArgument);
    }

    #[test]
    fn primitives_must_be_specified_and_known() {
        let e = primitive_from("primitive", 0).unwrap_err();
        assert_eq!(e.to_string(), "primitive: must be specified");
        assert!(primitive_from("primitive", 99).is_err());
        assert_eq!(
            primitive_from("primitive", 5).unwrap(),
            phys::Primitive::RotPos
        );
    }

    #[test]
    fn tip_waypoints_beyond_f32_accuracy_are_refused() {
        let t = v1::ApplyTipPathRequest {
            world_id: "w".into(),
            waypoints: vec![v1::TipWaypoint {
                t: 0.0,
                x: 1e5,
                y: 0.0,
            }],
            object_id: String::new(),
            height: None,
        };
        let e = ApplyTipPath::try_from(&t).unwrap_err();
        assert!(e.to_string().starts_with("waypoints[0].x"), "{e}");
    }

    #[test]
    fn world_and_object_ids_are_bounded() {
        let long = "w".repeat(16 * 1024);
        let e = world_id(&long).unwrap_err();
        assert!(e.to_string().starts_with("world_id") && e.to_string().len() < 200);
        let r = v1::ApplyPrimitiveRequest {
            world_id: "w".into(),
            object_id: long,
            primitive: 1,
            distance: None,
        };
        assert!(
            ApplyPrimitive::try_from(&r)
                .unwrap_err()
                .to_string()
                .starts_with("object_id")
        );
    }
}
