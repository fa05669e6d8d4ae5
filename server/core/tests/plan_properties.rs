//! Invariants of the planner's plans, over random scenes: every state of every streamed plan
//! is valid; the same seed gives the same plan; a scene where nothing is reachable still
//! returns a status before its deadline.

use proptest::prelude::*;
use rand::SeedableRng;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use taskspace_core::*;

fn model(step: f64, turn: f64) -> ActionModel {
    let m = |dx, dy, dtheta| PrimitiveModel {
        mean: Displacement { dx, dy, dtheta },
        covariance: [[0.0; 3]; 3],
        samples: 0,
    };
    ActionModel::new([
        m(step, 0.0, 0.0),
        m(-step, 0.0, 0.0),
        m(0.0, step * 0.9, 0.0),
        m(0.0, -step * 0.9, 0.0),
        m(0.0, step * 0.5, turn),
        m(0.0, -step * 0.5, -turn),
    ])
}

fn spec(kind: TermKind, sel: &str, weight: f64) -> TermSpec {
    TermSpec {
        kind,
        select: vec![Selector::parse(sel).unwrap()],
        weight,
        target: None,
        period: None,
    }
}

/// A scene of disks and boxes at the given poses, with one fixed obstacle in the middle.
fn problem(poses: Vec<Pose>, boxes: usize) -> Option<Problem> {
    let table = Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 0.7,
    };
    let objects: Vec<Object> = (0..poses.len())
        .map(|i| Object {
            id: format!("o{i}"),
            class: if i < boxes {
                "box".into()
            } else {
                "disk".into()
            },
            shape: if i < boxes {
                Shape::Box {
                    length: 0.16,
                    width: 0.08,
                }
            } else {
                Shape::Disk { radius: 0.06 }
            },
        })
        .collect();
    let scene = Scene {
        table,
        objects,
        obstacles: vec![Obstacle {
            id: "post".into(),
            shape: Shape::Box {
                length: 0.1,
                width: 0.1,
            },
            pose: Pose::new(0.5, 0.35, 0.3),
        }],
    };
    let objective = Objective::new(
        &scene,
        &[
            spec(TermKind::Spread, "*", 1.0),
            spec(TermKind::Distance, "class:box", 2.0),
            spec(TermKind::Align, "class:box", 0.5),
        ],
    )
    .ok()?;
    let models = (0..poses.len()).map(|_| model(0.04, 0.12)).collect();
    let p = Problem::new(scene, Configuration::new(poses), objective, models, 0.01).ok()?;
    p.constraints.is_valid(&p.start.poses).then_some(p)
}

struct Collect(Mutex<Vec<Plan>>);

impl Observer for Collect {
    fn improved(&self, plan: &Plan, _: &Stats) {
        self.0.lock().unwrap().push(plan.clone());
    }
    fn progress(&self, _: &Stats) {}
}

/// A footprint as corner points (boxes) or a centre and radius (disks), in the table frame.
enum Footprint {
    Disk([f64; 2], f64),
    Polygon(Vec<[f64; 2]>),
}

fn footprint(shape: &Shape, pose: &Pose) -> Footprint {
    let (s, c) = pose.theta.sin_cos();
    let world = |x: f64, y: f64| [pose.x + c * x - s * y, pose.y + s * x + c * y];
    match shape {
        Shape::Disk { radius } => Footprint::Disk([pose.x, pose.y], *radius),
        Shape::Box { length, width } => {
            let (hx, hy) = (length / 2.0, width / 2.0);
            Footprint::Polygon(vec![
                world(-hx, -hy),
                world(hx, -hy),
                world(hx, hy),
                world(-hx, hy),
            ])
        }
        Shape::Polygon { points } => {
            Footprint::Polygon(points.iter().map(|q| world(q[0], q[1])).collect())
        }
    }
}

/// The distance from `p` to the convex polygon `poly` (counter-clockwise corners); 0 inside.
fn polygon_distance(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut inside = true;
    let mut best = f64::INFINITY;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let cross = ex * (p[1] - a[1]) - ey * (p[0] - a[0]);
        inside &= cross >= 0.0;
        let t = (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
        best = best.min((a[0] + t * ex - p[0]).hypot(a[1] + t * ey - p[1]));
    }
    if inside { 0.0 } else { best }
}

