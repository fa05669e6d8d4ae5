//! `Scene` from the wire, validated once for both services: [`read_scene`] checks what the
//! planner and the bridge share — the table's edges and extent, each object's id, class,
//! footprint and pose, unique ids — by field path, within the range each service reads
//! coordinates in ([`SceneRules`]), and hands every object to the service's own conversion.
//! Here the planner's: the core's scene and start configuration ([`SceneParts`]); the bridge's
//! is `sim::scene`.

use crate::error::{
    FieldError, MAX_COORDINATE, bounded_id, clip, derived_finite, positive, required, within,
};
use crate::v1;
use std::collections::HashSet;
use taskspace_core as core;

/// What differs between the services' readings of a scene: the range of coordinates and
/// headings, and how a footprint is read.
#[derive(Clone, Copy, Debug)]
pub struct SceneRules {
    /// Largest |coordinate| of a table edge or a position, meters.
    pub coordinate: f64,
    /// Largest |heading|, radians.
    pub heading: f64,
    /// Reads one footprint at a field path (`scene.objects[k].shape`).
    pub shape: fn(&str, &v1::Shape) -> Result<core::Shape, FieldError>,
}

/// The planner's reading: everything within ±[`MAX_COORDINATE`], footprints by [`shape_from`].
pub const PLANNER_RULES: SceneRules = SceneRules {
    coordinate: MAX_COORDINATE,
    heading: MAX_COORDINATE,
    shape: shape_from,
};

/// One object of a scene that passed the checks both services share, for the service's own
/// conversion.
#[derive(Clone, Debug)]
pub struct SceneObject<'a> {
    /// Its field path, `scene.objects[k]`.
    pub path: String,
    /// Its id: non-empty, bounded, unique in the scene.
    pub id: &'a str,
    /// Its class name, bounded.
    pub class: &'a str,
    /// Its footprint, as the rules read it.
    pub shape: core::Shape,
    /// Its pose, within the rules' range.
    pub pose: core::Pose,
    /// `false` for a fixed obstacle.
    pub movable: bool,
    /// Its physical properties, if given (the planner has no use for them).
    pub physics: Option<&'a v1::Physics>,
}

/// A scene read by [`read_scene`]: the table, and each object as the service converted it.
#[derive(Clone, Debug)]
pub struct CheckedScene<T> {
    /// The table: edges within range, positive extent.
    pub table: core::Table,
    /// The objects, in request order.
    pub objects: Vec<T>,
}

/// Reads a scene under `rules`, checking what both services share, and converts each object
/// with `convert` as soon as it is read (so the first wrong field in request order is the one
/// named): the table (required, edges within range, `x_max > x_min`, `y_max > y_min`, a finite
/// extent); per object its id (non-empty, bounded, unique), class name (bounded), shape
/// (required, read by `rules.shape`) and pose (required, within range).
pub fn read_scene<'a, T>(
    msg: &'a v1::Scene,
    rules: &SceneRules,
    mut convert: impl FnMut(SceneObject<'a>) -> Result<T, FieldError>,
) -> Result<CheckedScene<T>, FieldError> {
    let v1::Scene { table, objects } = msg;
    let table = table_within(required("scene.table", table.as_ref())?, rules.coordinate)?;
    let mut seen = HashSet::new();
    let objects = objects
        .iter()
        .enumerate()
        .map(|(k, o)| {
            convert(read_object(
                format!("scene.objects[{k}]"),
                o,
                rules,
                &mut seen,
            )?)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(CheckedScene { table, objects })
}

/// One object at `path`, its id not among `seen` (which it joins).
fn read_object<'a>(
    path: String,
    o: &'a v1::Object,
    rules: &SceneRules,
    seen: &mut HashSet<&'a str>,
) -> Result<SceneObject<'a>, FieldError> {
    let v1::Object {
        id,
        class_name,
        shape,
        pose,
        movable,
        physics,
    } = o;
    if id.is_empty() {
        return Err(FieldError::new(format!("{path}.id"), "must not be empty"));
    }
    bounded_id(format!("{path}.id"), id)?;
    bounded_id(format!("{path}.class_name"), class_name)?;
    if !seen.insert(id.as_str()) {
        return Err(FieldError::new(
            format!("{path}.id"),
            format!("duplicate id {:?}", clip(id)),
        ));
    }
    let shape = (rules.shape)(
        &format!("{path}.shape"),
        required(format!("{path}.shape"), shape.as_ref())?,
    )?;
    let pose = pose_within(
        &format!("{path}.pose"),
        required(format!("{path}.pose"), pose.as_ref())?,
        rules.coordinate,
        rules.heading,
    )?;
    Ok(SceneObject {
        path,
        id,
        class: class_name,
        shape,
        pose,
        movable: *movable,
        physics: physics.as_ref(),
    })
}

