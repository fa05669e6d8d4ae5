//! The sim bridge over gRPC: a real server on port 0, worlds created, pushed, observed, closed;
//! bad input refused with the right status naming the field.

use taskspace_proto::v1::{self, bridge_client::BridgeClient};
use taskspace_tests::start_sim;
use tonic::Code;
use tonic::transport::Channel;

fn boxed(id: &str, x: f64, y: f64, theta: f64, movable: bool) -> v1::Object {
    v1::Object {
        id: id.into(),
        class_name: "box".into(),
        shape: Some(v1::Shape {
            kind: Some(v1::shape::Kind::Box(v1::Box {
                length: 0.12,
                width: 0.08,
            })),
        }),
        pose: Some(v1::Pose2 { x, y, theta }),
        movable,
        physics: Some(v1::Physics {
            mass: 0.4,
            friction: 0.4,
            brightness: None,
        }),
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

async fn client(url: &str) -> BridgeClient<Channel> {
    BridgeClient::connect(url.to_owned())
        .await
        .expect("connects to the sim")
}

async fn create(c: &mut BridgeClient<Channel>, s: v1::Scene) -> String {
    c.create_world(v1::CreateWorldRequest {
        scene: Some(s),
        settings: None,
    })
    .await
    .expect("world created")
    .into_inner()
    .world_id
}

fn push(world: &str, object: &str, primitive: v1::Primitive) -> v1::ApplyPrimitiveRequest {
    v1::ApplyPrimitiveRequest {
        world_id: world.into(),
        object_id: object.into(),
        primitive: primitive as i32,
        distance: None,
    }
}

fn pose_of<'a>(o: &'a v1::Observation, id: &str) -> &'a v1::Pose2 {
    o.objects
        .iter()
        .find(|x| x.id == id)
        .and_then(|x| x.pose.as_ref())
        .expect("object observed")
}

#[tokio::test]
async fn serves_health_and_pushes_objects_through_grpc() {
    let server = start_sim().await;
    let channel = Channel::from_shared(server.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let status = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "taskspace.v1.Bridge".into(),
        })
        .await
        .expect("health answers")
        .into_inner()
        .status;
    assert_eq!(
        status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );

    let mut c = client(&server.url).await;
    let created = c
        .create_world(v1::CreateWorldRequest {
            scene: Some(scene(vec![
                boxed("a", 0.3, 0.4, 0.0, true),
                boxed("b", 0.3 + 0.125, 0.4, 0.0, true),
                boxed("far", 0.8, 0.6, 0.5, true),
            ])),
            settings: Some(v1::SimSettings {
                seed: 3,
                ..Default::default()
            }),
        })
        .await
        .expect("world created")
        .into_inner();
    let world = created.world_id;
    let start = created.observation.expect("initial observation");
    assert_eq!(start.objects.len(), 3);
    assert!(start.objects.iter().all(|o| o.on_table));

    // push+x on `a` moves it along +x by about the push distance and shoves `b` too.
    let called = std::time::Instant::now();
    let out = c
        .apply_primitive(push(&world, "a", v1::Primitive::PushPosX))
        .await
        .expect("push applied")
        .into_inner();
    let d = out.displacement.expect("displacement reported");
    assert!((d.dx - 0.05).abs() < 0.01, "{d:?}");
    assert!(d.dy.abs() < 0.005 && d.dtheta.abs() < 0.05, "{d:?}");
    let after = out.observation.expect("observation after");
    let (a, b) = (pose_of(&after, "a"), pose_of(&after, "b"));
    assert!(a.x > 0.34, "a {a:?}");
    assert!(b.x > 0.425 + 0.03, "b was not pushed along: {b:?}");
    let far = pose_of(&after, "far");
    assert!((far.x - 0.8).abs() < 1e-4 && (far.y - 0.6).abs() < 1e-4);
    // The physics' thread time: some, and no more than the call took from here.
    assert!(
        out.cpu_s > 0.0 && out.cpu_s <= called.elapsed().as_secs_f64(),
        "cpu_s {}",
        out.cpu_s
    );

    // rot+ turns `far` counter-clockwise.
    let d = c
        .apply_primitive(push(&world, "far", v1::Primitive::RotPos))
        .await
        .expect("rot+ applied")
        .into_inner()
        .displacement
        .unwrap();
    assert!(d.dtheta > 0.05, "{d:?}");

    // A tip path through the world, reporting `far`'s displacement.
    let seen = c
        .observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: world.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    let p = *pose_of(&seen, "far");
    let (s, co) = p.theta.sin_cos();
    // From 8 cm behind the centre (face at 6 cm, ball radius 1 cm: 1 cm of free travel), 4 cm
    // along the object's x axis: the object moves about 3 cm.
    let start = (p.x - co * 0.08, p.y - s * 0.08);
    let out = c
        .apply_tip_path(v1::ApplyTipPathRequest {
            world_id: world.clone(),
            waypoints: vec![
                v1::TipWaypoint {
                    t: 0.0,
                    x: start.0,
                    y: start.1,
                },
                v1::TipWaypoint {
                    t: 0.8,
                    x: start.0 + co * 0.04,
                    y: start.1 + s * 0.04,
                },
            ],
            object_id: "far".into(),
            height: None,
        })
        .await
        .expect("tip path applied")
        .into_inner();
    let d = out.displacement.unwrap();
    assert!((d.dx - 0.03).abs() < 0.006, "{d:?}");

    // Reset puts everything back; close forgets the world.
    let reset = c
        .reset_world(v1::ResetWorldRequest {
            world_id: world.clone(),
            scene: None,
            seed: None,
        })
        .await
        .unwrap()
        .into_inner();
    assert!((pose_of(&reset, "a").x - 0.3).abs() < 1e-3);
    c.close_world(v1::CloseWorldRequest {
        world_id: world.clone(),
    })
    .await
    .unwrap();
    let gone = c
        .observe(v1::ObserveRequest {
            ground_truth: false,
            world_id: world,
        })
        .await
        .unwrap_err();
    assert_eq!(gone.code(), Code::NotFound);
}

