//! Requests at and past every bound, from clients built from the proto alone (tonic's
//! defaults: 4 MiB receive limit, no compression unless asked), over real gRPC. Each test is one
//! behaviour; the finding of the independent client it pins (issue 11) is in its comment.
//!
//! - The planner: derived quantities that would overflow are refused naming the field, ids are
//!   bounded, every streamed message fits a default client, covariances must be valid.
//! - The bridge: pushes are bounded in simulated time, stop at their deadline, when their
//!   client goes away and at shutdown; polygons are bounded in points, ids are bounded, tables
//!   within f32 accuracy, settings reported by their own path.
//! - Both: gzip both ways; undecodable bytes refused while the servers go on.

use std::sync::Arc;
use std::time::{Duration, Instant};
use taskspace_proto::v1::{self, bridge_client::BridgeClient, planner_client::PlannerClient};
use taskspace_server::Limits;
use taskspace_tests::{plan_request, plan_to_end, start_planner, start_sim_with, within};
use tokio::net::TcpListener;
use tonic::Code;
use tonic::codec::CompressionEncoding;
use tonic::transport::Channel;

async fn planner() -> (taskspace_tests::Server, PlannerClient<Channel>) {
    let server = start_planner(Limits::default()).await;
    let client = PlannerClient::connect(server.url.clone()).await.unwrap();
    (server, client)
}

fn tset3() -> v1::PlanRequest {
    plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 200,
            ..Default::default()
        },
    )
}

fn assert_invalid(r: Result<impl std::fmt::Debug, tonic::Status>, field: &str) {
    let status = r.expect_err(&format!("{field}: accepted"));
    assert_eq!(status.code(), Code::InvalidArgument, "{field}: {status:?}");
    assert!(
        status.message().starts_with(field),
        "message {:?} should start with {field:?}",
        status.message()
    );
    assert!(
        status.message().len() < 400,
        "{field}: a {} byte message",
        status.message().len()
    );
}

// ---- the planner ----

/// Finding 1: a table whose depth overflowed to inf panicked the planning thread, and the
/// stream ended OK without PlanFinished.
#[tokio::test]
async fn a_table_whose_depth_overflows_is_refused_naming_the_field() {
    let (_server, mut client) = planner().await;
    let mut r = tset3();
    let t = r.scene.as_mut().unwrap().table.as_mut().unwrap();
    t.y_min = -1e308;
    t.y_max = 1e308;
    assert_invalid(plan_to_end(&mut client, r).await, "scene.table.y_");
    // The server still plans.
    plan_to_end(&mut client, tset3()).await.unwrap();
}

