//! Hardening over real gRPC: every malformed or oversized Bridge request gets its code and the
//! server still answers health afterwards; the planner's options out of range and its limits;
//! a dropped stream leaves the planner's threads idle (the `active_jobs` gauge), with the time
//! from drop to idle and the deadline overshoot printed.

use std::time::{Duration, Instant};
use taskspace_client::plan::{Conn, connect, connect_bridge};
use taskspace_proto::v1::{self, bridge_client::BridgeClient};
use taskspace_server::{Limits, PlannerService, Security};
use taskspace_tests::{plan_request, start_planner_with, start_sim_with};
use tonic::Code;

const SERVING: i32 = tonic_health::pb::health_check_response::ServingStatus::Serving as i32;

async fn health(url: &str, service: &str) -> i32 {
    let conn = taskspace_client::plan::channel(url, &Default::default())
        .await
        .unwrap();
    tonic_health::pb::health_client::HealthClient::new(conn)
        .check(tonic_health::pb::HealthCheckRequest {
            service: service.into(),
        })
        .await
        .expect("health answers")
        .into_inner()
        .status
}

fn boxed(id: &str, x: f64, movable: bool) -> v1::Object {
    v1::Object {
        id: id.into(),
        class_name: "box".into(),
        shape: Some(v1::Shape {
            kind: Some(v1::shape::Kind::Box(v1::Box {
                length: 0.12,
                width: 0.08,
            })),
        }),
        pose: Some(v1::Pose2 {
            x,
            y: 0.4,
            theta: 0.0,
        }),
        movable,
        physics: None,
    }
}

fn scene(objects: Vec<v1::Object>) -> v1::Scene {
    v1::Scene {
        table: Some(v1::Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 0.8,
        }),
        objects,
    }
}

fn good_scene() -> v1::Scene {
    scene(vec![boxed("a", 0.3, true), boxed("wall", 0.7, false)])
}

fn create(s: v1::Scene) -> v1::CreateWorldRequest {
    v1::CreateWorldRequest {
        scene: Some(s),
        settings: None,
    }
}

fn with_scene(f: impl FnOnce(&mut v1::Scene)) -> v1::CreateWorldRequest {
    let mut s = good_scene();
    f(&mut s);
    create(s)
}

fn push(world: &str, object: &str, primitive: i32) -> v1::ApplyPrimitiveRequest {
    v1::ApplyPrimitiveRequest {
        world_id: world.into(),
        object_id: object.into(),
        primitive,
        distance: None,
    }
}

fn tip(world: &str, n: usize) -> v1::ApplyTipPathRequest {
    v1::ApplyTipPathRequest {
        world_id: world.into(),
        waypoints: (0..n)
            .map(|i| v1::TipWaypoint {
                t: i as f64 * 0.1,
                x: 0.1 + i as f64 * 1e-3,
                y: 0.1,
            })
            .collect(),
        object_id: String::new(),
        height: None,
    }
}

enum Call {
    Create(v1::CreateWorldRequest),
    Reset(v1::ResetWorldRequest),
    Push(v1::ApplyPrimitiveRequest),
    Tip(v1::ApplyTipPathRequest),
    Observe(String),
    Close(String),
}

async fn call(c: &mut BridgeClient<Conn>, call: Call) -> Result<(), tonic::Status> {
    match call {
        Call::Create(r) => c.create_world(r).await.map(drop),
        Call::Reset(r) => c.reset_world(r).await.map(drop),
        Call::Push(r) => c.apply_primitive(r).await.map(drop),
        Call::Tip(r) => c.apply_tip_path(r).await.map(drop),
        Call::Observe(world_id) => c
            .observe(v1::ObserveRequest {
                ground_truth: false,
                world_id,
            })
            .await
            .map(drop),
        Call::Close(world_id) => c
            .close_world(v1::CloseWorldRequest { world_id })
            .await
            .map(drop),
    }
}

