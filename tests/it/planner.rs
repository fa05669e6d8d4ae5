//! The planner service over real gRPC: streaming, evaluation, validation, cancellation.

use std::time::{Duration, Instant};
use taskspace_client::plan::connect;
use taskspace_proto::v1;
use taskspace_tests::{plan_request, start_planner};
use tonic::Code;

async fn collect(
    mut stream: tonic::Streaming<v1::PlanUpdate>,
) -> (Vec<v1::PlanImproved>, v1::PlanFinished) {
    let mut improved = Vec::new();
    while let Some(u) = stream.message().await.expect("stream") {
        match u.update.expect("update set") {
            v1::plan_update::Update::Improved(i) => improved.push(i),
            v1::plan_update::Update::Progress(_) => {}
            v1::plan_update::Update::Finished(f) => return (improved, f),
        }
    }
    panic!("stream ended without a final message");
}

/// Every object's pose in the request's scene, by id.
fn poses_in(request: &v1::PlanRequest) -> Vec<v1::ObjectPose> {
    request
        .scene
        .as_ref()
        .unwrap()
        .objects
        .iter()
        .map(|o| v1::ObjectPose {
            id: o.id.clone(),
            pose: o.pose,
        })
        .collect()
}

fn scene_at(request: &v1::PlanRequest, poses: &[v1::ObjectPose]) -> v1::Scene {
    let mut scene = request.scene.clone().unwrap();
    for o in &mut scene.objects {
        if let Some(p) = poses.iter().find(|p| p.id == o.id) {
            o.pose = p.pose;
        }
    }
    scene
}

#[tokio::test]
async fn streams_improving_plans_for_tset3_whose_states_are_all_valid() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let request = plan_request(
        "tset3",
        v1::PlannerOptions {
            // A node cap, not a time budget: the same plan on a loaded machine.
            budget_ms: 60_000,
            max_nodes: 3000,
            seed: 3,
            ..Default::default()
        },
    );
    let (improved, finished) =
        collect(client.plan(request.clone()).await.unwrap().into_inner()).await;
    assert_eq!(finished.reason, v1::StopReason::MaxNodes as i32);
    assert!(!improved.is_empty(), "at least one improvement streamed");
    let costs: Vec<f64> = improved
        .iter()
        .map(|i| i.plan.as_ref().unwrap().cost)
        .collect();
    assert!(
        costs.windows(2).all(|w| w[1] < w[0]),
        "each streamed plan is cheaper: {costs:?}"
    );
    assert_eq!(
        finished.status,
        v1::PlannerStatus::ApproximateSolution as i32
    );
    let plan = finished.plan.clone().unwrap();
    assert!(
        plan.cost < finished.initial_cost - 0.5,
        "tset3 improves well: {} -> {}",
        finished.initial_cost,
        plan.cost
    );
    // Every intermediate state of the final plan is valid, judged by Evaluate.
    let mut poses: Vec<v1::ObjectPose> = Vec::new();
    for step in &plan.steps {
        poses.retain(|p| p.id != step.object_id);
        poses.push(v1::ObjectPose {
            id: step.object_id.clone(),
            pose: step.predicted,
        });
        let eval = client
            .evaluate(v1::EvaluateRequest {
                scene: Some(scene_at(&request, &poses)),
                objective: request.objective.clone(),
            })
            .await
            .unwrap()
            .into_inner();
        assert!(
            eval.valid,
            "state after {step:?} breaks {:?}",
            eval.violations
        );
    }
    let end = client
        .evaluate(v1::EvaluateRequest {
            scene: Some(scene_at(&request, &plan.final_poses)),
            objective: request.objective.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert!((end.cost - plan.cost).abs() < 1e-9);
    assert_eq!(end.terms.len(), 3);
}

#[tokio::test]
async fn a_dropped_stream_stops_its_planner() {
    let limits = taskspace_server::Limits {
        max_jobs: 1,
        ..Default::default()
    };
    let service = taskspace_server::PlannerService::new(limits);
    let server = taskspace_tests::start_planner_with(service.clone(), Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let long = plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 60_000,
            ..Default::default()
        },
    );
    let mut stream = client.plan(long.clone()).await.unwrap().into_inner();
    let _first = stream.message().await.unwrap();
    // The one slot is taken.
    let busy = client
        .plan(long.clone())
        .await
        .expect_err("second job refused while the first runs");
    assert_eq!(busy.code(), Code::ResourceExhausted);
    drop(stream);
    // The planner notices and frees its slot long before its 60 s budget.
    let start = Instant::now();
    let freed = service.wait_until(|s| s.free_slots() == 1);
    taskspace_tests::within(30, "the dropped stream's slot comes back", freed).await;
    let quick = plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 50,
            ..Default::default()
        },
    );
    client
        .plan(quick)
        .await
        .expect("the freed slot takes a new plan");
    println!("slot freed {:?} after the drop", start.elapsed());
}