/// Finding 7: finite inputs overflowed to ±inf results answered OK.
#[tokio::test]
async fn coordinates_beyond_the_physical_range_are_refused_and_nothing_is_non_finite() {
    let (_server, mut client) = planner().await;
    let r = tset3();
    let mut scene = r.scene.clone().unwrap();
    scene.objects[0].pose.as_mut().unwrap().x = 1e307;
    scene.objects[1].pose.as_mut().unwrap().x = -1e307;
    let e = client
        .evaluate(v1::EvaluateRequest {
            scene: Some(scene),
            objective: r.objective.clone(),
        })
        .await;
    assert_invalid(e, "scene.objects[0].pose.x");
    let mut far = tset3();
    far.objective = Some(v1::Objective {
        terms: vec![v1::Term {
            kind: v1::TermKind::Distance as i32,
            select: vec!["*".into()],
            weight: 1.0,
            target: Some(v1::Point2 { x: 1e308, y: 0.0 }),
            period: None,
        }],
    });
    assert_invalid(
        plan_to_end(&mut client, far).await,
        "objective.terms[0].target.x",
    );
    // Within the range every number answered is finite.
    let ok = client
        .evaluate(v1::EvaluateRequest {
            scene: r.scene.clone(),
            objective: r.objective.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert!(ok.cost.is_finite() && ok.terms.iter().all(|t| t.cost.is_finite()));
}

/// Finding 4: errors echoed unbounded input; a 16 KB id made the trailer too large for
/// grpc-core.
#[tokio::test]
async fn long_ids_and_selectors_are_refused_with_short_messages() {
    let (_server, mut client) = planner().await;
    let long = "x".repeat(16 * 1024);
    let mut r = tset3();
    r.scene.as_mut().unwrap().objects[0].id = long.clone();
    assert_invalid(plan_to_end(&mut client, r).await, "scene.objects[0].id");
    let mut r = tset3();
    r.objective.as_mut().unwrap().terms[0].select = vec![long.clone()];
    assert_invalid(
        plan_to_end(&mut client, r).await,
        "objective.terms[0].select[0]",
    );
    let mut r = tset3();
    r.models[0].key = Some(v1::action_model::Key::ClassName(long.clone()));
    assert_invalid(plan_to_end(&mut client, r).await, "models[0].class_name");
}

/// `n` boxes with ids of `id_bytes`, on a grid (spread) or all at one pose (overlapping).
fn crowd(n: usize, id_bytes: usize, overlapping: bool) -> v1::PlanRequest {
    let mut r = tset3();
    let scene = r.scene.as_mut().unwrap();
    scene.table = Some(v1::Table {
        x_min: 0.0,
        x_max: 10.0,
        y_min: 0.0,
        y_max: 10.0,
    });
    let template = scene.objects[0].clone();
    scene.objects = (0..n)
        .map(|i| {
            let (x, y) = if overlapping {
                (5.0, 5.0)
            } else {
                (0.3 + 0.4 * (i % 24) as f64, 0.3 + 0.4 * (i / 24) as f64)
            };
            v1::Object {
                id: format!("{i:0>width$}", width = id_bytes),
                pose: Some(v1::Pose2 { x, y, theta: 0.0 }),
                ..template.clone()
            }
        })
        .collect();
    let class = template.class_name.clone();
    r.models
        .retain(|m| matches!(&m.key, Some(v1::action_model::Key::ClassName(c)) if *c == class));
    r.objective = Some(v1::Objective {
        terms: vec![v1::Term {
            kind: v1::TermKind::Centroid as i32,
            select: vec!["*".into()],
            weight: 1.0,
            target: None,
            period: None,
        }],
    });
    r.options.as_mut().unwrap().budget_ms = 300;
    r
}

/// Finding 5: responses amplified requests past a default 4 MiB client.
#[tokio::test]
async fn every_streamed_message_fits_a_default_client_at_the_limits() {
    let (_server, mut client) = planner().await;
    // 500 objects (the default limit) with 256-byte ids (the limit), all overlapping: an
    // invalid start with 124 750 overlapping pairs.
    let f = plan_to_end(&mut client, crowd(500, 256, true))
        .await
        .expect("the final message reaches a client with a 4 MiB limit");
    assert_eq!(f.status, v1::PlannerStatus::InvalidStart as i32);
    assert!(!f.violations.is_empty() && f.violations.len() <= 100);
    // 400 spread objects with 256-byte ids plan, every update within the limit.
    let f = plan_to_end(&mut client, crowd(400, 256, false))
        .await
        .unwrap();
    assert_ne!(f.status, v1::PlannerStatus::InvalidStart as i32);
    assert_eq!(f.plan.unwrap().final_poses.len(), 400);
    // Ids one byte over the limit are refused.
    assert_invalid(
        plan_to_end(&mut client, crowd(2, 257, false)).await,
        "scene.objects[0].id",
    );
}

/// Finding 6: invalid covariances were accepted.
#[tokio::test]
async fn invalid_covariances_are_refused_with_the_field_path() {
    let (_server, mut client) = planner().await;
    let with_cov = |cov: Vec<f64>, std: bool| {
        let mut r = tset3();
        let pm = &mut r.models[0].primitives[0];
        pm.covariance = cov;
        if !std {
            pm.std = None;
        } else if pm.std.is_none() {
            pm.std = Some(v1::Displacement {
                dx: 0.001,
                dy: 0.001,
                dtheta: 0.001,
            });
        }
        r
    };
    let d = 1e-4;
    let cases = [
        (
            "negative variance",
            vec![d, 0.0, 0.0, 0.0, -d, 0.0, 0.0, 0.0, d],
            false,
            "models[0].primitives[0].covariance[4]",
        ),
        (
            "asymmetric",
            vec![d, 1e-5, 0.0, 0.0, d, 0.0, 0.0, 0.0, d],
            false,
            "models[0].primitives[0].covariance[3]",
        ),
        (
            "symmetric, not PSD",
            vec![d, 1e-3, 0.0, 1e-3, d, 0.0, 0.0, 0.0, d],
            false,
            "models[0].primitives[0].covariance",
        ),
        (
            "covariance and std",
            vec![d, 0.0, 0.0, 0.0, d, 0.0, 0.0, 0.0, d],
            true,
            "models[0].primitives[0].std",
        ),
    ];
    for (what, cov, std, field) in cases {
        let r = plan_to_end(&mut client, with_cov(cov, std)).await;
        assert!(r.is_err(), "{what}: planned");
        assert_invalid(r, field);
    }
    plan_to_end(
        &mut client,
        with_cov(vec![d, 1e-5, 0.0, 1e-5, d, 0.0, 0.0, 0.0, d], false),
    )
    .await
    .expect("a valid covariance plans");
}

// ---- both servers ----

/// Finding 9: gzip-compressed requests got UNIMPLEMENTED.
#[tokio::test]
async fn both_servers_accept_and_send_gzip() {
    let server = start_planner(Limits::default()).await;
    let channel = Channel::from_shared(server.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut client = PlannerClient::new(channel)
        .send_compressed(CompressionEncoding::Gzip)
        .accept_compressed(CompressionEncoding::Gzip);
    let f = plan_to_end(&mut client, tset3())
        .await
        .expect("a gzip plan");
    assert!(f.plan.is_some());
    let sim = start_sim_with(Default::default(), Default::default()).await;
    let channel = Channel::from_shared(sim.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut bridge = BridgeClient::new(channel)
        .send_compressed(CompressionEncoding::Gzip)
        .accept_compressed(CompressionEncoding::Gzip);
    bridge
        .create_world(create(one_box_scene(0.0)))
        .await
        .expect("a gzip CreateWorld");
}

// ---- the bridge ----

fn boxed(id: &str, x: f64, y: f64) -> v1::Object {
    v1::Object {
        id: id.into(),
        class_name: "box".into(),
        shape: Some(v1::Shape {
            kind: Some(v1::shape::Kind::Box(v1::Box {
                length: 0.12,
                width: 0.08,
            })),
        }),
        pose: Some(v1::Pose2 { x, y, theta: 0.0 }),
        movable: true,
        physics: None,
    }
}

/// A 1 m table whose near-left corner is at (`at`, `at`), one box in its middle.
fn one_box_scene(at: f64) -> v1::Scene {
    v1::Scene {
        table: Some(v1::Table {
            x_min: at,
            x_max: at + 1.0,
            y_min: at,
            y_max: at + 1.0,
        }),
        objects: vec![boxed("a", at + 0.5, at + 0.5)],
    }
}

fn create(scene: v1::Scene) -> v1::CreateWorldRequest {
    v1::CreateWorldRequest {
        scene: Some(scene),
        settings: None,
    }
}

async fn bridge(
    limits: taskspace_sim::SimLimits,
) -> (taskspace_tests::Server, BridgeClient<Channel>) {
    let server = start_sim_with(limits, Default::default()).await;
    let client = BridgeClient::connect(server.url.clone()).await.unwrap();
    (server, client)
}

async fn new_world(c: &mut BridgeClient<Channel>) -> String {
    c.create_world(create(one_box_scene(0.0)))
        .await
        .unwrap()
        .into_inner()
        .world_id
}

/// A tip path from (0.1, 0.1) to (0.2, 0.1) over `secs` simulated seconds (slow, legal).
fn slow_path(world: &str, secs: f64) -> v1::ApplyTipPathRequest {
    v1::ApplyTipPathRequest {
        world_id: world.into(),
        waypoints: vec![
            v1::TipWaypoint {
                t: 0.0,
                x: 0.1,
                y: 0.1,
            },
            v1::TipWaypoint {
                t: secs,
                x: 0.2,
                y: 0.1,
            },
        ],
        object_id: String::new(),
        height: None,
    }
}

/// Finding 2: the bridge's work had no bound in simulated time.
#[tokio::test]
async fn pushes_longer_than_the_simulated_time_bound_are_refused_up_front() {
    let (_server, mut c) = bridge(Default::default()).await;
    let slow = v1::CreateWorldRequest {
        scene: Some(one_box_scene(0.0)),
        settings: Some(v1::SimSettings {
            push_speed: Some(1e-9),
            ..Default::default()
        }),
    };
    assert_invalid(
        within(5, "an answer", c.create_world(slow)).await,
        "settings.push_speed",
    );
    let w = new_world(&mut c).await;
    assert_invalid(
        within(5, "an answer", c.apply_tip_path(slow_path(&w, 1e9))).await,
        "waypoints[1].t",
    );
    // A real push is well within the bound.
    within(
        30,
        "an answer",
        c.apply_primitive(v1::ApplyPrimitiveRequest {
            world_id: w.clone(),
            object_id: "a".into(),
            primitive: v1::Primitive::PushPosX as i32,
            distance: None,
        }),
    )
    .await
    .unwrap();
}

/// How long after `t` the world answers an Observe: a push still running holds its mutex.
async fn world_free_after(c: &mut BridgeClient<Channel>, w: &str) -> Duration {
    let t = Instant::now();
    within(
        5,
        "an answer",
        c.observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: w.into(),
        }),
    )
    .await
    .expect("observe");
    t.elapsed()
}

/// Finding 2: the bridge ignored deadlines and cancellation, and the core stayed busy. The
/// world answering an Observe again is the event that the push stopped (a push left running
/// would hold it for hours of simulated time).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_push_stops_at_its_deadline_and_when_its_client_goes_away() {
    let limits = taskspace_sim::SimLimits {
        max_sim_seconds: 1e6,
        ..Default::default()
    };
    let (_server, mut c) = bridge(limits).await;
    let w = new_world(&mut c).await;
    // A 300 ms gRPC deadline on a push of 10⁴ simulated seconds.
    let mut request = tonic::Request::new(slow_path(&w, 1e4));
    request.set_timeout(Duration::from_millis(300));
    let t = Instant::now();
    let status = within(5, "an answer", c.apply_tip_path(request))
        .await
        .unwrap_err();
    let answered = t.elapsed();
    assert!(
        matches!(status.code(), Code::DeadlineExceeded | Code::Cancelled),
        "{status:?}"
    );
    let free = world_free_after(&mut c, &w).await;
    // The client going away without a deadline.
    let mut c2 = c.clone();
    let push = slow_path(&w, 1e4);
    let dropped = tokio::time::timeout(Duration::from_millis(300), c2.apply_tip_path(push)).await;
    assert!(dropped.is_err(), "the push cannot have finished");
    let free_after_drop = world_free_after(&mut c, &w).await;
    println!(
        "deadline 300 ms: answered at {} ms, world free {} ms later; dropped call: world free {} ms later",
        answered.as_millis(),
        free.as_millis(),
        free_after_drop.as_millis()
    );
}

/// Finding 2: SIGTERM waited for running pushes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_stops_a_running_push() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let limits = taskspace_sim::SimLimits {
        max_sim_seconds: 1e6,
        ..Default::default()
    };
    let service = Arc::new(taskspace_sim::BridgeService::with_limits(limits));
    let serving = tokio::spawn(taskspace_sim::serve_service(
        listener,
        None,
        service.clone(),
        Default::default(),
        Default::default(),
        async {
            let _ = stopped.await;
        },
    ));
    let mut c = BridgeClient::connect(url).await.unwrap();
    let w = new_world(&mut c).await;
    let mut pusher = c.clone();
    let push = tokio::spawn(async move { pusher.apply_tip_path(slow_path(&w, 1e4)).await });
    within(
        5,
        "an answer",
        service.wait_until(|s| s.metrics().pushes_running() == 1),
    )
    .await;
    let t = Instant::now();
    stop.send(()).unwrap();
    within(5, "an answer", serving)
        .await
        .unwrap()
        .expect("served");
    let took = t.elapsed();
    let answer = within(5, "an answer", push).await.unwrap();
    println!(
        "shutdown mid-push: the server ended {} ms after the signal",
        took.as_millis()
    );
    let status = answer.expect_err("the push was stopped");
    assert!(
        matches!(
            status.code(),
            Code::Unavailable | Code::Unknown | Code::Cancelled
        ),
        "{status:?}"
    );
}

