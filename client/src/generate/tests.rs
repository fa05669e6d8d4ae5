use super::*;

fn start_of(s: &Scenario) -> (taskspace_core::Problem, f64) {
    let request = crate::bench::request_of(s).unwrap();
    let job = taskspace_proto::PlanJob::try_from(&request).unwrap();
    let area = s
        .objects
        .iter()
        .filter(|o| o.movable)
        .map(footprint_area)
        .sum::<f64>();
    let t = &s.table;
    (
        job.problem,
        area / ((t.x_max - t.x_min) * (t.y_max - t.y_min)),
    )
}

fn of(kind: Kind, seed: u64) -> Layout {
    Layout {
        kind,
        objects: None,
        coverage: None,
        seed,
    }
}

/// An axis-aligned wall's rectangle `[x0, x1, y0, y1]`.
fn rect(o: &ObjectSpec) -> [f64; 4] {
    let Shape::Box { length, width } = o.shape else {
        panic!("{} is not a box", o.id)
    };
    let (hx, hy) = if o.pose.theta.abs() > 0.1 {
        (0.5 * width, 0.5 * length)
    } else {
        (0.5 * length, 0.5 * width)
    };
    [o.pose.x - hx, o.pose.x + hx, o.pose.y - hy, o.pose.y + hy]
}

fn wall<'a>(s: &'a Scenario, id: &str) -> &'a ObjectSpec {
    s.objects.iter().find(|o| o.id == id).unwrap()
}

fn the_box(s: &Scenario) -> &ObjectSpec {
    s.objects.iter().find(|o| o.movable).unwrap()
}

fn target(s: &Scenario) -> PointSpec {
    s.objective
        .terms
        .iter()
        .find_map(|t| t.target)
        .expect("a target")
}

/// True when a horizontal ray from `(x, y)` toward `dir` (±1) meets a fixed object.
fn blocked(s: &Scenario, x: f64, y: f64, dir: f64) -> bool {
    s.objects.iter().filter(|o| !o.movable).any(|o| {
        let r = rect(o);
        r[2] <= y && y <= r[3] && (if dir > 0.0 { r[1] > x } else { r[0] < x })
    })
}

#[test]
fn every_kind_gives_valid_seeded_starts_that_the_reference_improves_on() {
    for kind in Kind::ALL {
        for seed in [1, 2, 3] {
            let (s, r) =
                generate(&of(kind, seed)).unwrap_or_else(|e| panic!("{kind:?} {seed}: {e}"));
            let (problem, covered) = start_of(&s);
            assert!(
                problem.constraints.is_valid(&problem.start.poses),
                "{}: a valid start",
                s.name
            );
            assert!(
                covered > 0.0 && covered <= 0.5,
                "{}: covers {covered}",
                s.name
            );
            assert!(
                r.c_opt < r.c_init,
                "{}: {} !< {}",
                s.name,
                r.c_opt,
                r.c_init
            );
            for o in s.objects.iter().filter(|o| o.movable) {
                assert_eq!(s.reference_models[&o.class].len(), 6, "{}", o.class);
            }
            let again = layout_of(&of(kind, seed)).unwrap();
            assert_eq!(
                serde_json::to_string(&again).unwrap(),
                serde_json::to_string(&s).unwrap(),
                "{}: the same seed, the same layout",
                s.name
            );
            if kind != Kind::Setting {
                assert_eq!(s.name, format!("gen-{}-{seed}", kind.name()));
            }
        }
        let (a, b) = (
            layout_of(&of(kind, 1)).unwrap(),
            layout_of(&of(kind, 2)).unwrap(),
        );
        assert_ne!(the_box(&a).pose, the_box(&b).pose, "{kind:?}: seeds differ");
    }
}

#[test]
fn layouts_are_valid_seeded_and_as_crowded_as_asked() {
    let layout = Layout {
        kind: Kind::Setting,
        objects: Some(6),
        coverage: Some(0.35),
        seed: 4,
    };
    let (s, r) = generate(&layout).unwrap();
    assert_eq!(s.name, "gen-6-35-4");
    assert_eq!(s.objects.len(), 6);
    assert_eq!(s.objects.iter().filter(|o| o.class == "platter").count(), 2);
    let (problem, covered) = start_of(&s);
    assert!(
        problem.constraints.is_valid(&problem.start.poses),
        "a valid start"
    );
    assert!((covered - 0.35).abs() < 0.01, "covers {covered:.3}");
    assert!(r.c_opt < r.c_init, "the reference improves on the start");
    let again = layout_of(&layout).unwrap();
    assert_eq!(
        serde_json::to_string(&again).unwrap(),
        serde_json::to_string(&s).unwrap(),
        "the same seed, the same layout"
    );
    let other = layout_of(&Layout { seed: 5, ..layout }).unwrap();
    assert_ne!(other.objects[0].pose, s.objects[0].pose);
}