#[tokio::test]
async fn every_malformed_bridge_request_gets_its_code_and_health_still_answers() {
    let limits = taskspace_sim::SimLimits {
        max_worlds: 3,
        max_objects: 4,
        max_waypoints: 8,
        max_message_bytes: 64 * 1024,
        ..Default::default()
    };
    let server = start_sim_with(limits, Security::default()).await;
    let mut c = connect_bridge(&server.url, &Default::default())
        .await
        .unwrap();
    let w = c
        .create_world(create(good_scene()))
        .await
        .unwrap()
        .into_inner()
        .world_id;
    let unknown = v1::Primitive::PushPosX as i32;
    let disk = |r: f64| {
        Some(v1::Shape {
            kind: Some(v1::shape::Kind::Disk(v1::Disk { radius: r })),
        })
    };
    // (what, call, code, the message starts with)
    let cases: Vec<(&str, Call, Code, &str)> = vec![
        (
            "NaN pose",
            Call::Create(with_scene(|s| {
                s.objects[0].pose.as_mut().unwrap().x = f64::NAN
            })),
            Code::InvalidArgument,
            "scene.objects[0].pose.x",
        ),
        (
            "infinite heading",
            Call::Create(with_scene(|s| {
                s.objects[1].pose.as_mut().unwrap().theta = f64::INFINITY
            })),
            Code::InvalidArgument,
            "scene.objects[1].pose.theta",
        ),
        (
            "zero box width",
            Call::Create(with_scene(|s| {
                s.objects[0].shape = Some(v1::Shape {
                    kind: Some(v1::shape::Kind::Box(v1::Box {
                        length: 0.1,
                        width: 0.0,
                    })),
                })
            })),
            Code::InvalidArgument,
            "scene.objects[0].shape.box.width",
        ),
        (
            "negative disk radius",
            Call::Create(with_scene(|s| s.objects[0].shape = disk(-0.05))),
            Code::InvalidArgument,
            "scene.objects[0].shape.disk.radius",
        ),
        (
            "no shape",
            Call::Create(with_scene(|s| s.objects[0].shape = None)),
            Code::InvalidArgument,
            "scene.objects[0].shape",
        ),
        (
            "NaN table",
            Call::Create(with_scene(|s| s.table.as_mut().unwrap().y_max = f64::NAN)),
            Code::InvalidArgument,
            "scene.table",
        ),
        (
            "duplicate ids",
            Call::Create(with_scene(|s| s.objects[1].id = "a".into())),
            Code::InvalidArgument,
            "scene.objects[1].id",
        ),
        (
            "empty id",
            Call::Create(with_scene(|s| s.objects[0].id = String::new())),
            Code::InvalidArgument,
            "scene.objects[0].id",
        ),
        (
            "no scene",
            Call::Create(v1::CreateWorldRequest {
                scene: None,
                settings: None,
            }),
            Code::InvalidArgument,
            "scene",
        ),
        (
            "negative push speed",
            Call::Create(v1::CreateWorldRequest {
                scene: Some(good_scene()),
                settings: Some(v1::SimSettings {
                    push_speed: Some(-1.0),
                    ..Default::default()
                }),
            }),
            Code::InvalidArgument,
            "settings.push_speed",
        ),
        (
            "NaN noise",
            Call::Create(v1::CreateWorldRequest {
                scene: Some(good_scene()),
                settings: Some(v1::SimSettings {
                    position_noise: f64::NAN,
                    ..Default::default()
                }),
            }),
            Code::InvalidArgument,
            "settings.position_noise",
        ),
        (
            "too many objects",
            Call::Create(create(scene(
                (0..5)
                    .map(|i| boxed(&format!("b{i}"), 0.1 + 0.15 * i as f64, true))
                    .collect(),
            ))),
            Code::InvalidArgument,
            "scene.objects",
        ),
        (
            "reset to NaN",
            Call::Reset(v1::ResetWorldRequest {
                world_id: w.clone(),
                scene: Some(
                    with_scene(|s| s.objects[0].pose.as_mut().unwrap().y = f64::NAN)
                        .scene
                        .unwrap(),
                ),
                seed: None,
            }),
            Code::InvalidArgument,
            "scene.objects[0].pose.y",
        ),
        (
            "reset too many objects",
            Call::Reset(v1::ResetWorldRequest {
                world_id: w.clone(),
                scene: Some(scene(
                    (0..5)
                        .map(|i| boxed(&format!("b{i}"), 0.1 + 0.15 * i as f64, true))
                        .collect(),
                )),
                seed: None,
            }),
            Code::InvalidArgument,
            "scene.objects",
        ),
        (
            "reset unknown world",
            Call::Reset(v1::ResetWorldRequest {
                world_id: "world-999".into(),
                scene: None,
                seed: None,
            }),
            Code::NotFound,
            "world_id",
        ),
        (
            "unknown primitive",
            Call::Push(push(&w, "a", 99)),
            Code::InvalidArgument,
            "primitive",
        ),
        (
            "unspecified primitive",
            Call::Push(push(&w, "a", v1::Primitive::Unspecified as i32)),
            Code::InvalidArgument,
            "primitive",
        ),
        (
            "negative distance",
            Call::Push(v1::ApplyPrimitiveRequest {
                distance: Some(-0.01),
                ..push(&w, "a", unknown)
            }),
            Code::InvalidArgument,
            "distance",
        ),
        (
            "NaN distance",
            Call::Push(v1::ApplyPrimitiveRequest {
                distance: Some(f64::NAN),
                ..push(&w, "a", unknown)
            }),
            Code::InvalidArgument,
            "distance",
        ),
        (
            "unknown object",
            Call::Push(push(&w, "ghost", unknown)),
            Code::InvalidArgument,
            "object_id",
        ),
        (
            "empty object id",
            Call::Push(push(&w, "", unknown)),
            Code::InvalidArgument,
            "object_id",
        ),
        (
            "push on a fixed obstacle",
            Call::Push(push(&w, "wall", unknown)),
            Code::InvalidArgument,
            "object_id",
        ),
        (
            "unknown world",
            Call::Push(push("world-999", "a", unknown)),
            Code::NotFound,
            "world_id",
        ),
        (
            "empty world id",
            Call::Push(push("", "a", unknown)),
            Code::InvalidArgument,
            "world_id",
        ),
        (
            "observe unknown world",
            Call::Observe("world-999".into()),
            Code::NotFound,
            "world_id",
        ),
        (
            "close unknown world",
            Call::Close("nope".into()),
            Code::NotFound,
            "world_id",
        ),
        (
            "NaN waypoint",
            Call::Tip(v1::ApplyTipPathRequest {
                waypoints: vec![v1::TipWaypoint {
                    t: 0.0,
                    x: f64::NAN,
                    y: 0.0,
                }],
                ..tip(&w, 0)
            }),
            Code::InvalidArgument,
            "waypoints[0].x",
        ),
        (
            "times not increasing",
            Call::Tip({
                let mut r = tip(&w, 3);
                r.waypoints[2].t = 0.0;
                r
            }),
            Code::InvalidArgument,
            "waypoints[2].t",
        ),
        (
            "too many waypoints",
            Call::Tip(tip(&w, 9)),
            Code::InvalidArgument,
            "waypoints",
        ),
        (
            "message over the size limit",
            Call::Tip(tip(&w, 4000)),
            Code::OutOfRange,
            "Error, decoded message length too large",
        ),
        (
            "tip path in an unknown world",
            Call::Tip(tip("world-999", 3)),
            Code::NotFound,
            "world_id",
        ),
    ];
    let n = cases.len();
    for (what, request, code, prefix) in cases {
        let status = call(&mut c, request)
            .await
            .expect_err(&format!("{what}: accepted"));
        assert_eq!(status.code(), code, "{what}: {status:?}");
        assert!(
            status.message().starts_with(prefix),
            "{what}: message {:?} should start with {prefix:?}",
            status.message()
        );
        assert_eq!(
            health(&server.url, taskspace_sim::SERVICE_NAME).await,
            SERVING,
            "{what}: health afterwards"
        );
    }
    // The world limit answers RESOURCE_EXHAUSTED, and closing one makes room again.
    let second = c
        .create_world(create(good_scene()))
        .await
        .unwrap()
        .into_inner()
        .world_id;
    c.create_world(create(good_scene())).await.unwrap();
    let full = c.create_world(create(good_scene())).await.unwrap_err();
    assert_eq!(full.code(), Code::ResourceExhausted, "{full:?}");
    c.close_world(v1::CloseWorldRequest { world_id: second })
        .await
        .unwrap();
    c.create_world(create(good_scene()))
        .await
        .expect("room after a close");
    // The first world still pushes.
    c.apply_primitive(push(&w, "a", unknown))
        .await
        .expect("still pushes");
    println!("{n} malformed Bridge requests refused with their codes; health SERVING after each");
}

