//! The scene part of a scenario file (`tabletop-scenario/1`, see `scenarios/README.md`): the
//! table and its objects, read the same way by the clients (which add the objective and the
//! models) and by the sim (which adds nothing). One reader, so the two cannot disagree on what
//! a file means.

use crate::pose::Pose;
use crate::shape::Shape;
use crate::table::Table;
use serde::{Deserialize, Serialize};

/// `objects[]` of a scenario file.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
pub struct ScenarioObject {
    /// Unique id.
    pub id: String,
    /// The class selectors such as `class:plate` match (empty when the file gives none).
    #[serde(default)]
    pub class: String,
    /// The footprint.
    pub shape: Shape,
    /// The start pose.
    pub pose: Pose,
    /// False for fixed obstacles (default true).
    #[serde(default = "yes")]
    pub movable: bool,
    /// Mass and friction for the sim (its defaults when absent).
    #[serde(default)]
    pub physics: Option<PhysicsSpec>,
}

fn yes() -> bool {
    true
}

/// `physics` of an object.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
pub struct PhysicsSpec {
    /// Mass, kg.
    pub mass: f64,
    /// Coulomb friction against the table.
    pub friction: f64,
    /// Grey of the top face under even light as the sim's overhead camera renders it (0–255;
    /// default 200 for movable objects, 160 for fixed obstacles). Near the table's grey (80 by
    /// default), an object is hard to tell from the table, as under a real camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brightness: Option<f64>,
}

/// The table and objects of a scenario file; its other keys (objective, models, the paper's
/// figures) are left to the readers that need them.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
pub struct SceneFile {
    /// `table`.
    pub table: Table,
    /// `objects`.
    pub objects: Vec<ScenarioObject>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_defaults_to_movable_classless_and_without_physics() {
        let f: SceneFile = serde_json::from_str(
            r#"{"format": "tabletop-scenario/1", "table": {"x_min": 0, "x_max": 1, "y_min": 0, "y_max": 1},
                "objects": [{"id": "a", "shape": {"disk": {"radius": 0.1}},
                             "pose": {"x": 0.5, "y": 0.5, "theta": 0}}]}"#,
        )
        .unwrap();
        let a = &f.objects[0];
        assert!(a.movable && a.class.is_empty() && a.physics.is_none());
        assert_eq!(a.shape, Shape::Disk { radius: 0.1 });
    }
}