/// A validated scene: the core's static scene, the start configuration, and every object's id
/// in request order with where it went (movable index or obstacle index).
#[derive(Clone, Debug)]
pub struct SceneParts {
    /// Table, movable objects, obstacles.
    pub scene: core::Scene,
    /// The movable objects' poses, indexed like `scene.objects`.
    pub start: core::Configuration,
}

impl TryFrom<&v1::Scene> for SceneParts {
    type Error = FieldError;

    fn try_from(msg: &v1::Scene) -> Result<Self, FieldError> {
        let CheckedScene { table, objects } = read_scene(msg, &PLANNER_RULES, Ok)?;
        let mut movable = Vec::new();
        let mut poses = Vec::new();
        let mut obstacles = Vec::new();
        for o in objects {
            let SceneObject {
                id,
                class,
                shape,
                pose,
                movable: is_movable,
                path: _,
                physics: _,
            } = o;
            if is_movable {
                movable.push(core::Object {
                    id: id.to_owned(),
                    class: class.to_owned(),
                    shape,
                });
                poses.push(pose);
            } else {
                obstacles.push(core::Obstacle {
                    id: id.to_owned(),
                    shape,
                    pose,
                });
            }
        }
        if movable.is_empty() {
            return Err(FieldError::new(
                "scene.objects",
                "no movable object: nothing to push",
            ));
        }
        Ok(SceneParts {
            scene: core::Scene {
                table,
                objects: movable,
                obstacles,
            },
            start: core::Configuration::new(poses),
        })
    }
}

/// The table with every edge finite and within ±`limit`, each maximum above its minimum, and
/// a finite width, depth and area.
fn table_within(t: &v1::Table, limit: f64) -> Result<core::Table, FieldError> {
    let v1::Table {
        x_min,
        x_max,
        y_min,
        y_max,
    } = *t;
    let table = core::Table {
        x_min: within("scene.table.x_min", x_min, limit)?,
        x_max: within("scene.table.x_max", x_max, limit)?,
        y_min: within("scene.table.y_min", y_min, limit)?,
        y_max: within("scene.table.y_max", y_max, limit)?,
    };
    if table.x_max <= table.x_min {
        return Err(FieldError::new(
            "scene.table.x_max",
            format!("must exceed x_min ({x_min}), got {x_max}"),
        ));
    }
    if table.y_max <= table.y_min {
        return Err(FieldError::new(
            "scene.table.y_max",
            format!("must exceed y_min ({y_min}), got {y_max}"),
        ));
    }
    // Each edge may be fine while the table's extent overflows (y_min = -1e308,
    // y_max = 1e308): the planner samples over the width, height and area.
    let width = derived_finite(
        "scene.table.x_max",
        "the width x_max - x_min",
        x_max - x_min,
    )?;
    let height = derived_finite(
        "scene.table.y_max",
        "the depth y_max - y_min",
        y_max - y_min,
    )?;
    derived_finite("scene.table", "the area", width * height)?;
    Ok(table)
}

/// A pose, every component finite and within the physical range ([`MAX_COORDINATE`]).
pub fn pose_from(path: &str, p: &v1::Pose2) -> Result<core::Pose, FieldError> {
    pose_within(path, p, MAX_COORDINATE, MAX_COORDINATE)
}

/// A pose with x and y finite and within ±`coordinate`, the heading within ±`heading`.
pub fn pose_within(
    path: &str,
    p: &v1::Pose2,
    coordinate: f64,
    heading: f64,
) -> Result<core::Pose, FieldError> {
    let v1::Pose2 { x, y, theta } = *p;
    Ok(core::Pose::new(
        within(format!("{path}.x"), x, coordinate)?,
        within(format!("{path}.y"), y, coordinate)?,
        within(format!("{path}.theta"), theta, heading)?,
    ))
}