#[tokio::test]
async fn planner_options_out_of_range_and_limits_get_their_codes() {
    let limits = Limits {
        max_nodes: 5_000,
        max_objects: 4,
        max_workers: 2,
        max_message_bytes: 256 * 1024,
        ..Default::default()
    };
    let server = start_planner_with(PlannerService::new(limits), Security::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    // Node-capped: the last request plans the same on a loaded machine.
    let good = plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 20_000,
            max_nodes: 300,
            ..Default::default()
        },
    );
    type Break = fn(&mut v1::PlanRequest);
    let cases: Vec<(&str, Code, Break)> = vec![
        ("options.epsilon", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().epsilon = Some(f64::NAN)
        }),
        ("options.epsilon", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().epsilon = Some(-0.1)
        }),
        ("options.rho_position_weight", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().rho_position_weight = Some(-1.0)
        }),
        (
            "options.rho_orientation_weight",
            Code::InvalidArgument,
            |r| r.options.as_mut().unwrap().rho_orientation_weight = Some(f64::INFINITY),
        ),
        ("options.gd_period", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().gd_period = Some(0)
        }),
        ("options.pusher_radius", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().pusher_radius = Some(0.5)
        }),
        ("options.clearance", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().clearance = Some(-0.01)
        }),
        ("options.target_cost", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().target_cost = Some(f64::NAN)
        }),
        ("options.max_nodes", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().max_nodes = 5_001
        }),
        ("options.workers", Code::InvalidArgument, |r| {
            r.options.as_mut().unwrap().workers = 3
        }),
        ("scene.objects", Code::InvalidArgument, |r| {
            let s = r.scene.as_mut().unwrap();
            let extra = s.objects[0].clone();
            s.objects.push(v1::Object {
                id: "extra-1".into(),
                ..extra.clone()
            });
            s.objects.push(v1::Object {
                id: "extra-2".into(),
                ..extra
            });
        }),
        (
            "Error, decoded message length too large",
            Code::OutOfRange,
            |r| {
                r.scene.as_mut().unwrap().objects[0].class_name = "x".repeat(300 * 1024);
            },
        ),
    ];
    for (prefix, code, break_it) in cases {
        let mut r = good.clone();
        break_it(&mut r);
        let status = client
            .plan(r)
            .await
            .err()
            .unwrap_or_else(|| panic!("{prefix}: accepted"));
        assert_eq!(status.code(), code, "{prefix}: {status:?}");
        assert!(
            status.message().starts_with(prefix),
            "{prefix}: message was {:?}",
            status.message()
        );
        assert_eq!(
            health(&server.url, "taskspace.v1.Planner").await,
            SERVING,
            "{prefix}: health"
        );
    }
    // And it still plans, to the end: the last message is a solution that lowers the cost.
    let mut stream = client.plan(good).await.expect("still plans").into_inner();
    let mut last = None;
    while let Some(u) = stream.message().await.expect("stream") {
        last = u.update;
    }
    let Some(v1::plan_update::Update::Finished(f)) = last else {
        panic!("the stream ended without PlanFinished: {last:?}");
    };
    assert_eq!(
        f.status,
        v1::PlannerStatus::ApproximateSolution as i32,
        "{f:?}"
    );
    assert!(f.plan.expect("a plan").cost < f.initial_cost);
}

