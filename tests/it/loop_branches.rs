//! The closed loop's branches, each forced and pinned end to end on real servers: a push far
//! from its prediction (drift), a repair that misses the kept target (which stays), a run cut
//! short by its push budget, a plan that runs out with no stall window (stalled), pushes that
//! fall short corrected toward their waypoints, an invalid start mended by a recovery push
//! (and one within the camera's noise planned from at once), and an object pushed off the
//! table. Every run must end with a complete record, whatever the
//! branch.

use taskspace_client::learn::{self, LearnSettings, stopping::StoppingRule};
use taskspace_client::plan::{connect, connect_bridge};
use taskspace_client::run::{RunRecord, RunSettings, Services, run_loop};
use taskspace_client::scenario::{ModelsFile, Scenario};
use taskspace_proto::v1;
use taskspace_tests::{Server, scenario, start_planner, start_sim};

/// Real servers, the services connected to them, and models learned on the bridge.
struct Bench {
    _planner: Server,
    _sim: Server,
    services: Services,
    models: ModelsFile,
}

/// The camera noise of every run here.
fn noise() -> v1::SimSettings {
    v1::SimSettings {
        position_noise: 0.001,
        angle_noise: 0.005,
        seed: 11,
        ..Default::default()
    }
}

async fn bench(s: &Scenario) -> Bench {
    let planner = start_planner(Default::default()).await;
    let sim = start_sim().await;
    let mut services = Services {
        planner: connect(&planner.url).await.unwrap(),
        bridge: connect_bridge(&sim.url, &Default::default()).await.unwrap(),
    };
    let log = std::env::temp_dir().join(format!(
        "taskspace-branches-{}-{}.jsonl",
        std::process::id(),
        rand_suffix()
    ));
    let settings = LearnSettings {
        rule: StoppingRule {
            min_samples: 3,
            max_samples: 5,
            ..Default::default()
        },
        sim: noise(),
        ..Default::default()
    };
    let learned = learn::learn(&mut services.bridge, s, &settings, &log, None)
        .await
        .unwrap();
    let _ = std::fs::remove_file(&log);
    Bench {
        _planner: planner,
        _sim: sim,
        services,
        models: learned.models,
    }
}

/// A distinct file name per test in one process.
fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// Node-capped settings (the same run on any machine), no straighten or escalation: each test
/// turns on only the branch it forces.
fn settings() -> RunSettings {
    RunSettings {
        straighten: false,
        escalate: false,
        ..taskspace_tests::node_capped_run(noise())
    }
}

async fn run(b: &mut Bench, s: &Scenario, settings: &RunSettings) -> RunRecord {
    run_loop(&mut b.services, s, &b.models, settings, (0, 0.0), None)
        .await
        .expect("the loop ends with a record")
}

