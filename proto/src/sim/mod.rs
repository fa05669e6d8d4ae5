//! Validation and conversions of the `Bridge` service's messages to and from the sim's physics
//! types (`taskspace-physics`), and the one mapping of their errors into `tonic::Status`.
//!
//! Every message is destructured field by field, so that a field added to the proto fails to
//! compile here until it is handled.

use taskspace_physics as phys;

use crate::error::{bounded_id, clip, finite, non_negative, positive, required, within};
use crate::v1;

mod error;
pub use error::SimRequestError;

type Result<T> = std::result::Result<T, SimRequestError>;

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> SimRequestError {
    SimRequestError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// The range within which the bridge's f32 physics is accurate, meters: table edges, poses,
/// sizes, polygon points and tip waypoints must lie within ±this. The engine runs in
/// centimeters in f32; at 50 m from the origin a float's step is 5 µm, well below the 0.05 mm
/// its contact tolerances need (at 1 km it is 0.1 mm, and a push drifts).
pub const MAX_SIM_COORDINATE: f64 = 50.0;
/// Largest |heading| accepted, radians (an f32 angle of 100 rad is exact to 8 µrad).
pub const MAX_SIM_HEADING: f64 = 100.0;
/// Largest mass of an object, kg.
pub const MAX_MASS: f64 = 1e4;
/// Largest friction coefficient.
pub const MAX_FRICTION: f64 = 100.0;
/// Largest tip height above the table, meters.
pub const MAX_TIP_HEIGHT: f64 = 1.0;
/// Most points per polygon unless the server is configured otherwise.
pub const DEFAULT_MAX_POLYGON_POINTS: usize = 256;

/// A world id from a request: must not be empty nor longer than
/// [`MAX_ID_BYTES`](crate::error::MAX_ID_BYTES).
pub fn world_id(id: &str) -> Result<String> {
    if id.is_empty() {
        return Err(invalid("world_id", "must not be empty"));
    }
    bounded_id("world_id", id)?;
    Ok(id.to_owned())
}

/// An object id naming what to push or report: non-empty, bounded.
fn object_id_from(id: &str) -> Result<String> {
    if id.is_empty() {
        return Err(invalid("object_id", "must not be empty"));
    }
    bounded_id("object_id", id)?;
    Ok(id.to_owned())
}

/// Checks a scene's polygons against the server's limit of points per polygon, before any
/// geometry is computed (the decomposition of a concave outline is super-linear in its points).
pub fn check_polygon_points(scene: Option<&v1::Scene>, max: usize) -> Result<()> {
    for (k, o) in scene.map_or(&[][..], |s| &s.objects[..]).iter().enumerate() {
        if let Some(v1::Shape {
            kind: Some(v1::shape::Kind::Polygon(v1::Polygon { points })),
        }) = &o.shape
            && points.len() > max
        {
            return Err(invalid(
                format!("scene.objects[{k}].shape.polygon.points"),
                format!(
                    "{} points exceed this server's limit of {max} per polygon",
                    points.len()
                ),
            ));
        }
    }
    Ok(())
}

/// A coordinate within the accurate range (±[`MAX_SIM_COORDINATE`]).
fn sim_coordinate(field: impl Into<String>, v: f64) -> Result<f64> {
    Ok(within(field, v, MAX_SIM_COORDINATE)?)
}

/// Re-roots a physics validation error at `prefix` (e.g. `scene.`).
fn rooted(e: phys::PhysicsError, prefix: &str) -> SimRequestError {
    match e {
        phys::PhysicsError::InvalidInput { field, reason } => {
            invalid(format!("{prefix}{field}"), reason)
        }
        other => other.into(),
    }
}

/// A pose from the wire: x and y within ±[`MAX_SIM_COORDINATE`], the heading within
/// ±[`MAX_SIM_HEADING`].
pub fn pose_from(path: &str, msg: &v1::Pose2) -> Result<phys::Pose2> {
    let v1::Pose2 { x, y, theta } = msg;
    Ok(phys::Pose2::new(
        sim_coordinate(format!("{path}.x"), *x)?,
        sim_coordinate(format!("{path}.y"), *y)?,
        within(format!("{path}.theta"), *theta, MAX_SIM_HEADING)?,
    ))
}

/// A pose to the wire.
pub fn pose_to(p: phys::Pose2) -> v1::Pose2 {
    v1::Pose2 {
        x: p.x,
        y: p.y,
        theta: p.theta,
    }
}

/// A shape for the bridge: the shared reading within the sim's accurate range; positivity, the
/// 1 mm floor and the outline are the physics' own checks (`SceneSpec::validate`).
fn shape_from(path: &str, msg: &v1::Shape) -> Result<phys::Shape> {
    Ok(crate::scene::shape_within(path, msg, MAX_SIM_COORDINATE)?)
}

/// A scene from the wire, validated (field paths start with `scene.`). Objects without
/// `physics` get the sim's default mass and friction.
pub fn scene_from(msg: &v1::Scene) -> Result<phys::SceneSpec> {
    let v1::Scene { table, objects } = msg;
    let v1::Table {
        x_min,
        x_max,
        y_min,
        y_max,
    } = required("scene.table", table.as_ref())?;
    let table = phys::Table {
        x_min: sim_coordinate("scene.table.x_min", *x_min)?,
        x_max: sim_coordinate("scene.table.x_max", *x_max)?,
        y_min: sim_coordinate("scene.table.y_min", *y_min)?,
        y_max: sim_coordinate("scene.table.y_max", *y_max)?,
    };
    let mut specs = Vec::with_capacity(objects.len());
    let mut seen = std::collections::HashSet::new();
    for (k, o) in objects.iter().enumerate() {
        let path = format!("scene.objects[{k}]");
        if !o.id.is_empty() && !seen.insert(o.id.as_str()) {
            return Err(invalid(
                format!("{path}.id"),
                format!("duplicate id {:?}", clip(&o.id)),
            ));
        }
        specs.push(object_from(&path, o)?);
    }
    let scene = phys::SceneSpec {
        table,
        objects: specs,
    };
    scene.validate().map_err(|e| rooted(e, "scene."))?;
    Ok(scene)
}

/// One object from the wire (paths under `path`); ids are checked for duplicates by the caller.
fn object_from(path: &str, o: &v1::Object) -> Result<phys::ObjectSpec> {
    let v1::Object {
        id,
        class_name,
        shape,
        pose,
        movable,
        physics,
    } = o;
    if id.is_empty() {
        return Err(invalid(format!("{path}.id"), "must not be empty"));
    }
    bounded_id(format!("{path}.id"), id)?;
    bounded_id(format!("{path}.class_name"), class_name)?;
    let shape = shape_from(
        &format!("{path}.shape"),
        required(format!("{path}.shape"), shape.as_ref())?,
    )?;
    let pose = pose_from(
        &format!("{path}.pose"),
        required(format!("{path}.pose"), pose.as_ref())?,
    )?;
    let (mass, friction, brightness) = physics_from(path, physics.as_ref(), *movable)?;
    Ok(phys::ObjectSpec {
        id: id.clone(),
        class: class_name.clone(),
        shape,
        pose,
        movable: *movable,
        mass,
        friction,
        height: None,
        brightness,
    })
}

/// An object's mass (positive and bounded when it moves), friction and top face's grey, or
/// the defaults.
fn physics_from(
    path: &str,
    physics: Option<&v1::Physics>,
    movable: bool,
) -> Result<(f64, f64, Option<f64>)> {
    let Some(v1::Physics {
        mass,
        friction,
        brightness,
    }) = physics
    else {
        return Ok((
            phys::scene::DEFAULT_MASS,
            phys::scene::DEFAULT_FRICTION,
            None,
        ));
    };
    let mass = if movable {
        within(
            format!("{path}.physics.mass"),
            positive(format!("{path}.physics.mass"), *mass)?,
            MAX_MASS,
        )?
    } else {
        finite(format!("{path}.physics.mass"), *mass)?
    };
    let friction = within(
        format!("{path}.physics.friction"),
        non_negative(format!("{path}.physics.friction"), *friction)?,
        MAX_FRICTION,
    )?;
    let brightness = brightness
        .map(|g| {
            within(
                format!("{path}.physics.brightness"),
                non_negative(format!("{path}.physics.brightness"), g)?,
                255.0,
            )
        })
        .transpose()?;
    Ok((mass, friction, brightness))
}

/// The camera's light and sensor from the wire (absent: the defaults); the ranges are checked
/// with the rest of the settings (`settings.camera.…`).
fn camera_from(msg: Option<&v1::CameraSettings>) -> phys::render::Lighting {
    let d = phys::render::Lighting::default();
    let Some(v1::CameraSettings {
        table_brightness,
        unevenness,
        light_direction,
        noise,
        blur,
    }) = msg
    else {
        return d;
    };
    phys::render::Lighting {
        table_brightness: table_brightness.unwrap_or(d.table_brightness),
        unevenness: unevenness.unwrap_or(d.unevenness),
        direction: light_direction.unwrap_or(d.direction),
        noise: noise.unwrap_or(d.noise),
        blur: blur.unwrap_or(d.blur),
    }
}

/// World settings from the wire (absent: all defaults), validated (paths `settings.…`).
pub fn settings_from(msg: Option<&v1::SimSettings>) -> Result<phys::WorldSettings> {
    let d = phys::WorldSettings::default();
    let Some(v1::SimSettings {
        pusher_radius,
        push_distance,
        push_speed,
        position_noise,
        angle_noise,
        seed,
        tip_friction,
        object_friction,
        camera,
    }) = msg
    else {
        return Ok(d);
    };
    let s = phys::WorldSettings {
        pusher_radius: match pusher_radius {
            Some(v) => positive("settings.pusher_radius", *v)?,
            None => d.pusher_radius,
        },
        push_distance: match push_distance {
            Some(v) => push_distance_from(*v)?,
            None => d.push_distance,
        },
        push_speed: match push_speed {
            Some(v) => positive("settings.push_speed", *v)?,
            None => d.push_speed,
        },
        position_noise: within(
            "settings.position_noise",
            non_negative("settings.position_noise", *position_noise)?,
            1.0,
        )?,
        angle_noise: within(
            "settings.angle_noise",
            non_negative("settings.angle_noise", *angle_noise)?,
            std::f64::consts::PI,
        )?,
        seed: *seed,
        tip_friction: friction_or("settings.tip_friction", *tip_friction, d.tip_friction)?,
        object_friction: friction_or(
            "settings.object_friction",
            *object_friction,
            d.object_friction,
        )?,
        dt: d.dt,
        camera: camera_from(camera.as_ref()),
    };
    s.validate().map_err(|e| rooted(e, ""))?;
    if s.pusher_radius > 0.1 {
        return Err(invalid(
            "settings.pusher_radius",
            format!("must be at most 0.1 m, got {}", s.pusher_radius),
        ));
    }
    if s.push_speed > phys::tip_path::MAX_TIP_SPEED {
        return Err(invalid(
            "settings.push_speed",
            format!(
                "must be at most {} m/s, got {}",
                phys::tip_path::MAX_TIP_SPEED,
                s.push_speed
            ),
        ));
    }
    Ok(s)
}

/// A friction coefficient: `default` when unset, else in [0, MAX_FRICTION].
fn friction_or(field: &str, value: Option<f64>, default: f64) -> Result<f64> {
    match value {
        Some(v) => Ok(within(field, non_negative(field, v)?, MAX_FRICTION)?),
        None => Ok(default),
    }
}

/// `settings.push_distance`: positive, at most 1 m.
fn push_distance_from(v: f64) -> Result<f64> {
    let v = positive("settings.push_distance", v)?;
    if v > 1.0 {
        return Err(invalid(
            "settings.push_distance",
            format!("must be at most 1 m, got {v}"),
        ));
    }
    Ok(v)
}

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

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> v1::Scene {
        v1::Scene {
            table: Some(v1::Table {
                x_min: 0.0,
                x_max: 1.0,
                y_min: 0.0,
                y_max: 1.0,
            }),
            objects: vec![v1::Object {
                id: "a".into(),
                class_name: "box".into(),
                shape: Some(v1::Shape {
                    kind: Some(v1::shape::Kind::Box(v1::Box {
                        length: 0.1,
                        width: 0.05,
                    })),
                }),
                pose: Some(v1::Pose2 {
                    x: 0.5,
                    y: 0.5,
                    theta: 0.0,
                }),
                movable: true,
                physics: None,
            }],
        }
    }

    fn status_of(e: SimRequestError) -> tonic::Status {
        e.into()
    }

    #[test]
    fn converts_a_scene_with_defaults() {
        let s = scene_from(&scene()).unwrap();
        assert_eq!(s.objects[0].mass, phys::scene::DEFAULT_MASS);
        assert_eq!(
            s.objects[0].shape,
            phys::Shape::Box {
                length: 0.1,
                width: 0.05
            }
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let mut m = scene();
        if let Some(v1::shape::Kind::Box(b)) =
            m.objects[0].shape.as_mut().and_then(|s| s.kind.as_mut())
        {
            b.length = -1.0;
        }
        let e = scene_from(&m).unwrap_err();
        assert_eq!(
            e.to_string(),
            "scene.objects[0].shape.box.length: must be positive, got -1"
        );
        assert_eq!(status_of(e).code(), tonic::Code::InvalidArgument);

        let mut m = scene();
        m.objects[0].pose.as_mut().unwrap().theta = f64::NAN;
        assert!(
            scene_from(&m)
                .unwrap_err()
                .to_string()
                .starts_with("scene.objects[0].pose.theta")
        );

        let mut m = scene();
        m.objects.push(m.objects[0].clone());
        assert!(
            scene_from(&m)
                .unwrap_err()
                .to_string()
                .starts_with("scene.objects[1].id: duplicate")
        );

        let e = primitive_from("primitive", 0).unwrap_err();
        assert_eq!(e.to_string(), "primitive: must be specified");
        assert!(primitive_from("primitive", 99).is_err());
        assert_eq!(
            primitive_from("primitive", 5).unwrap(),
            phys::Primitive::RotPos
        );
    }

    #[test]
    fn settings_default_and_validate() {
        let s = settings_from(None).unwrap();
        assert_eq!(s, phys::WorldSettings::default());
        let bad = v1::SimSettings {
            pusher_radius: Some(f64::NAN),
            ..Default::default()
        };
        assert!(
            settings_from(Some(&bad))
                .unwrap_err()
                .to_string()
                .starts_with("settings.pusher_radius")
        );
        let noisy = v1::SimSettings {
            position_noise: 0.001,
            seed: 9,
            ..Default::default()
        };
        let s = settings_from(Some(&noisy)).unwrap();
        assert_eq!((s.position_noise, s.seed), (0.001, 9));
    }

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
        assert_eq!(status_of(e).code(), tonic::Code::InvalidArgument);
    }

    #[test]
    fn statuses_by_kind() {
        let nf = status_of(SimRequestError::UnknownWorld("w".into()));
        assert_eq!(nf.code(), tonic::Code::NotFound);
        let obj: SimRequestError = phys::PhysicsError::UnknownObject("x".into()).into();
        assert_eq!(status_of(obj).code(), tonic::Code::InvalidArgument);
        let fixed: SimRequestError = phys::PhysicsError::FixedObstacle("x".into()).into();
        let st = status_of(fixed);
        assert_eq!(st.code(), tonic::Code::InvalidArgument);
        assert!(st.message().starts_with("object_id"), "{}", st.message());
        let off: SimRequestError = phys::PhysicsError::OffTable("x".into()).into();
        assert_eq!(status_of(off).code(), tonic::Code::FailedPrecondition);
    }

    #[test]
    fn the_bridge_refuses_what_f32_physics_cannot_represent() {
        let mut m = scene();
        m.table.as_mut().unwrap().x_max = 1e6;
        let e = scene_from(&m).unwrap_err();
        assert!(e.to_string().starts_with("scene.table.x_max"), "{e}");
        let mut m = scene();
        m.table.as_mut().unwrap().y_max = 1e39;
        assert!(
            scene_from(&m)
                .unwrap_err()
                .to_string()
                .starts_with("scene.table.y_max")
        );
        let mut m = scene();
        m.objects[0].pose.as_mut().unwrap().y = -60.0;
        assert!(
            scene_from(&m)
                .unwrap_err()
                .to_string()
                .starts_with("scene.objects[0].pose.y")
        );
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
    fn push_distance_is_named_as_a_setting() {
        let s = v1::SimSettings {
            push_distance: Some(5.0),
            ..Default::default()
        };
        let e = settings_from(Some(&s)).unwrap_err();
        assert!(e.to_string().starts_with("settings.push_distance"), "{e}");
    }

    #[test]
    fn ids_are_bounded_and_errors_echo_them_clipped() {
        let long = "w".repeat(16 * 1024);
        let e = world_id(&long).unwrap_err();
        assert!(e.to_string().starts_with("world_id") && e.to_string().len() < 200);
        let e = SimRequestError::UnknownWorld("q".repeat(255));
        assert!(e.to_string().len() < 200, "{e}");
        let mut m = scene();
        m.objects[0].id = long.clone();
        assert!(scene_from(&m).unwrap_err().to_string().len() < 200);
        let mut m = scene();
        m.objects.push(m.objects[0].clone());
        m.objects[0].id = "d".repeat(200);
        m.objects[1].id = "d".repeat(200);
        let e = scene_from(&m).unwrap_err();
        assert!(e.to_string().starts_with("scene.objects[1].id") && e.to_string().len() < 200);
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

    #[test]
    fn polygons_beyond_the_point_limit_are_refused_before_any_geometry() {
        let mut m = scene();
        m.objects[0].shape = Some(v1::Shape {
            kind: Some(v1::shape::Kind::Polygon(v1::Polygon {
                points: vec![v1::Point2 { x: 0.0, y: 0.0 }; 20_000],
            })),
        });
        let e = check_polygon_points(Some(&m), 256).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("scene.objects[0].shape.polygon.points"),
            "{e}"
        );
        assert!(check_polygon_points(Some(&scene()), 256).is_ok());
    }

    #[test]
    fn interrupted_pushes_get_their_codes() {
        use taskspace_physics::Interruption;
        let code = |why| {
            status_of(SimRequestError::from(phys::PhysicsError::Interrupted {
                why,
                sim_s: 1.0,
            }))
            .code()
        };
        assert_eq!(code(Interruption::Deadline), tonic::Code::DeadlineExceeded);
        assert_eq!(code(Interruption::Cancelled), tonic::Code::Cancelled);
        assert_eq!(code(Interruption::Shutdown), tonic::Code::Unavailable);
    }
}
