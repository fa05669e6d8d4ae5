//! How far past its budget the planner runs on a large scene: `n` disks on a grid under one
//! spread term (Eq. 1), planned with a short budget; prints budget, wall time and overrun per
//! size, and the same for a stop flag set mid-run (a cancel, at 1.5 × the budget). Run with
//! `[BUDGET_MS=100] cargo run --release -p taskspace-core --example overrun [-- SIZES...]`.

use std::time::{Duration, Instant};
use taskspace_core::*;

fn model(step: f64) -> ActionModel {
    let m = |dx, dy, dtheta| PrimitiveModel {
        mean: Displacement { dx, dy, dtheta },
        covariance: [[1e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 1e-4]],
        samples: 10,
    };
    ActionModel::new([
        m(step, 0.0, 0.0),
        m(-step, 0.0, 0.0),
        m(0.0, step, 0.0),
        m(0.0, -step, 0.0),
        m(0.0, step * 0.5, 0.1),
        m(0.0, -step * 0.5, -0.1),
    ])
}

/// `n` disks of radius 2 cm on a grid 6 cm apart, on a table just large enough.
fn crowd(n: usize) -> Problem {
    let side = (n as f64).sqrt().ceil() as usize;
    let extent = 0.06 * side as f64 + 0.1;
    let scene = Scene {
        table: Table {
            x_min: 0.0,
            x_max: extent * 1.5,
            y_min: 0.0,
            y_max: extent * 1.5,
        },
        objects: (0..n)
            .map(|i| Object {
                id: format!("d{i}"),
                class: "disk".into(),
                shape: Shape::Disk { radius: 0.02 },
            })
            .collect(),
        obstacles: vec![],
    };
    let poses = (0..n)
        .map(|i| {
            Pose::new(
                0.08 + 0.06 * (i % side) as f64,
                0.08 + 0.06 * (i / side) as f64,
                0.0,
            )
        })
        .collect();
    let objective = Objective::new(
        &scene,
        &[TermSpec {
            kind: TermKind::Spread,
            select: vec![Selector::parse("*").unwrap()],
            weight: 1.0,
            target: None,
            period: None,
        }],
    )
    .unwrap();
    let models = (0..n).map(|_| model(0.02)).collect();
    Problem::new(scene, Configuration::new(poses), objective, models, 0.01).unwrap()
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![100, 300, 500]
    } else {
        sizes
    };
    let budget = Duration::from_millis(
        std::env::var("BUDGET_MS")
            .ok()
            .and_then(|b| b.parse().ok())
            .unwrap_or(100),
    );
    println!("objects  budget_ms  wall_ms  overrun_ms  cancel_after_ms  cancel_overrun_ms");
    for n in sizes {
        let p = crowd(n);
        let options = Options::default();
        let t = Termination::Deadline(Instant::now() + budget);
        let started = Instant::now();
        let _ = plan_parallel(&p, &options, &t, 1, &Silent);
        let wall = started.elapsed();
        let flag = StopFlag::new();
        let t = Termination::Flag(flag.clone());
        let cancel_at = budget + budget / 2;
        let setter = {
            let flag = flag.clone();
            std::thread::spawn(move || {
                std::thread::sleep(cancel_at);
                (flag.stop(), Instant::now()).1
            })
        };
        let _ = plan_parallel(&p, &options, &t, 1, &Silent);
        let stopped = Instant::now();
        let set = setter.join().unwrap();
        println!(
            "{n:7}  {:9}  {:7.0}  {:10.0}  {:15}  {:17.0}",
            budget.as_millis(),
            wall.as_secs_f64() * 1e3,
            (wall.saturating_sub(budget)).as_secs_f64() * 1e3,
            cancel_at.as_millis(),
            stopped.saturating_duration_since(set).as_secs_f64() * 1e3
        );
    }
}