#[tokio::test]
async fn the_grpc_deadline_caps_the_budget() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let mut request = tonic::Request::new(plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 60_000,
            ..Default::default()
        },
    ));
    // Without the cap the client's own deadline would end the stream with DEADLINE_EXCEEDED
    // (and `collect` would panic); with it, the plan ends on its budget and arrives. No clock
    // is read here: the server leaves 10 % of the deadline (200 ms) for the final message.
    request.set_timeout(Duration::from_secs(2));
    let (_, finished) = collect(client.plan(request).await.unwrap().into_inner()).await;
    assert_eq!(finished.reason, v1::StopReason::Budget as i32);
    assert_eq!(
        finished.status,
        v1::PlannerStatus::ApproximateSolution as i32
    );
}

#[tokio::test]
async fn bad_requests_get_invalid_argument_naming_the_field() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    // A node cap, not a time budget: the last request below plans the same on a loaded machine.
    let good = plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 20_000,
            max_nodes: 300,
            ..Default::default()
        },
    );
    type Break = fn(&mut v1::PlanRequest);
    let cases: Vec<(&str, Break)> = vec![
        ("scene.objects[0].pose.x", |r| {
            r.scene.as_mut().unwrap().objects[0]
                .pose
                .as_mut()
                .unwrap()
                .x = f64::NAN
        }),
        ("scene.objects[2].shape.box.length", |r| {
            r.scene.as_mut().unwrap().objects[2].shape = Some(v1::Shape {
                kind: Some(v1::shape::Kind::Box(v1::Box {
                    length: -1.0,
                    width: 0.2,
                })),
            })
        }),
        ("scene.objects[1].id", |r| {
            r.scene.as_mut().unwrap().objects[1].id = "plate-1".into()
        }),
        ("scene.table.x_max", |r| {
            r.scene.as_mut().unwrap().table.as_mut().unwrap().x_max = -1.0
        }),
        ("objective.terms[0].select", |r| {
            r.objective.as_mut().unwrap().terms[0].select = vec!["class:bowl".into()]
        }),
        ("objective.terms[1].select[0]", |r| {
            r.objective.as_mut().unwrap().terms[1].select = vec!["bowl".into()]
        }),
        ("objective.terms[2].kind", |r| {
            r.objective.as_mut().unwrap().terms[2].kind = 0
        }),
        ("models", |r| {
            r.models
                .retain(|m| m.key != Some(v1::action_model::Key::ClassName("plate".into())))
        }),
        ("models[0].primitives[0].primitive", |r| {
            r.models[0].primitives[0].primitive = 99
        }),
        ("options.epsilon", |r| {
            r.options.as_mut().unwrap().epsilon = Some(1.5)
        }),
        ("scene", |r| r.scene = None),
        ("target_poses[0].id", |r| {
            r.target_poses = vec![v1::ObjectPose {
                id: "bowl".into(),
                pose: Some(v1::Pose2::default()),
            }]
        }),
        ("target_poses", |r| {
            // A pose for one object of three.
            let id = r.scene.as_ref().unwrap().objects[0].id.clone();
            r.target_poses = vec![v1::ObjectPose {
                id,
                pose: Some(v1::Pose2::default()),
            }]
        }),
        ("target_poses[0].pose.theta", |r| {
            let id = r.scene.as_ref().unwrap().objects[0].id.clone();
            r.target_poses = vec![v1::ObjectPose {
                id,
                pose: Some(v1::Pose2 {
                    theta: f64::INFINITY,
                    ..Default::default()
                }),
            }]
        }),
        ("warm_start[0].primitive", |r| {
            r.target_poses = poses_in(r);
            r.warm_start = vec![v1::Step {
                object_id: r.scene.as_ref().unwrap().objects[0].id.clone(),
                primitive: 0,
                ..Default::default()
            }]
        }),
        ("options.reliability_tolerance", |r| {
            r.options.as_mut().unwrap().reliability_tolerance = Some(0.0)
        }),
        ("warm_start[0].fraction", |r| {
            r.target_poses = poses_in(r);
            r.warm_start = vec![v1::Step {
                object_id: r.scene.as_ref().unwrap().objects[0].id.clone(),
                primitive: v1::Primitive::PushPosX as i32,
                fraction: 1.5,
                ..Default::default()
            }]
        }),
        ("options.min_fraction", |r| {
            r.options.as_mut().unwrap().min_fraction = Some(0.0)
        }),
        ("options.min_fraction", |r| {
            r.options.as_mut().unwrap().min_fraction = Some(f64::NAN)
        }),
    ];
    for (field, break_it) in cases {
        let mut r = good.clone();
        break_it(&mut r);
        let status = client
            .plan(r)
            .await
            .err()
            .unwrap_or_else(|| panic!("{field}: accepted"));
        assert_eq!(status.code(), Code::InvalidArgument, "{field}: {status:?}");
        assert!(
            status.message().starts_with(field),
            "{field}: message was {:?}",
            status.message()
        );
    }
    // The server still plans afterwards, and the plan lowers the cost.
    let (_, finished) = collect(client.plan(good).await.unwrap().into_inner()).await;
    let solved = [
        v1::PlannerStatus::ExactSolution as i32,
        v1::PlannerStatus::ApproximateSolution as i32,
    ];
    assert!(solved.contains(&finished.status), "{finished:?}");
    let plan = finished.plan.expect("a plan");
    assert!(!plan.steps.is_empty() && plan.cost < finished.initial_cost);
}

