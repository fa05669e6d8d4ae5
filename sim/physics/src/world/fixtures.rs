//! Scenes the world's tests build: a 1 m square table and 12 × 8 cm boxes on it.

use crate::scene::{ObjectSpec, Pose2, Shape, Table};

/// A movable object of 0.4 kg and friction 0.4.
pub(super) fn object(id: &str, shape: Shape, x: f64, y: f64, theta: f64) -> ObjectSpec {
    ObjectSpec {
        id: id.into(),
        class: "thing".into(),
        shape,
        pose: Pose2::new(x, y, theta),
        movable: true,
        mass: 0.4,
        friction: 0.4,
        height: None,
        brightness: None,
    }
}

/// The table: 1 m by 1 m, from the origin.
pub(super) fn table() -> Table {
    Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 1.0,
    }
}

/// A movable 12 × 8 cm box.
pub(super) fn boxed(id: &str, x: f64, y: f64, theta: f64) -> ObjectSpec {
    object(
        id,
        Shape::Box {
            length: 0.12,
            width: 0.08,
        },
        x,
        y,
        theta,
    )
}