fn star(points: usize) -> v1::Shape {
    v1::Shape {
        kind: Some(v1::shape::Kind::Polygon(v1::Polygon {
            points: (0..points)
                .map(|i| {
                    let a = i as f64 / points as f64 * std::f64::consts::TAU;
                    let r = if i % 2 == 0 { 0.05 } else { 0.03 };
                    v1::Point2 {
                        x: r * a.cos(),
                        y: r * a.sin(),
                    }
                })
                .collect(),
        })),
    }
}

/// Finding 3: a concave polygon cost about O(n³) in its points, with no limit.
#[tokio::test]
async fn concave_polygons_are_limited_in_points() {
    let (_server, mut c) = bridge(Default::default()).await;
    let mut scene = one_box_scene(0.0);
    scene.objects[0].shape = Some(star(20_000));
    // Decomposing 20,000 points took over 30 s; rejected first, it answers well within 5 s.
    assert_invalid(
        within(5, "an answer", c.create_world(create(scene.clone()))).await,
        "scene.objects[0].shape.polygon.points",
    );
    scene.objects[0].shape = Some(star(257));
    assert_invalid(
        c.create_world(create(scene.clone())).await,
        "scene.objects[0].shape.polygon.points",
    );
    scene.objects[0].shape = Some(star(256));
    let t = Instant::now();
    within(30, "an answer", c.create_world(create(scene)))
        .await
        .expect("256 points are accepted");
    println!(
        "a concave 256-point star: CreateWorld in {} ms",
        t.elapsed().as_millis()
    );
}