#[tokio::test]
async fn an_overlapping_start_is_a_status_naming_the_objects() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let mut r = plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 50,
            ..Default::default()
        },
    );
    let objects = &mut r.scene.as_mut().unwrap().objects;
    objects[1].pose = objects[0].pose;
    let (improved, finished) = collect(client.plan(r).await.unwrap().into_inner()).await;
    assert!(improved.is_empty());
    assert_eq!(finished.status, v1::PlannerStatus::InvalidStart as i32);
    assert_eq!(finished.reason, v1::StopReason::NotStarted as i32);
    let v = &finished.violations[0];
    assert_eq!(
        (v.object_id.as_str(), v.other_id.as_str()),
        ("plate-1", "plate-2")
    );
}

#[tokio::test]
async fn health_reports_serving() {
    let server = start_planner(Default::default()).await;
    let channel = tonic::transport::Endpoint::from_shared(server.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let reply = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "taskspace.v1.Planner".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        reply.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
}

#[tokio::test]
async fn a_comma_separated_url_spreads_plans_over_replicas() {
    let (a, b) = (
        taskspace_server::PlannerService::new(Default::default()),
        taskspace_server::PlannerService::new(Default::default()),
    );
    let none = taskspace_server::Security::default();
    let sa = taskspace_tests::start_planner_with(a.clone(), none.clone()).await;
    let sb = taskspace_tests::start_planner_with(b.clone(), none).await;
    let mut client = connect(&format!("{},{}", sa.url, sb.url)).await.unwrap();
    for seed in 0..30 {
        let r = plan_request(
            "tset3",
            v1::PlannerOptions {
                budget_ms: 10,
                seed,
                ..Default::default()
            },
        );
        let (_, finished) = collect(client.plan(r).await.unwrap().into_inner()).await;
        // Planned to its budget by whichever replica took it (10 ms, counted from the call's
        // arrival, may find nothing on a loaded machine: TIMEOUT; but it is never refused or
        // cancelled).
        let planned = [
            v1::PlannerStatus::ExactSolution as i32,
            v1::PlannerStatus::ApproximateSolution as i32,
            v1::PlannerStatus::NoImprovement as i32,
            v1::PlannerStatus::Timeout as i32,
        ];
        assert!(planned.contains(&finished.status), "{finished:?}");
    }
    // A balancer choosing between equally idle replicas at random leaves one of them empty
    // with probability 2^-29.
    assert_eq!(a.plan_requests() + b.plan_requests(), 30);
    assert!(
        a.plan_requests() > 0 && b.plan_requests() > 0,
        "{} / {}",
        a.plan_requests(),
        b.plan_requests()
    );
}

#[tokio::test]
async fn a_repair_keeps_the_target_and_returns_once_it_reaches_it() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let capped = v1::PlannerOptions {
        budget_ms: 60_000,
        max_nodes: 3000,
        seed: 4,
        ..Default::default()
    };
    let first = plan_request("clean", capped);
    let (_, done) = collect(client.plan(first.clone()).await.unwrap().into_inner()).await;
    let plan = done.plan.unwrap();
    assert!(plan.steps.len() > 4);
    let r = plan.reliability.expect("a plan carries its reliability");
    assert_eq!(r.samples, 64);
    assert!((0.0..=1.0).contains(&r.probability) && r.tolerance > 0.0);
    let last = plan.steps.last().unwrap().predicted_cost;
    assert!(
        (last - plan.cost).abs() < 1e-9,
        "the last step's cost is the plan's"
    );
    // Two pushes executed as predicted; repair toward the kept target.
    let mut at = poses_in(&first);
    for s in &plan.steps[..2] {
        at.iter_mut().find(|o| o.id == s.object_id).unwrap().pose = s.predicted;
    }
    let tolerance = 0.01 * (done.initial_cost - plan.cost);
    let mut repair = first.clone();
    repair.scene = Some(scene_at(&first, &at));
    repair.target_poses = plan.final_poses.clone();
    repair.warm_start = plan.steps[2..].to_vec();
    repair.options.as_mut().unwrap().target_cost = Some(plan.cost + tolerance);
    repair.options.as_mut().unwrap().max_nodes = 100_000;
    let (_, fixed) = collect(client.plan(repair).await.unwrap().into_inner()).await;
    assert_eq!(fixed.status, v1::PlannerStatus::ExactSolution as i32);
    assert_eq!(fixed.reason, v1::StopReason::TargetCost as i32);
    assert!(
        fixed.nodes < 500,
        "a repair, not a search: {} nodes",
        fixed.nodes
    );
    let fixed = fixed.plan.unwrap();
    assert!(fixed.cost <= plan.cost + tolerance);
    assert_eq!(
        fixed.steps.len(),
        plan.steps.len() - 2,
        "the rest of the plan, unchanged"
    );
}

