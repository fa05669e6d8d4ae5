//! The scene: a table, the movable objects, the fixed obstacles, and joint configurations.

use crate::pose::Pose;
use crate::shape::Shape;
use crate::table::Table;

/// A movable object: something the robot may push.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Unique identifier in the scene.
    pub id: String,
    /// The kind of object; selectors and shared models refer to it.
    pub class: String,
    /// Footprint in the object's own frame.
    pub shape: Shape,
}

/// A fixed obstacle: never pushed, and nothing movable may overlap it. Obstacles may touch or
/// overlap each other (a U of walls).
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Unique identifier in the scene.
    pub id: String,
    /// Footprint in the obstacle's own frame.
    pub shape: Shape,
    /// Where it stands.
    pub pose: Pose,
}

/// The static part of the task space: the table, the movable objects (whose poses make up a
/// [`Configuration`]) and the fixed obstacles.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The table.
    pub table: Table,
    /// The movable objects, indexed like a configuration's poses.
    pub objects: Vec<Object>,
    /// The fixed obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    /// Index of the movable object with this id.
    pub fn object_index(&self, id: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.id == id)
    }
}

/// A joint configuration of the task space: the pose of every movable object, indexed like
/// [`Scene::objects`] — one point of the space the RRT searches.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Configuration {
    /// One pose per movable object.
    pub poses: Vec<Pose>,
}

impl Configuration {
    /// A configuration from one pose per object.
    pub fn new(poses: Vec<Pose>) -> Self {
        Self { poses }
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True with no objects.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}

/// A 1 m × 1 m table with a corner at the origin, for tests.
#[cfg(test)]
pub(crate) fn unit_table() -> Table {
    Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 1.0,
    }
}

#[cfg(test)]
impl Scene {
    /// A scene on [`unit_table`] with these objects (id and class alike), no obstacles.
    pub(crate) fn on_unit_table(objects: &[(&str, Shape)]) -> Scene {
        Scene {
            table: unit_table(),
            objects: objects
                .iter()
                .map(|(id, shape)| Object {
                    id: (*id).into(),
                    class: (*id).into(),
                    shape: shape.clone(),
                })
                .collect(),
            obstacles: vec![],
        }
    }
}
