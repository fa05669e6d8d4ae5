//! Scenes from the wire, for the physics: the table and objects within the range the bridge's
//! f32 physics is accurate in, each object's mass, friction and grey, then the physics' own
//! checks of the scene.

use taskspace_physics as phys;

use super::{MAX_FRICTION, MAX_MASS, MAX_SIM_COORDINATE, MAX_SIM_HEADING, Result};
use super::{invalid, rooted, sim_coordinate};
use crate::error::{bounded_id, clip, finite, non_negative, positive, required, within};
use crate::v1;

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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 m table with one 10 × 5 cm box on it.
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
        assert_eq!(tonic::Status::from(e).code(), tonic::Code::InvalidArgument);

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
    }

    #[test]
    fn object_ids_are_bounded_and_errors_echo_them_clipped() {
        let long = "w".repeat(16 * 1024);
        let mut m = scene();
        m.objects[0].id = long;
        assert!(scene_from(&m).unwrap_err().to_string().len() < 200);
        let mut m = scene();
        m.objects.push(m.objects[0].clone());
        m.objects[0].id = "d".repeat(200);
        m.objects[1].id = "d".repeat(200);
        let e = scene_from(&m).unwrap_err();
        assert!(e.to_string().starts_with("scene.objects[1].id") && e.to_string().len() < 200);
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
}