/// The mean of `primitive` for `object` among the request's models (an object's own model
/// before its class's), as a client written from the proto would look it up.
fn mean_of(request: &v1::PlanRequest, object: &v1::Object, primitive: i32) -> v1::Displacement {
    use v1::action_model::Key;
    let model = |key: Key| {
        request
            .models
            .iter()
            .find(|m| m.key.as_ref() == Some(&key))
            .and_then(|m| m.primitives.iter().find(|p| p.primitive == primitive))
            .and_then(|p| p.mean)
    };
    model(Key::ObjectId(object.id.clone()))
        .or_else(|| model(Key::ClassName(object.class_name.clone())))
        .expect("every object has a model of every primitive")
}

#[tokio::test]
async fn fractional_steps_replay_by_the_proto_contract() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let capped = v1::PlannerOptions {
        budget_ms: 60_000,
        max_nodes: 3000,
        seed: 4,
        ..Default::default()
    };
    let request = plan_request("clean", capped);
    let (_, done) = collect(client.plan(request.clone()).await.unwrap().into_inner()).await;
    let plan = done.plan.unwrap();
    let scene = request.scene.as_ref().unwrap();
    let mut poses = poses_in(&request);
    let mut partial = 0;
    for s in &plan.steps {
        assert!((0.0..1.0).contains(&s.fraction), "fraction {}", s.fraction);
        let f = if s.fraction == 0.0 { 1.0 } else { s.fraction };
        partial += usize::from(s.fraction > 0.0);
        let object = scene.objects.iter().find(|o| o.id == s.object_id).unwrap();
        let m = mean_of(&request, object, s.primitive);
        let at = poses.iter_mut().find(|o| o.id == s.object_id).unwrap();
        let p = at.pose.unwrap();
        let (sin, cos) = p.theta.sin_cos();
        let (dx, dy, dt) = (m.dx * f, m.dy * f, m.dtheta * f);
        let to = v1::Pose2 {
            x: p.x + cos * dx - sin * dy,
            y: p.y + sin * dx + cos * dy,
            theta: p.theta + dt,
        };
        let want = s.predicted.unwrap();
        assert!(
            (to.x - want.x).abs() < 1e-9
                && (to.y - want.y).abs() < 1e-9
                && (to.theta - want.theta).abs() < 1e-9,
            "pose ∘ (mean × fraction) is the step's prediction: {to:?} vs {want:?}"
        );
        at.pose = Some(to);
    }
    assert!(partial > 0, "the plan lands with shorter pushes");

    let mut whole = request.clone();
    whole.options.as_mut().unwrap().min_fraction = Some(1.0);
    let (_, done) = collect(client.plan(whole).await.unwrap().into_inner()).await;
    let steps = done.plan.unwrap().steps;
    assert!(!steps.is_empty() && steps.iter().all(|s| s.fraction == 0.0));
}