#[tokio::test]
async fn worlds_are_independent_and_reproducible() {
    let server = start_sim().await;
    let mut c = client(&server.url).await;
    let noisy = v1::SimSettings {
        position_noise: 0.002,
        angle_noise: 0.01,
        seed: 11,
        ..Default::default()
    };
    let mut worlds = Vec::new();
    for _ in 0..2 {
        let w = c
            .create_world(v1::CreateWorldRequest {
                scene: Some(scene(vec![boxed("a", 0.5, 0.4, 0.3, true)])),
                settings: Some(noisy),
            })
            .await
            .unwrap()
            .into_inner()
            .world_id;
        worlds.push(w);
    }
    assert_ne!(worlds[0], worlds[1], "each world has its own id");
    // Interleaved: the first world is pushed twice before the second is touched, so a shared
    // body set or noise stream would show in the second world's first push.
    let mut apply = async |w: &str| {
        c.apply_primitive(push(w, "a", v1::Primitive::PushNegY))
            .await
            .unwrap()
            .into_inner()
    };
    let first = apply(&worlds[0]).await;
    let second = apply(&worlds[0]).await;
    let other = apply(&worlds[1]).await;
    assert_eq!(
        first.displacement, other.displacement,
        "same seed, same outcome"
    );
    assert_eq!(first.observation, other.observation);
    assert_ne!(
        second.observation, other.observation,
        "the first world moved on alone"
    );
}