/// Separating-axis test of two convex polygons (counter-clockwise corners).
fn polygons_overlap(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    let axes = |poly: &[[f64; 2]]| -> Vec<[f64; 2]> {
        (0..poly.len())
            .map(|k| {
                let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
                [q[1] - p[1], p[0] - q[0]]
            })
            .collect()
    };
    let span = |poly: &[[f64; 2]], n: [f64; 2]| {
        poly.iter()
            .map(|p| p[0] * n[0] + p[1] * n[1])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    axes(a).into_iter().chain(axes(b)).all(|n| {
        let ((a0, a1), (b0, b1)) = (span(a, n), span(b, n));
        a1 > b0 && b1 > a0
    })
}

fn overlap(a: &Footprint, b: &Footprint) -> bool {
    match (a, b) {
        (Footprint::Disk(p, r), Footprint::Disk(q, s)) => (p[0] - q[0]).hypot(p[1] - q[1]) < r + s,
        (Footprint::Disk(p, r), Footprint::Polygon(poly))
        | (Footprint::Polygon(poly), Footprint::Disk(p, r)) => polygon_distance(poly, *p) < *r,
        (Footprint::Polygon(a), Footprint::Polygon(b)) => polygons_overlap(a, b),
    }
}

fn on_table(t: &Table, f: &Footprint) -> bool {
    let inside = |p: &[f64; 2], m: f64| {
        p[0] - m >= t.x_min && p[0] + m <= t.x_max && p[1] - m >= t.y_min && p[1] + m <= t.y_max
    };
    match f {
        Footprint::Disk(p, r) => inside(p, *r),
        Footprint::Polygon(poly) => poly.iter().all(|p| inside(p, 0.0)),
    }
}

/// Eq. 4 checked with this file's own geometry, not the planner's constraint code: every
/// footprint on the table, no two overlapping, none on an obstacle.
fn independently_valid(p: &Problem, poses: &[Pose]) -> bool {
    let objects: Vec<Footprint> = p
        .scene
        .objects
        .iter()
        .zip(poses)
        .map(|(o, q)| footprint(&o.shape, q))
        .collect();
    let obstacles: Vec<Footprint> = p
        .scene
        .obstacles
        .iter()
        .map(|o| footprint(&o.shape, &o.pose))
        .collect();
    objects.iter().enumerate().all(|(i, a)| {
        on_table(&p.scene.table, a)
            && objects[i + 1..].iter().all(|b| !overlap(a, b))
            && obstacles.iter().all(|b| !overlap(a, b))
    })
}

fn assert_every_state_valid(p: &Problem, plan: &Plan) {
    let mut poses = p.start.poses.clone();
    for step in &plan.steps {
        let to = p.predict(&poses, step.action);
        assert_eq!(to, step.predicted, "a step's predicted pose is the model's");
        assert!(
            p.push_valid(&poses, step.action, &to),
            "push {step:?} breaks the constraints along its motion"
        );
        poses[step.action.object] = to;
        assert!(
            independently_valid(p, &poses),
            "state after {step:?} is invalid by an independent check"
        );
    }
    assert_eq!(poses, plan.end);
    assert!((p.objective.cost(&poses) - plan.cost).abs() < 1e-9);
}

/// What the validity property reached over its cases.
#[derive(Debug, Default)]
struct Reached {
    cases: u64,
    /// Random starts that overlap: no problem to plan.
    overlapping_starts: u64,
    /// Problems planned.
    planned: u64,
    /// Plans checked (every streamed improvement and the final plan).
    plans: u64,
    /// Pushes checked, each along its motion and in the state it leaves.
    pushes: u64,
}

#[test]
fn every_state_of_every_streamed_plan_is_valid() {
    use proptest::test_runner::{Config, TestRunner};
    let strategy = (
        prop::collection::vec((0.08f64..0.92, 0.08f64..0.62, -3.1f64..3.1), 2..6),
        0usize..3,
        0u64..1000,
        any::<bool>(),
    );
    let mut runner = TestRunner::new(Config {
        cases: 24,
        failure_persistence: None,
        ..Config::default()
    });
    let reached = std::cell::RefCell::new(Reached::default());
    let result = runner.run(&strategy, |(raw, boxes, seed, gd)| {
        reached.borrow_mut().cases += 1;
        let poses: Vec<Pose> = raw
            .into_iter()
            .map(|(x, y, t)| Pose::new(x, y, t))
            .collect();
        let boxes = boxes.min(poses.len());
        let Some(p) = problem(poses, boxes) else {
            reached.borrow_mut().overlapping_starts += 1;
            return Ok(());
        };
        let options = Options {
            gradient_descent: gd,
            improve_interval: Duration::ZERO,
            ..Options::default()
        };
        let seen = Collect(Mutex::new(Vec::new()));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let out = plan(&p, &options, &Termination::MaxNodes(300), &mut rng, &seen);
        let mut r = reached.borrow_mut();
        r.planned += 1;
        for plan in seen
            .0
            .lock()
            .unwrap()
            .iter()
            .chain(std::iter::once(&out.plan))
        {
            assert_every_state_valid(&p, plan);
            prop_assert!(plan.cost <= out.initial_cost);
            r.plans += 1;
            r.pushes += plan.steps.len() as u64;
        }
        prop_assert!(matches!(
            out.status,
            PlannerStatus::ApproximateSolution
                | PlannerStatus::NoImprovement
                | PlannerStatus::Timeout
        ));
        Ok(())
    });
    let r = reached.into_inner();
    println!(
        "{} cases: {} overlapping starts, {} planned, {} plans and {} pushes checked",
        r.cases, r.overlapping_starts, r.planned, r.plans, r.pushes
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    // Not vacuous: some random starts were free, and their plans pushed.
    assert!(r.planned > 0 && r.pushes > 0, "{r:?}");
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let poses = vec![
        Pose::new(0.2, 0.2, 0.4),
        Pose::new(0.3, 0.5, 1.0),
        Pose::new(0.75, 0.3, -0.5),
        Pose::new(0.8, 0.55, 2.0),
    ];
    let p = problem(poses, 2).expect("valid start");
    let run = |seed| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        plan(
            &p,
            &Options::default(),
            &Termination::MaxNodes(2000),
            &mut rng,
            &Silent,
        )
    };
    let (a, b, c) = (run(11), run(11), run(12));
    assert_eq!(a.plan, b.plan);
    assert_eq!(a.nodes, b.nodes);
    assert!(a.plan.cost < a.initial_cost);
    // A different seed explores differently (the plans may still agree in cost).
    assert_ne!(a.plan.actions(), c.plan.actions());
}

#[test]
fn a_scene_where_nothing_is_reachable_still_returns_a_status_before_its_deadline() {
    // One disk boxed in by four walls a millimetre away: no room for the pusher, every push is
    // blocked.
    let table = Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 1.0,
    };
    let wall = |id: &str, x, y, l, w| Obstacle {
        id: id.into(),
        shape: Shape::Box {
            length: l,
            width: w,
        },
        pose: Pose::new(x, y, 0.0),
    };
    let scene = Scene {
        table,
        objects: vec![Object {
            id: "puck".into(),
            class: "puck".into(),
            shape: Shape::Disk { radius: 0.05 },
        }],
        obstacles: vec![
            wall("w", 0.434, 0.5, 0.03, 0.2),
            wall("e", 0.566, 0.5, 0.03, 0.2),
            wall("s", 0.5, 0.434, 0.2, 0.03),
            wall("n", 0.5, 0.566, 0.2, 0.03),
        ],
    };
    let objective = Objective::new(
        &scene,
        &[TermSpec {
            target: Some([0.9, 0.9]),
            ..spec(TermKind::Distance, "*", 1.0)
        }],
    )
    .unwrap();
    let p = Problem::new(
        scene,
        Configuration::new(vec![Pose::new(0.5, 0.5, 0.0)]),
        objective,
        vec![model(0.04, 0.1)],
        0.01,
    )
    .unwrap();
    assert!(p.constraints.is_valid(&p.start.poses));
    let budget = Duration::from_millis(200);
    let started = Instant::now();
    let out = plan_parallel(
        &p,
        &Options::default(),
        &Termination::Deadline(started + budget),
        1,
        &Silent,
    );
    // A guard against a hang, not a timing measurement: 5× the budget.
    assert!(
        started.elapsed() < 5 * budget,
        "returned after {:?}",
        started.elapsed()
    );
    assert_eq!(out.status, PlannerStatus::NoImprovement);
    assert_eq!(out.reason, StopReason::Budget);
    assert!(out.plan.is_empty());
}

