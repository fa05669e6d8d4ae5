//! Scenes from the wire, for the physics: the checks both services share (`crate::scene`'s
//! `read_scene`) within the range the bridge's f32 physics is accurate in, each object's mass,
//! friction and grey, then the physics' own checks of the scene.

use taskspace_physics as phys;

use super::{MAX_FRICTION, MAX_MASS, MAX_SIM_COORDINATE, MAX_SIM_HEADING, Result};
use super::{invalid, rooted};
use crate::error::{FieldError, finite, non_negative, positive, within};
use crate::scene::{CheckedScene, SceneObject, SceneRules, pose_within, read_scene, shape_within};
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

/// How the bridge reads a scene: coordinates within ±[`MAX_SIM_COORDINATE`], headings within
/// ±[`MAX_SIM_HEADING`], footprints by [`shape_within`] that range.
pub const BRIDGE_RULES: SceneRules = SceneRules {
    coordinate: MAX_SIM_COORDINATE,
    heading: MAX_SIM_HEADING,
    shape: shape_from,
};

/// A pose from the wire: x and y within ±[`MAX_SIM_COORDINATE`], the heading within
/// ±[`MAX_SIM_HEADING`].
pub fn pose_from(path: &str, msg: &v1::Pose2) -> Result<phys::Pose2> {
    Ok(pose_within(path, msg, MAX_SIM_COORDINATE, MAX_SIM_HEADING)?)
}

/// A shape for the bridge: the shared reading within the sim's accurate range; the 1 mm floor
/// and the outline are the physics' own checks (`SceneSpec::validate`).
fn shape_from(path: &str, msg: &v1::Shape) -> std::result::Result<phys::Shape, FieldError> {
    shape_within(path, msg, MAX_SIM_COORDINATE)
}

/// A scene from the wire, validated (field paths start with `scene.`): the checks both
/// services share ([`read_scene`] under [`BRIDGE_RULES`]), each object's physics, then the
/// physics' own. Objects without `physics` get the sim's default mass and friction.
pub fn scene_from(msg: &v1::Scene) -> Result<phys::SceneSpec> {
    let CheckedScene { table, objects } = read_scene(msg, &BRIDGE_RULES, object_from)?;
    let scene = phys::SceneSpec { table, objects };
    scene.validate().map_err(|e| rooted(e, "scene."))?;
    Ok(scene)
}

/// One object, read with the shared checks, for the physics: its mass, friction and grey.
fn object_from(o: SceneObject<'_>) -> std::result::Result<phys::ObjectSpec, FieldError> {
    let SceneObject {
        path,
        id,
        class,
        shape,
        pose,
        movable,
        physics,
    } = o;
    let Material {
        mass,
        friction,
        brightness,
    } = physics_from(&path, physics, movable)?;
    Ok(phys::ObjectSpec {
        id: id.to_owned(),
        class: class.to_owned(),
        shape,
        pose,
        movable,
        mass,
        friction,
        height: None,
        brightness,
    })
}

/// What an object's `physics` gives the simulator.
struct Material {
    /// kg: positive and bounded when the object moves.
    mass: f64,
    /// Coulomb friction coefficient with the table.
    friction: f64,
    /// The top face's grey for the camera (`None`: the renderer's own).
    brightness: Option<f64>,
}

/// An object's [`Material`] from its `physics`, or the defaults.
fn physics_from(
    path: &str,
    physics: Option<&v1::Physics>,
    movable: bool,
) -> std::result::Result<Material, FieldError> {
    let Some(v1::Physics {
        mass,
        friction,
        brightness,
    }) = physics
    else {
        return Ok(Material {
            mass: phys::scene::DEFAULT_MASS,
            friction: phys::scene::DEFAULT_FRICTION,
            brightness: None,
        });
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
    Ok(Material {
        mass,
        friction,
        brightness,
    })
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

    #[test]
    fn both_services_answer_the_shared_checks_alike() {
        type Change = fn(&mut v1::Scene);
        let cases: [(&str, Change); 9] = [
            ("no table", |m| m.table = None),
            ("inverted table", |m| m.table.as_mut().unwrap().y_max = -1.0),
            ("empty id", |m| m.objects[0].id = String::new()),
            ("long class", |m| m.objects[0].class_name = "c".repeat(300)),
            ("duplicate id", |m| m.objects.push(m.objects[0].clone())),
            ("no shape", |m| m.objects[0].shape = None),
            ("negative box", |m| {
                m.objects[0].shape = Some(v1::Shape {
                    kind: Some(v1::shape::Kind::Box(v1::Box {
                        length: -0.1,
                        width: 0.05,
                    })),
                })
            }),
            ("no pose", |m| m.objects[0].pose = None),
            ("NaN pose", |m| {
                m.objects[0].pose.as_mut().unwrap().x = f64::NAN
            }),
        ];
        for (what, change) in cases {
            let mut m = scene();
            change(&mut m);
            let planner = crate::scene::SceneParts::try_from(&m)
                .unwrap_err()
                .to_string();
            let bridge = scene_from(&m).unwrap_err().to_string();
            assert_eq!(planner, bridge, "{what}");
        }
    }

    #[test]
    fn the_bridge_reads_headings_in_its_narrower_range() {
        let mut m = scene();
        m.objects[0].pose.as_mut().unwrap().theta = 200.0;
        let e = scene_from(&m).unwrap_err();
        assert!(
            e.to_string().starts_with("scene.objects[0].pose.theta"),
            "{e}"
        );
        crate::scene::SceneParts::try_from(&m).expect("the planner reads headings to 1e4");
    }
}