/// Finding 4: the bridge echoed unbounded world and object ids.
#[tokio::test]
async fn the_bridge_bounds_ids_and_clips_what_it_echoes() {
    let (_server, mut c) = bridge(Default::default()).await;
    let long = "w".repeat(16 * 1024);
    assert_invalid(
        c.observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: long.clone(),
        })
        .await,
        "world_id",
    );
    let w = new_world(&mut c).await;
    let push = |object_id: String| v1::ApplyPrimitiveRequest {
        world_id: w.clone(),
        object_id,
        primitive: v1::Primitive::PushPosX as i32,
        distance: None,
    };
    assert_invalid(c.apply_primitive(push(long.clone())).await, "object_id");
    // At the limit, an unknown id is echoed clipped.
    assert_invalid(c.apply_primitive(push("o".repeat(256))).await, "object_id");
    let status = c
        .observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: "n".repeat(256),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound);
    assert!(status.message().len() < 200, "{}", status.message());
}

/// Finding 8: the bridge accepted tables far beyond what f32 physics represents.
#[tokio::test]
async fn tables_beyond_f32_accuracy_are_refused_and_pushes_within_are_accurate() {
    let (_server, mut c) = bridge(Default::default()).await;
    let mut huge = one_box_scene(0.0);
    huge.table.as_mut().unwrap().x_max = 1e6;
    assert_invalid(c.create_world(create(huge)).await, "scene.table.x_max");
    let mut huge = one_box_scene(0.0);
    huge.table.as_mut().unwrap().y_max = 1e39;
    assert_invalid(c.create_world(create(huge)).await, "scene.table.y_max");
    assert_invalid(
        c.create_world(create(one_box_scene(1e6))).await,
        "scene.table.x_min",
    );
    // At the edge of the accepted range a 5 cm push+x still moves 5 cm along x.
    let w = c
        .create_world(create(one_box_scene(48.0)))
        .await
        .unwrap()
        .into_inner()
        .world_id;
    let out = c
        .apply_primitive(v1::ApplyPrimitiveRequest {
            world_id: w,
            object_id: "a".into(),
            primitive: v1::Primitive::PushPosX as i32,
            distance: None,
        })
        .await
        .unwrap()
        .into_inner();
    let d = out.displacement.unwrap();
    assert!(
        (d.dx - 0.05).abs() < 0.01 && d.dy.abs() < 0.005,
        "a push at 48 m moved {d:?}"
    );
}