#[test]
fn an_invalid_start_is_a_status_not_an_error() {
    let p = problem(vec![Pose::new(0.2, 0.2, 0.0), Pose::new(0.8, 0.5, 0.0)], 1).unwrap();
    let mut bad = p.start.clone();
    bad.poses[1] = Pose::new(0.25, 0.2, 0.0);
    let p = Problem::new(
        p.scene.clone(),
        bad,
        Objective::new(&p.scene, &[spec(TermKind::Spread, "*", 1.0)]).unwrap(),
        p.models.clone(),
        0.01,
    )
    .unwrap();
    let out = plan_parallel(
        &p,
        &Options::default(),
        &Termination::MaxNodes(10),
        0,
        &Silent,
    );
    assert_eq!(out.status, PlannerStatus::InvalidStart);
    assert_eq!(
        out.violations,
        vec![Violation::Overlap {
            object: 0,
            other: Other::Object(1)
        }]
    );
}

#[test]
fn the_independent_geometry_sees_overlaps_and_edges() {
    let b = Shape::Box {
        length: 0.16,
        width: 0.08,
    };
    let d = Shape::Disk { radius: 0.06 };
    // Two boxes crossing at right angles overlap; side by side 1 cm apart they do not.
    let a = footprint(&b, &Pose::new(0.5, 0.3, 0.0));
    assert!(overlap(
        &a,
        &footprint(&b, &Pose::new(0.5, 0.3, std::f64::consts::FRAC_PI_2))
    ));
    assert!(!overlap(&a, &footprint(&b, &Pose::new(0.5, 0.39, 0.0))));
    // A disk 5 cm above the box's top face overlaps it; 7 cm above, it does not.
    assert!(overlap(&a, &footprint(&d, &Pose::new(0.5, 0.39, 0.0))));
    assert!(!overlap(&a, &footprint(&d, &Pose::new(0.5, 0.41, 0.0))));
    // Near the edge, a box lengthwise to it stays on the table; across it, it does not.
    let t = Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 0.7,
    };
    assert!(on_table(
        &t,
        &footprint(&b, &Pose::new(0.07, 0.3, std::f64::consts::FRAC_PI_2))
    ));
    assert!(!on_table(&t, &footprint(&b, &Pose::new(0.07, 0.3, 0.0))));
}