/// Streams `request`, returning every reported best cost (improvements and progress) and the
/// final message.
async fn reported_costs(
    client: &mut taskspace_proto::v1::planner_client::PlannerClient<taskspace_client::plan::Conn>,
    request: v1::PlanRequest,
) -> (Vec<f64>, v1::PlanFinished) {
    let mut stream = client.plan(request).await.unwrap().into_inner();
    let mut costs = Vec::new();
    while let Some(u) = stream.message().await.expect("stream") {
        match u.update.expect("update set") {
            v1::plan_update::Update::Improved(i) => costs.push(i.plan.unwrap().cost),
            v1::plan_update::Update::Progress(p) => costs.push(p.best_cost),
            v1::plan_update::Update::Finished(f) => return (costs, f),
        }
    }
    panic!("stream ended without a final message");
}

#[tokio::test]
async fn the_final_plan_is_the_cheapest_reported_and_a_met_target_is_exact() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    // Progress reported the best node's cost, whose plan had not been extracted, and a
    // target met by a node whose shortcut plan missed it stopped as TARGET_COST with an
    // approximate plan: each of these cases broke one or the other.
    let cases = [
        ("tset3", 1, None),
        ("tset3", 2, None),
        ("tset3", 3, Some(-1.09)),
        ("tset3", 6, Some(-1.09)),
        ("tset6", 2, None),
    ];
    for (scenario, seed, target) in cases {
        let r = plan_request(
            scenario,
            v1::PlannerOptions {
                budget_ms: 60_000,
                max_nodes: 4000,
                target_cost: target,
                seed,
                progress_interval_ms: Some(1),
                ..Default::default()
            },
        );
        let (costs, done) = reported_costs(&mut client, r).await;
        let cost = done.plan.as_ref().unwrap().cost;
        for c in &costs {
            assert!(
                cost <= c + 1e-9,
                "{scenario} seed {seed}: final {cost} above a reported {c}"
            );
        }
        if done.reason == v1::StopReason::TargetCost as i32 {
            assert_eq!(done.status, v1::PlannerStatus::ExactSolution as i32);
            let target = target.expect("a target was set");
            assert!(
                cost <= target,
                "{scenario} seed {seed}: TARGET_COST means {cost} <= {target}"
            );
        }
    }
}

#[tokio::test]
async fn a_search_cut_before_its_first_round_is_a_timeout_not_no_improvement() {
    let server = start_planner(Default::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let r = plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 60_000,
            max_nodes: 1,
            ..Default::default()
        },
    );
    let (_, done) = collect(client.plan(r).await.unwrap().into_inner()).await;
    assert_eq!(done.status, v1::PlannerStatus::Timeout as i32);
    assert_eq!(done.reason, v1::StopReason::MaxNodes as i32);
}