/// Finding 9: `settings.push_distance` out of range was reported as `distance`.
#[tokio::test]
async fn push_distance_is_reported_by_its_own_path() {
    let (_server, mut c) = bridge(Default::default()).await;
    let r = v1::CreateWorldRequest {
        scene: Some(one_box_scene(0.0)),
        settings: Some(v1::SimSettings {
            push_distance: Some(5.0),
            ..Default::default()
        }),
    };
    assert_invalid(c.create_world(r).await, "settings.push_distance");
}

/// A codec that sends and receives message bytes as they are, for requests no generated stub
/// would write.
#[derive(Clone, Copy, Default)]
struct RawCodec;

struct RawBytes;

impl tonic::codec::Encoder for RawBytes {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn encode(
        &mut self,
        item: Vec<u8>,
        dst: &mut tonic::codec::EncodeBuf<'_>,
    ) -> Result<(), tonic::Status> {
        bytes::BufMut::put_slice(dst, &item);
        Ok(())
    }
}

impl tonic::codec::Decoder for RawBytes {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn decode(
        &mut self,
        src: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<Vec<u8>>, tonic::Status> {
        let n = bytes::Buf::remaining(src);
        Ok(Some(bytes::Buf::copy_to_bytes(src, n).to_vec()))
    }
}

impl tonic::codec::Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawBytes;
    type Decoder = RawBytes;
    fn encoder(&mut self) -> RawBytes {
        RawBytes
    }
    fn decoder(&mut self) -> RawBytes {
        RawBytes
    }
}

