//! `Scene` → the core's scene and start configuration, validated.

use crate::error::{
    FieldError, MAX_COORDINATE, bounded_id, clip, coordinate, derived_finite, positive, required,
    within,
};
use crate::v1;
use std::collections::HashSet;
use taskspace_core as core;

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
        let v1::Scene { table, objects } = msg;
        let table = table_from(required("scene.table", table.as_ref())?)?;
        let mut seen = HashSet::new();
        let mut movable = Vec::new();
        let mut poses = Vec::new();
        let mut obstacles = Vec::new();
        for (k, o) in objects.iter().enumerate() {
            let path = format!("scene.objects[{k}]");
            let v1::Object {
                id,
                class_name,
                shape,
                pose,
                movable: is_movable,
                physics: _,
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
            let shape = shape_from(
                &format!("{path}.shape"),
                required(format!("{path}.shape"), shape.as_ref())?,
            )?;
            let pose = pose_from(
                &format!("{path}.pose"),
                required(format!("{path}.pose"), pose.as_ref())?,
            )?;
            if *is_movable {
                movable.push(core::Object {
                    id: id.clone(),
                    class: class_name.clone(),
                    shape,
                });
                poses.push(pose);
            } else {
                obstacles.push(core::Obstacle {
                    id: id.clone(),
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

fn table_from(t: &v1::Table) -> Result<core::Table, FieldError> {
    let v1::Table {
        x_min,
        x_max,
        y_min,
        y_max,
    } = *t;
    let table = core::Table {
        x_min: coordinate("scene.table.x_min", x_min)?,
        x_max: coordinate("scene.table.x_max", x_max)?,
        y_min: coordinate("scene.table.y_min", y_min)?,
        y_max: coordinate("scene.table.y_max", y_max)?,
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

/// A pose, every component finite and within the physical range ([`MAX_COORDINATE`](crate::error::MAX_COORDINATE)).
pub fn pose_from(path: &str, p: &v1::Pose2) -> Result<core::Pose, FieldError> {
    let v1::Pose2 { x, y, theta } = *p;
    Ok(core::Pose::new(
        coordinate(format!("{path}.x"), x)?,
        coordinate(format!("{path}.y"), y)?,
        coordinate(format!("{path}.theta"), theta)?,
    ))
}

/// A wire shape read with every length and point finite and within ±`limit`: the reading
/// both services share. Each adds its own checks on top — the planner [`shape_from`], the
/// bridge the physics' own validation.
pub fn shape_within(path: &str, s: &v1::Shape, limit: f64) -> Result<core::Shape, FieldError> {
    let v1::Shape { kind } = s;
    let length = |field: String, v: f64| within(field, v, limit);
    Ok(match required(format!("{path}.kind"), kind.as_ref())? {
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
    })
}

/// Most points of one polygon outline.
pub const MAX_POLYGON_POINTS: usize = 256;

/// A footprint for the planner: [`shape_within`] the physical range, with positive sizes and
/// polygons of three to [`MAX_POLYGON_POINTS`] points and a finite, non-zero area.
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
    match &shape {
        core::Shape::Disk { radius } => {
            positive(format!("{path}.disk.radius"), *radius)?;
        }
        core::Shape::Box { length, width } => {
            positive(format!("{path}.box.length"), *length)?;
            positive(format!("{path}.box.width"), *width)?;
        }
        core::Shape::Polygon { points: pts } => {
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
    }
    Ok(shape)
}