/// How long from now until no planning job runs (woken as jobs end; `bound` guards a hang).
async fn wait_idle(service: &PlannerService, bound: Duration) -> Duration {
    let t = Instant::now();
    let idle = service.wait_until(|s| s.active_jobs() == 0);
    let what = format!("planning jobs stop within {bound:?} of the stream's end");
    taskspace_tests::within(bound.as_secs(), &what, idle).await;
    t.elapsed()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_stream_leaves_the_planning_threads_idle() {
    let service = PlannerService::new(Limits::default());
    let server = start_planner_with(service.clone(), Security::default()).await;
    let mut client = connect(&server.url).await.unwrap();
    let long = plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 60_000,
            workers: 2,
            ..Default::default()
        },
    );
    let mut drops = Vec::new();
    for _ in 0..3 {
        let mut stream = client.plan(long.clone()).await.unwrap().into_inner();
        stream.message().await.unwrap().expect("a first update");
        assert_eq!(
            service.active_jobs(),
            1,
            "planning while the stream is open"
        );
        let t = Instant::now();
        drop(stream);
        wait_idle(&service, Duration::from_secs(10)).await;
        drops.push(t.elapsed());
    }
    // The deadline: a 1 s grpc-timeout on a 60 s budget; the server leaves 10 % of it (100 ms)
    // for the final message, which must then arrive (no DEADLINE_EXCEEDED).
    let mut overshoots = Vec::new();
    for _ in 0..2 {
        let mut request = tonic::Request::new(long.clone());
        let deadline = Duration::from_secs(1);
        request.set_timeout(deadline);
        let t = Instant::now();
        let mut stream = client.plan(request).await.unwrap().into_inner();
        let mut finished = None;
        while let Some(u) = stream.message().await.expect("no DEADLINE_EXCEEDED") {
            if let Some(v1::plan_update::Update::Finished(f)) = u.update {
                finished = Some(f);
            }
        }
        let f = finished.expect("a final message before the deadline");
        assert_eq!(f.reason, v1::StopReason::Budget as i32);
        let at = t.elapsed();
        wait_idle(&service, Duration::from_secs(10)).await;
        overshoots.push((at, f.elapsed_s));
    }
    let ms = |d: &Duration| format!("{:.1}", d.as_secs_f64() * 1e3);
    println!(
        "drop -> active_jobs 0: {} ms; 1 s deadline: final message at {} ms (planner ran {} ms)",
        drops.iter().map(ms).collect::<Vec<_>>().join(", "),
        overshoots
            .iter()
            .map(|(a, _)| ms(a))
            .collect::<Vec<_>>()
            .join(", "),
        overshoots
            .iter()
            .map(|(_, e)| format!("{:.1}", e * 1e3))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