/// Undecodable protobuf over the wire: a field tag of 0 and a length running past the end.
/// tonic refuses it before any handler with INTERNAL "failed to decode Protobuf message"
/// (not INVALID_ARGUMENT: the codec, not the service, answers); what matters is that both
/// servers say so and go on.
#[tokio::test]
async fn undecodable_messages_are_refused_and_the_servers_go_on() {
    let (planner, mut pc) = planner().await;
    let sim = start_sim_with(Default::default(), Default::default()).await;
    for (url, method) in [
        (&planner.url, "/taskspace.v1.Planner/Evaluate"),
        (&planner.url, "/taskspace.v1.Planner/Plan"),
        (&sim.url, "/taskspace.v1.Bridge/CreateWorld"),
    ] {
        let channel = Channel::from_shared(url.clone())
            .unwrap()
            .connect()
            .await
            .unwrap();
        let mut grpc = tonic::client::Grpc::new(channel);
        for garbage in [vec![0x00, 0x01], vec![0x0a, 0xff, 0x01, 0x02]] {
            grpc.ready().await.unwrap();
            let path = tonic::codegen::http::uri::PathAndQuery::from_static(method);
            let status = grpc
                .unary(tonic::Request::new(garbage.clone()), path, RawCodec)
                .await
                .expect_err("garbage is refused");
            assert_eq!(
                status.code(),
                Code::Internal,
                "{method} {garbage:?}: {status:?}"
            );
            assert!(
                status.message().contains("decode"),
                "{method}: says it could not decode: {}",
                status.message()
            );
        }
    }
    // Both still serve real requests.
    let eval = pc
        .evaluate(v1::EvaluateRequest {
            scene: plan_request("tset3", Default::default()).scene,
            objective: plan_request("tset3", Default::default()).objective,
        })
        .await
        .expect("the planner still answers");
    assert!(eval.into_inner().cost.is_finite());
    let mut bc = BridgeClient::connect(sim.url.clone()).await.unwrap();
    let e = bc
        .observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: "world-none".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "the bridge still answers: {e:?}");
}
