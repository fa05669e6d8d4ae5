//! Small valid requests for tests and benchmarks, built once here rather than in every test
//! (behind the `fixtures` feature, and in this crate's own tests).

use crate::v1;

/// A movable disk of `radius` at (`x`, `y`), of class `disk`.
pub fn disk(id: impl Into<String>, radius: f64, x: f64, y: f64) -> v1::Object {
    v1::Object {
        id: id.into(),
        class_name: "disk".into(),
        shape: Some(v1::Shape {
            kind: Some(v1::shape::Kind::Disk(v1::Disk { radius })),
        }),
        pose: Some(v1::Pose2 { x, y, theta: 0.0 }),
        movable: true,
        physics: None,
    }
}

/// A scene of `objects` on a table from the origin to (`x_max`, `y_max`).
pub fn scene(x_max: f64, y_max: f64, objects: Vec<v1::Object>) -> v1::Scene {
    v1::Scene {
        table: Some(v1::Table {
            x_min: 0.0,
            x_max,
            y_min: 0.0,
            y_max,
        }),
        objects,
    }
}

/// SPREAD (Eq. 1) over every object, weight 1.
pub fn spread_all() -> v1::Objective {
    v1::Objective {
        terms: vec![v1::Term {
            kind: v1::TermKind::Spread as i32,
            select: vec!["*".into()],
            weight: 1.0,
            target: None,
            period: None,
        }],
    }
}

/// Two disks of 5 cm radius side by side on a 1 × 0.8 m table, SPREAD over both, one model
/// for the class with every primitive moving 1 cm along x; no options.
pub fn two_disks_plan() -> v1::PlanRequest {
    let primitives = (1..=6)
        .map(|p| v1::PrimitiveModel {
            primitive: p,
            mean: Some(v1::Displacement {
                dx: 0.01,
                dy: 0.0,
                dtheta: 0.0,
            }),
            covariance: vec![],
            std: None,
            samples: 1,
        })
        .collect();
    v1::PlanRequest {
        scene: Some(scene(
            1.0,
            0.8,
            vec![disk("a", 0.05, 0.4, 0.4), disk("b", 0.05, 0.6, 0.4)],
        )),
        objective: Some(spread_all()),
        models: vec![v1::ActionModel {
            key: Some(v1::action_model::Key::ClassName("disk".into())),
            primitives,
        }],
        options: None,
        target_poses: vec![],
        warm_start: vec![],
    }
}

/// A world of `n` disks of 1 cm radius on a 4 cm grid over a table just large enough.
pub fn disk_grid(n: usize) -> v1::CreateWorldRequest {
    let side = (n as f64).sqrt().ceil() as usize;
    let objects = (0..n)
        .map(|i| {
            let (col, row) = (i % side, i / side);
            disk(
                format!("d{i}"),
                0.01,
                0.04 * col as f64 + 0.05,
                0.04 * row as f64 + 0.05,
            )
        })
        .collect();
    let extent = 0.04 * side as f64 + 0.1;
    v1::CreateWorldRequest {
        scene: Some(scene(extent, extent, objects)),
        settings: None,
    }
}