/// The record is whole: every push and plan in it, and a report can be written from it.
fn assert_complete(s: &Scenario, record: &RunRecord) {
    let m = &record.summary;
    assert_eq!(m.pushes, record.steps.len());
    assert_eq!(m.replans + 1, record.plans.len());
    let dir = std::env::temp_dir().join(format!(
        "taskspace-branches-report-{}-{}",
        std::process::id(),
        rand_suffix()
    ));
    taskspace_client::report::write(&dir, s, record).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(
        written["steps"].as_array().unwrap().len(),
        record.steps.len()
    );
    assert_eq!(written["stop"], m.stop.as_str());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_push_far_from_its_prediction_is_a_drift_replan() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // A 0.1 mm drift bound: every push lands "far" from its one-push prediction.
    let settings = RunSettings {
        drift_position: 1e-4,
        max_plans: 4,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    let whys: Vec<&str> = record.plans.iter().map(|p| p.why.as_str()).collect();
    assert_eq!(whys, ["first", "drift", "drift", "drift"], "{whys:?}");
    assert_eq!(record.summary.stop, "plan limit");
    // Each drift replan came right after one push of the plan before it.
    for (k, p) in record.plans.iter().enumerate().skip(1) {
        assert_eq!(p.after_pushes, k, "plan {k}");
        assert!(record.steps[k - 1].replan, "step {} is marked", k - 1);
        assert_eq!(
            record.steps[k - 1].from_plan,
            k - 1,
            "and came from the plan before"
        );
        assert!(record.steps[k - 1].drift > 1e-4);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_repair_that_misses_the_kept_target_does_not_move_it() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // A repair after every push, and a tolerance of 1e-3 on the target's cost, which some
    // repairs from drifted states miss — on some seeds: the runs go on until one has missed.
    let mut missed_somewhere = false;
    for seed in 0..8 {
        let mut settings = RunSettings {
            drift_position: 1e-4,
            tolerance: 0.0,
            max_plans: 6,
            ..settings()
        };
        settings.query.seed = seed;
        let record = run(&mut b, &s, &settings).await;
        assert_complete(&s, &record);
        let first = record.plans[0].predicted_cost;
        missed_somewhere |= record
            .plans
            .iter()
            .skip(1)
            .any(|p| p.pushes > 0 && p.predicted_cost > first + 1e-3);
        let cheapest = record
            .plans
            .iter()
            .filter(|p| p.pushes > 0)
            .map(|p| p.predicted_cost)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(
            record.summary.target_cost, cheapest,
            "seed {seed}: the target is the cheapest plan's, never a missed repair's: {:?}",
            record.plans
        );
        if missed_somewhere {
            return;
        }
    }
    panic!("no repair missed the target on seeds 0-7: the test checked nothing");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_push_budget_cuts_a_run_short_and_the_record_is_whole() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    let settings = RunSettings {
        push_budget: 3,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    assert_eq!(record.summary.stop, "push budget");
    assert_eq!(record.steps.len(), 3);
    assert!(
        record.plans[0].pushes > 3,
        "the plan was longer than the budget"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_no_stall_window_the_loop_stops_stalled_when_its_plan_runs_out() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // No replans (no drift or off-path bound that a push can reach), and no pushes of polish.
    let settings = RunSettings {
        stall_pushes: 0,
        drift_position: 1.0,
        drift_angle: 10.0,
        max_off_path: 100.0,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    assert!(
        record.summary.stop.starts_with("stalled"),
        "{}",
        record.summary.stop
    );
    assert_eq!(record.plans.len(), 1, "no replan");
    assert_eq!(
        record.steps.len() - record.summary.corrections,
        record.plans[0].pushes,
        "the loop stopped when the first plan ran out, not before or after"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_push_that_falls_short_of_its_waypoint_is_followed_by_corrections() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // The models were learned with 5 cm pushes; the run's bridge pushes 3.5 cm: every push
    // lands 30 % short of its waypoint, and feedback alone would fall further behind each step.
    let short = |corrections| RunSettings {
        sim: v1::SimSettings {
            push_distance: Some(0.035),
            ..noise()
        },
        on_path: 0.2,
        corrections,
        drift_position: 1.0,
        drift_angle: 10.0,
        max_plans: 3,
        push_budget: 60,
        ..settings()
    };
    let record = run(&mut b, &s, &short(2)).await;
    assert_complete(&s, &record);
    let steps = &record.steps;
    let m = &record.summary;
    assert_eq!(m.corrections, steps.iter().filter(|s| s.correction).count());
    assert!(m.corrections > 0, "short pushes are corrected");
    for (k, w) in steps.windows(3).enumerate() {
        assert!(
            !(w[0].correction && w[1].correction && w[2].correction),
            "at most two corrections per waypoint (steps {k}..{})",
            k + 2
        );
    }
    for (k, w) in steps.windows(2).enumerate() {
        if w[1].correction {
            assert_eq!(w[1].object, w[0].object, "step {}: the same object", k + 1);
        }
    }
    let record = run(&mut b, &s, &short(0)).await;
    assert_complete(&s, &record);
    assert_eq!(record.summary.corrections, 0, "none when they are off");
    assert!(record.steps.iter().all(|s| !s.correction));
}

/// `s` with its plate-1 (a disk) hanging `by` (m) over the table's right edge, and its radius.
fn plate_1_over_the_right_edge(s: &Scenario, by: f64) -> (Scenario, f64) {
    let mut start = s.clone();
    let x_max = start.table.x_max;
    let plate = start
        .objects
        .iter_mut()
        .find(|o| o.id == "plate-1")
        .unwrap();
    let radius = match plate.shape {
        taskspace_client::scenario::Shape::Disk { radius } => radius,
        _ => panic!("plate-1 is a disk"),
    };
    plate.pose.x = x_max - radius + by;
    (start, radius)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_invalid_start_is_mended_by_a_recovery_push_first() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // plate-1 hangs 5 mm over the table's right edge, near which it starts: the planner
    // refuses the start.
    let (start, radius) = plate_1_over_the_right_edge(&s, 0.005);
    let table = start.table;
    let record = run(&mut b, &start, &settings()).await;
    assert_complete(&start, &record);
    let first = &record.plans[0];
    assert_eq!(first.why, "invalid state");
    assert_eq!(first.status, "INVALID_START");
    assert!(
        first.culprits.iter().any(|c| c.contains("plate-1")),
        "the culprit is named: {:?}",
        first.culprits
    );
    assert_eq!(
        record.steps[0].object, "plate-1",
        "the recovery push comes first"
    );
    let after = record.steps[0].observed["plate-1"].x;
    assert!(
        after + radius <= table.x_max,
        "the recovery push brought plate-1 back on the table: x {after}"
    );
    assert!(
        record.plans.len() >= 2,
        "then it plans from the mended state"
    );
    assert!(record.summary.final_valid);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_object_pushed_off_the_table_ends_the_run_with_its_record() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // The models were learned with 5 cm pushes; the run's bridge pushes 1 m: the first whole
    // push drives its object off the table.
    let settings = RunSettings {
        sim: v1::SimSettings {
            push_distance: Some(1.0),
            ..noise()
        },
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    let m = &record.summary;
    assert!(
        m.stop.starts_with("object lost: ") && m.stop.ends_with("left the table"),
        "{}",
        m.stop
    );
    let lost = &record.steps.last().unwrap().object;
    assert!(m.stop.contains(lost.as_str()), "{} names {lost}", m.stop);
    assert!(
        !m.final_valid,
        "the final state is judged, and is not valid"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_overhang_within_the_camera_noise_is_not_an_invalid_start() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // plate-1 hangs 1 mm over the right edge: the camera (1 mm noise) sees it over the edge,
    // but no deeper than the observation tolerance (3 mm), so the loop plans from the
    // estimate at once instead of asking for a plan the planner refuses.
    let (start, radius) = plate_1_over_the_right_edge(&s, 0.001);
    let table = start.table;
    let record = run(&mut b, &start, &settings()).await;
    assert_complete(&start, &record);
    let seen = record.initial_observed_poses["plate-1"].x;
    assert!(
        seen + radius > table.x_max,
        "the camera saw plate-1 over the edge: x {seen}"
    );
    let first = &record.plans[0];
    assert_eq!(first.why, "first", "{:?}", record.plans);
    assert!(first.pushes > 0);
}

/// An eraser in a U of fixed walls whose mouth faces away from its target: the way out
/// climbs — two pushes away from the target, +0.4 in cost over the start's 1.92 — before it
/// descends.
fn eraser_in_a_u() -> Scenario {
    let mut s = scenario("obst");
    let wall = |id: &str, x: f64, y: f64, theta: f64| {
        let mut w = s.objects[0].clone();
        w.id = id.into();
        w.shape = taskspace_client::scenario::Shape::Box {
            length: 0.24,
            width: 0.02,
        };
        w.pose = taskspace_client::scenario::Pose { x, y, theta };
        w
    };
    let walls = [
        wall("back", 0.49, 0.3, std::f64::consts::FRAC_PI_2),
        wall("low", 0.50, 0.22, 0.0),
        wall("high", 0.50, 0.38, 0.0),
    ];
    let mut eraser = s.objects[1].clone();
    eraser.pose = taskspace_client::scenario::Pose {
        x: 0.6,
        y: 0.3,
        theta: 0.0,
    };
    s.objects = walls.into_iter().chain([eraser]).collect();
    s.name = "eraser-in-a-u".into();
    s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_transit_above_the_start_is_not_begun_when_the_budget_cannot_finish_it() {
    let s = eraser_in_a_u();
    let mut b = bench(&s).await;
    // 8 pushes, 2 of them the retreat's reserve: the way out and round is longer.
    let settings = RunSettings {
        push_budget: 8,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    // The way out (the cheapest plan) was refused; what was begun never climbs above the start.
    let first = &record.plans[0];
    let refused = first.refused.as_deref().unwrap_or("");
    assert!(
        refused.contains("needs"),
        "refused: {refused:?} ({first:?})"
    );
    let m = &record.summary;
    assert!(first.peak_cost <= m.initial_cost, "{first:?}");
    assert!(m.final_cost <= m.initial_cost + 0.01, "{m:?}");
    // With the budget to finish it, the same transit is begun.
    let settings = RunSettings {
        push_budget: 150,
        max_plans: 1,
        ..settings
    };
    let record = run(&mut b, &s, &settings).await;
    assert!(record.plans[0].refused.is_none() && !record.steps.is_empty());
    assert!(record.plans[0].peak_cost > record.summary.initial_cost);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stop_mid_transit_above_the_start_is_followed_by_a_retreat() {
    let s = eraser_in_a_u();
    let mut b = bench(&s).await;
    // Every push is a drift, and the plan limit is 1: the loop must stop after its first push,
    // on the way out of the U, above the start's cost.
    let settings = RunSettings {
        drift_position: 1e-4,
        max_plans: 1,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    let m = &record.summary;
    assert_eq!(m.stop_rule, "plan-limit");
    let first = &record.steps[0];
    assert!(
        first.observed_cost > m.initial_cost,
        "the first push climbs: {} over {}",
        first.observed_cost,
        m.initial_cost
    );
    assert!(m.retreat_pushes >= 1, "{m:?}");
    assert!(
        m.final_cost <= m.initial_cost + 0.01,
        "ends no worse than its start: {} over {}",
        m.final_cost,
        m.initial_cost
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_good_enough_state_ends_the_run_at_the_next_replan() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // A drift replan after every push, and "good enough" at a third of the gap.
    let with = |good_enough| RunSettings {
        drift_position: 1e-4,
        good_enough,
        ..settings()
    };
    let record = run(&mut b, &s, &with(1.0 / 3.0)).await;
    assert_complete(&s, &record);
    let m = &record.summary;
    assert_eq!(m.stop_rule, "good-enough", "{m:?}");
    let closed = (m.initial_cost - m.final_cost) / (m.initial_cost - m.target_cost);
    assert!(closed >= 0.3, "closed {closed:.3} of the gap");
    // The push before the stop had not yet closed a third: the loop stopped at the first chance.
    let before = record
        .steps
        .iter()
        .rev()
        .nth(1)
        .map_or(m.initial_cost, |s| s.observed_cost);
    let closed_before = (m.initial_cost - before) / (m.initial_cost - m.target_cost);
    assert!(
        closed_before < 0.34,
        "closed {closed_before:.3} a push earlier"
    );
    // With the rule off (only convergence), the same run goes on past it.
    let whole = run(&mut b, &s, &with(1.0)).await;
    assert_ne!(whole.summary.stop_rule, "good-enough");
    assert!(whole.steps.len() > record.steps.len());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn on_a_plateau_an_unreliable_plan_is_not_tried() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // A plateau of no pushes, and no plan reliable enough: the first replan ends the run.
    let settings = RunSettings {
        drift_position: 1e-4,
        good_enough: 1.0,
        plateau_pushes: 0,
        plateau_reliability: 1.01,
        ..settings()
    };
    let record = run(&mut b, &s, &settings).await;
    assert_complete(&s, &record);
    assert_eq!(record.summary.stop_rule, "plateau");
    assert_eq!(record.steps.len(), 1, "one push, then the plateau");
    // A window longer than the run: the rule never fires.
    let settings = RunSettings {
        plateau_pushes: 1000,
        max_plans: 4,
        ..settings
    };
    let record = run(&mut b, &s, &settings).await;
    assert_eq!(record.summary.stop_rule, "plan-limit");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreliable_repair_is_asked_again_with_more_room() {
    let s = scenario("tset3");
    let mut b = bench(&s).await;
    // Every repair counts as unreliable: each drift repair is followed by a roomier one.
    let with = |roomier| RunSettings {
        drift_position: 1e-4,
        max_plans: 3,
        low_reliability: 1.01,
        roomier,
        ..settings()
    };
    let record = run(&mut b, &s, &with(2.0)).await;
    assert_complete(&s, &record);
    let whys: Vec<&str> = record.plans.iter().map(|p| p.why.as_str()).collect();
    assert_eq!(whys, ["first", "drift", "roomier"], "{whys:?}");
    assert_eq!(record.plans[2].after_pushes, record.plans[1].after_pushes);
    // With the re-ask off, repairs are taken as they come.
    let record = run(&mut b, &s, &with(1.0)).await;
    assert!(record.plans.iter().all(|p| p.why != "roomier"));
}