/// A wire shape read with every length and point finite and within ±`limit`, and a disk's
/// radius and a box's sides positive: the reading both services share. Each adds its own
/// checks on top — the planner [`shape_from`], the bridge the physics' own validation.
pub fn shape_within(path: &str, s: &v1::Shape, limit: f64) -> Result<core::Shape, FieldError> {
    let v1::Shape { kind } = s;
    let length = |field: String, v: f64| within(field, v, limit);
    let shape = match required(format!("{path}.kind"), kind.as_ref())? {
        v1::shape::Kind::Disk(v1::Disk { radius }) => core::Shape::Disk {
            radius: length(format!("{path}.disk.radius"), *radius)?,
        },
        v1::shape::Kind::Box(v1::Box { length: l, width }) => core::Shape::Box {
            length: length(format!("{path}.box.length"), *l)?,
            width: length(format!("{path}.box.width"), *width)?,
        },
        v1::shape::Kind::Polygon(v1::Polygon { points }) => core::Shape::Polygon {
            points: points
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let v1::Point2 { x, y } = *p;
                    Ok([
                        length(format!("{path}.polygon.points[{i}].x"), x)?,
                        length(format!("{path}.polygon.points[{i}].y"), y)?,
                    ])
                })
                .collect::<Result<Vec<_>, FieldError>>()?,
        },
    };
    match &shape {
        core::Shape::Disk { radius } => {
            positive(format!("{path}.disk.radius"), *radius)?;
        }
        core::Shape::Box { length, width } => {
            positive(format!("{path}.box.length"), *length)?;
            positive(format!("{path}.box.width"), *width)?;
        }
        core::Shape::Polygon { .. } => {}
    }
    Ok(shape)
}

/// Most points of one polygon outline.
pub const MAX_POLYGON_POINTS: usize = 256;

/// A footprint for the planner: [`shape_within`] the physical range, polygons of three to
/// [`MAX_POLYGON_POINTS`] points and a finite, non-zero area.
pub fn shape_from(path: &str, s: &v1::Shape) -> Result<core::Shape, FieldError> {
    let points = format!("{path}.polygon.points");
    if let Some(v1::shape::Kind::Polygon(p)) = &s.kind
        && p.points.len() > MAX_POLYGON_POINTS
    {
        return Err(FieldError::new(
            points,
            format!(
                "{} points exceed the limit of {MAX_POLYGON_POINTS}",
                p.points.len()
            ),
        ));
    }
    let shape = shape_within(path, s, MAX_COORDINATE)?;
    if let core::Shape::Polygon { points: pts } = &shape {
        if pts.len() < 3 {
            return Err(FieldError::new(
                points,
                format!("needs at least 3 points, got {}", pts.len()),
            ));
        }
        let area2: f64 = (0..pts.len())
            .map(|i| {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        derived_finite(points.clone(), "the area", area2)?;
        if area2.abs() < 1e-12 {
            return Err(FieldError::new(points, "encloses no area"));
        }
    }
    Ok(shape)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 m table with a box and a fixed disk on it.
    fn scene() -> v1::Scene {
        let object = |id: &str, kind, movable| v1::Object {
            id: id.into(),
            class_name: "thing".into(),
            shape: Some(v1::Shape { kind: Some(kind) }),
            pose: Some(v1::Pose2 {
                x: 0.5,
                y: 0.5,
                theta: 0.0,
            }),
            movable,
            physics: None,
        };
        v1::Scene {
            table: Some(v1::Table {
                x_min: 0.0,
                x_max: 1.0,
                y_min: 0.0,
                y_max: 1.0,
            }),
            objects: vec![
                object(
                    "a",
                    v1::shape::Kind::Box(v1::Box {
                        length: 0.1,
                        width: 0.05,
                    }),
                    true,
                ),
                object(
                    "post",
                    v1::shape::Kind::Disk(v1::Disk { radius: 0.02 }),
                    false,
                ),
            ],
        }
    }

    fn error(m: &v1::Scene) -> String {
        SceneParts::try_from(m).unwrap_err().to_string()
    }

    #[test]
    fn splits_movable_objects_from_obstacles() {
        let SceneParts { scene, start } = SceneParts::try_from(&scene()).unwrap();
        assert_eq!(scene.objects.len(), 1);
        assert_eq!(scene.obstacles.len(), 1);
        assert_eq!(scene.obstacles[0].id, "post");
        assert_eq!(start.len(), 1);
    }

    #[test]
    fn the_shared_checks_name_the_field() {
        let mut m = scene();
        m.table.as_mut().unwrap().x_max = -1.0;
        assert_eq!(
            error(&m),
            "scene.table.x_max: must exceed x_min (0), got -1"
        );
        let mut m = scene();
        m.objects[1].id = "a".into();
        assert_eq!(error(&m), "scene.objects[1].id: duplicate id \"a\"");
        let mut m = scene();
        m.objects[1].shape = Some(v1::Shape {
            kind: Some(v1::shape::Kind::Disk(v1::Disk { radius: 0.0 })),
        });
        assert_eq!(
            error(&m),
            "scene.objects[1].shape.disk.radius: must be positive, got 0"
        );
        let mut m = scene();
        m.objects[0].pose = None;
        assert_eq!(error(&m), "scene.objects[0].pose: is required");
    }

    #[test]
    fn a_scene_without_a_movable_object_is_refused() {
        let mut m = scene();
        m.objects.remove(0);
        assert_eq!(
            error(&m),
            "scene.objects: no movable object: nothing to push"
        );
    }
}