#[tokio::test]
async fn bad_input_is_refused_naming_the_field() {
    let server = start_sim().await;
    let mut c = client(&server.url).await;

    let mut nan = scene(vec![boxed("a", 0.3, 0.4, 0.0, true)]);
    nan.objects[0].pose.as_mut().unwrap().x = f64::NAN;
    let e = c
        .create_world(v1::CreateWorldRequest {
            scene: Some(nan),
            settings: None,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(
        e.message().starts_with("scene.objects[0].pose.x"),
        "{}",
        e.message()
    );

    let mut bad_box = scene(vec![boxed("a", 0.3, 0.4, 0.0, true)]);
    if let Some(v1::shape::Kind::Box(b)) = bad_box.objects[0]
        .shape
        .as_mut()
        .and_then(|s| s.kind.as_mut())
    {
        b.length = -1.0;
    }
    let e = c
        .create_world(v1::CreateWorldRequest {
            scene: Some(bad_box),
            settings: None,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert_eq!(
        e.message(),
        "scene.objects[0].shape.box.length: must be positive, got -1"
    );

    let world = create(
        &mut c,
        scene(vec![
            boxed("a", 0.3, 0.4, 0.0, true),
            boxed("wall", 0.7, 0.4, 0.0, false),
        ]),
    )
    .await;

    let e = c
        .apply_primitive(push(&world, "ghost", v1::Primitive::PushPosX))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().starts_with("object_id"), "{}", e.message());

    let e = c
        .apply_primitive(push(&world, "wall", v1::Primitive::PushPosX))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("fixed obstacle"), "{}", e.message());

    let e = c
        .apply_primitive(push(&world, "a", v1::Primitive::Unspecified))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().starts_with("primitive"), "{}", e.message());

    let mut far = push(&world, "a", v1::Primitive::PushPosX);
    far.distance = Some(f64::NAN);
    let e = c.apply_primitive(far).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().starts_with("distance"), "{}", e.message());

    let e = c
        .apply_tip_path(v1::ApplyTipPathRequest {
            world_id: world.clone(),
            waypoints: vec![v1::TipWaypoint {
                t: 0.0,
                x: f64::INFINITY,
                y: 0.0,
            }],
            object_id: String::new(),
            height: None,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().starts_with("waypoints[0].x"), "{}", e.message());

    // An unknown world is NOT_FOUND (the id is well-formed; the world does not exist).
    let e = c
        .apply_primitive(push("world-999", "a", v1::Primitive::PushPosX))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound);

    // Pushed off the table: the object is reported off, then further pushes are refused.
    let edge = create(&mut c, scene(vec![boxed("a", 0.95, 0.4, 0.0, true)])).await;
    let mut over = push(&edge, "a", v1::Primitive::PushPosX);
    over.distance = Some(0.15);
    let out = c.apply_primitive(over.clone()).await.unwrap().into_inner();
    assert!(!out.observation.unwrap().objects[0].on_table);
    let e = c.apply_primitive(over).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition);
}

#[tokio::test]
async fn a_push_of_distance_d_moves_the_object_about_d() {
    // The loop executes a step of fraction f as a push of f × the push distance, and the plan
    // predicts mean × f: that holds only if the bridge moves an object about as far as told.
    let server = start_sim().await;
    let mut c = client(&server.url).await;
    let mut moved = Vec::new();
    for d in [0.01, 0.025, 0.05] {
        let w = c
            .create_world(v1::CreateWorldRequest {
                scene: Some(scene(vec![boxed("a", 0.4, 0.4, 0.0, true)])),
                settings: Some(v1::SimSettings {
                    seed: 2,
                    ..Default::default()
                }),
            })
            .await
            .unwrap()
            .into_inner()
            .world_id;
        let out = c
            .apply_primitive(v1::ApplyPrimitiveRequest {
                distance: Some(d),
                ..push(&w, "a", v1::Primitive::PushPosX)
            })
            .await
            .unwrap()
            .into_inner();
        let dx = out.displacement.expect("displacement").dx;
        assert!(
            (dx - d).abs() < 0.2 * d + 0.002,
            "a {d} m push moved the box {dx} m"
        );
        moved.push(dx);
    }
    assert!(moved.windows(2).all(|w| w[1] > w[0]), "{moved:?}");
}

#[tokio::test]
async fn a_self_crossing_or_tiny_outline_is_refused_naming_the_field() {
    let server = start_sim().await;
    let mut c = client(&server.url).await;
    let polygon = |points: &[[f64; 2]]| {
        let mut o = boxed("a", 0.3, 0.4, 0.0, true);
        o.shape = Some(v1::Shape {
            kind: Some(v1::shape::Kind::Polygon(v1::Polygon {
                points: points.iter().map(|&[x, y]| v1::Point2 { x, y }).collect(),
            })),
        });
        scene(vec![o])
    };
    // A bow tie crosses itself; a 0.5 mm sliver is under the 1 mm the sim simulates.
    for bad in [
        polygon(&[[-0.05, -0.05], [0.05, 0.05], [0.05, -0.05], [-0.05, 0.05]]),
        polygon(&[[-0.05, 0.0], [0.05, 0.0], [0.05, 0.0005], [-0.05, 0.0005]]),
    ] {
        let e = c
            .create_world(v1::CreateWorldRequest {
                scene: Some(bad),
                settings: None,
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument);
        assert!(
            e.message()
                .starts_with("scene.objects[0].shape.polygon.points: "),
            "{}",
            e.message()
        );
    }
}