#[test]
fn dense_layouts_are_as_crowded_as_asked() {
    for seed in 0..4 {
        let layout = Layout {
            coverage: Some(0.45),
            ..of(Kind::Dense, seed)
        };
        let s = layout_of(&layout).unwrap();
        let (problem, covered) = start_of(&s);
        assert!(problem.constraints.is_valid(&problem.start.poses));
        assert!(covered <= 0.45 && covered > 0.38, "covers {covered:.3}");
        let class = &the_box(&s).class;
        assert!(s.objects.iter().all(|o| &o.class == class), "one class");
    }
}

#[test]
fn the_slot_is_a_little_wider_than_the_box_and_parts_it_from_the_target() {
    for seed in 0..6 {
        let s = layout_of(&of(Kind::Slot, seed)).unwrap();
        let (low, high) = (rect(wall(&s, "wall-low")), rect(wall(&s, "wall-high")));
        let Shape::Box { width, .. } = the_box(&s).shape else {
            panic!()
        };
        let slot = high[2] - low[3];
        assert!(
            slot > width + SLOT_EXTRA_MIN - 0.002 && slot < width + 0.042,
            "{}: slot {slot} for a box {width} wide",
            s.name
        );
        assert!(
            low[2] <= 1e-9 && (high[3] - s.table.y_max).abs() < 1e-9,
            "across the table"
        );
        let (b, t) = (the_box(&s).pose, target(&s));
        assert!(
            (b.x - low[0]) * (t.x - low[0]) < 0.0,
            "{}: the box and the target on either side",
            s.name
        );
    }
}

const SLOT_EXTRA_MIN: f64 = walls::SLOT_EXTRA[0];

#[test]
fn the_trap_s_mouth_faces_away_from_the_target() {
    for seed in 0..6 {
        let s = layout_of(&of(Kind::Trap, seed)).unwrap();
        let (b, t) = (the_box(&s).pose, target(&s));
        let toward = (t.x - b.x).signum();
        let back = rect(wall(&s, "u-back"));
        assert!(
            (back[0] - b.x).signum() == toward,
            "{}: the back faces the target",
            s.name
        );
        assert!(
            blocked(&s, b.x, b.y, toward),
            "{}: walled toward the target",
            s.name
        );
        assert!(
            !blocked(&s, b.x, b.y, -toward),
            "{}: open away from it",
            s.name
        );
        let (low, high) = (rect(wall(&s, "u-low")), rect(wall(&s, "u-high")));
        assert!(
            low[3] < b.y && b.y < high[2],
            "{}: between the sides",
            s.name
        );
    }
}

#[test]
fn the_maze_s_outer_mouth_faces_the_target() {
    for seed in 0..6 {
        let s = layout_of(&of(Kind::Maze, seed)).unwrap();
        let (b, t) = (the_box(&s).pose, target(&s));
        let toward = (t.x - b.x).signum();
        let inner = rect(wall(&s, "u-back"));
        let outer = rect(wall(&s, "outer-back"));
        assert!((inner[0] - b.x).signum() == toward, "{}", s.name);
        assert!(
            (outer[0] - b.x).signum() == -toward,
            "{}: outer back away",
            s.name
        );
        // Out of the inner U's back, toward the target, nothing more is in the way.
        let x = if toward > 0.0 { inner[1] } else { inner[0] };
        assert!(!blocked(&s, x + toward * 1e-3, b.y, toward), "{}", s.name);
        let (low, high) = (rect(wall(&s, "outer-low")), rect(wall(&s, "outer-high")));
        let (ilow, ihigh) = (rect(wall(&s, "u-low")), rect(wall(&s, "u-high")));
        assert!(
            ilow[2] - low[3] > 0.2 && high[2] - ihigh[3] > 0.2,
            "corridors"
        );
    }
}

#[test]
fn the_cluster_starts_in_one_part_of_the_table() {
    for seed in 0..4 {
        let s = layout_of(&of(Kind::Cluster, seed)).unwrap();
        let (w, h) = (s.table.x_max, s.table.y_max);
        let inside = |f: &dyn Fn(&ObjectSpec) -> bool| s.objects.iter().all(f);
        let halves = [
            inside(&|o| o.pose.x < 0.5 * w),
            inside(&|o| o.pose.x > 0.5 * w),
            inside(&|o| o.pose.y < 0.5 * h),
            inside(&|o| o.pose.y > 0.5 * h),
        ];
        assert!(
            halves.iter().any(|&x| x),
            "{}: in one half at least",
            s.name
        );
    }
}

#[test]
fn impossible_layouts_are_refused_by_flag() {
    let err = |l: Layout| generate(&l).unwrap_err().to_string();
    let few = Layout {
        objects: Some(2),
        coverage: Some(0.2),
        ..of(Kind::Setting, 0)
    };
    assert!(err(few).contains("--objects"));
    let full = Layout {
        objects: Some(6),
        coverage: Some(0.9),
        ..of(Kind::Setting, 0)
    };
    assert!(err(full).contains("--coverage"));
    let two = Layout {
        objects: Some(2),
        ..of(Kind::Slot, 0)
    };
    assert!(err(two).contains("--objects"));
    let denser = Layout {
        coverage: Some(0.5),
        ..of(Kind::Dense, 0)
    };
    assert!(err(denser).contains("--coverage"));
}
