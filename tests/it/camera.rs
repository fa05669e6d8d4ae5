//! The bridge's overhead camera over gRPC: a real sim on port 0 renders the table
//! (`Bridge.Capture`), perception reads it back to the sim's true poses (`Observe` with
//! `ground_truth`), and bad camera input is refused naming the field.

use taskspace_perception::{Known, Seen, perceive};
use taskspace_proto::v1::{self, bridge_client::BridgeClient};
use taskspace_tests::start_sim;
use tonic::Code;
use tonic::transport::Channel;

fn object(id: &str, class: &str, shape: v1::shape::Kind, x: f64, y: f64, theta: f64) -> v1::Object {
    v1::Object {
        id: id.into(),
        class_name: class.into(),
        shape: Some(v1::Shape { kind: Some(shape) }),
        pose: Some(v1::Pose2 { x, y, theta }),
        movable: true,
        physics: None,
    }
}

fn scene() -> v1::Scene {
    v1::Scene {
        table: Some(v1::Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 0.6,
        }),
        objects: vec![
            object(
                "book",
                "book",
                v1::shape::Kind::Box(v1::Box {
                    length: 0.24,
                    width: 0.16,
                }),
                0.3,
                0.3,
                0.4,
            ),
            object(
                "plate",
                "plate",
                v1::shape::Kind::Disk(v1::Disk { radius: 0.1 }),
                0.7,
                0.3,
                0.0,
            ),
        ],
    }
}

async fn world(
    c: &mut BridgeClient<Channel>,
    settings: Option<v1::SimSettings>,
) -> Result<String, tonic::Status> {
    Ok(c.create_world(v1::CreateWorldRequest {
        scene: Some(scene()),
        settings,
    })
    .await?
    .into_inner()
    .world_id)
}

fn known() -> Vec<Known> {
    vec![
        Known {
            id: "book".into(),
            class: "book".into(),
            shape: taskspace_domain::Shape::Box {
                length: 0.24,
                width: 0.16,
            },
            prior: taskspace_domain::Pose::new(0.3, 0.3, 0.4),
            movable: true,
        },
        Known {
            id: "plate".into(),
            class: "plate".into(),
            shape: taskspace_domain::Shape::Disk { radius: 0.1 },
            prior: taskspace_domain::Pose::new(0.7, 0.3, 0.0),
            movable: true,
        },
    ]
}

#[tokio::test]
async fn the_camera_s_picture_reads_back_to_the_true_poses_after_a_push() {
    let server = start_sim().await;
    let mut c = BridgeClient::connect(server.url.clone()).await.unwrap();
    let id = world(&mut c, None).await.unwrap();
    c.apply_primitive(v1::ApplyPrimitiveRequest {
        world_id: id.clone(),
        object_id: "book".into(),
        primitive: v1::Primitive::RotPos as i32,
        distance: None,
    })
    .await
    .unwrap();
    let wire = c
        .capture(v1::CaptureRequest {
            world_id: id.clone(),
            pixel_size: None,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (wire.width, wire.height, wire.pixel_size),
        (500, 300, 0.002)
    );
    assert!(wire.sim_time_s > 0.0);
    let frame = taskspace_proto::frame::frame_from(wire).unwrap();
    let truth = c
        .observe(v1::ObserveRequest {
            world_id: id.clone(),
            ground_truth: true,
        })
        .await
        .unwrap()
        .into_inner();
    let read = perceive(&frame, &known()).unwrap();
    for (o, t) in read.objects.iter().zip(&truth.objects) {
        let t = t.pose.unwrap();
        let Seen::At(p) = o.seen else {
            panic!("{} not read: {:?}", o.id, o.seen)
        };
        assert!(
            (p.x - t.x).hypot(p.y - t.y) < 0.002,
            "{}: {p:?} vs {t:?}",
            o.id
        );
        if o.id == "book" {
            assert!(
                (p.theta - t.theta).abs() < 1f64.to_radians(),
                "the pushed book turned to {} and was read at {}",
                t.theta,
                p.theta
            );
            assert!((t.theta - 0.4).abs() > 0.02, "rot+ turned the book");
        }
    }
}

#[tokio::test]
async fn ground_truth_has_no_noise_and_the_observation_has() {
    let server = start_sim().await;
    let mut c = BridgeClient::connect(server.url.clone()).await.unwrap();
    let noisy = v1::SimSettings {
        position_noise: 0.01,
        seed: 3,
        ..Default::default()
    };
    let id = world(&mut c, Some(noisy)).await.unwrap();
    let ask = |ground_truth| v1::ObserveRequest {
        world_id: id.clone(),
        ground_truth,
    };
    let a = c.observe(ask(true)).await.unwrap().into_inner();
    let b = c.observe(ask(true)).await.unwrap().into_inner();
    assert_eq!(a, b, "the truth does not change while nothing moves");
    let seen = c.observe(ask(false)).await.unwrap().into_inner();
    let off = (seen.objects[0].pose.unwrap().x - a.objects[0].pose.unwrap().x).abs();
    assert!(off > 1e-6, "the observation carries the 1 cm noise");
    assert!((a.objects[1].pose.unwrap().x - 0.7).abs() < 0.002);
}

#[tokio::test]
async fn bad_camera_input_is_refused_naming_the_field() {
    let server = start_sim().await;
    let mut c = BridgeClient::connect(server.url.clone()).await.unwrap();
    let id = world(&mut c, None).await.unwrap();
    for (pixel, why) in [
        (0.0, "within"),
        (f64::NAN, "within"),
        (0.5, "within"),
        (0.0001, "within"),
    ] {
        let e = c
            .capture(v1::CaptureRequest {
                world_id: id.clone(),
                pixel_size: Some(pixel),
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{pixel}: {e:?}");
        assert!(
            e.message().contains("pixel_size") && e.message().contains(why),
            "{e:?}"
        );
    }
    let e = c
        .capture(v1::CaptureRequest {
            world_id: "world-00000000000000000000000000000000".into(),
            pixel_size: None,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::NotFound, "{e:?}");
    let noisy_camera = v1::SimSettings {
        camera: Some(v1::CameraSettings {
            noise: Some(-1.0),
            ..Default::default()
        }),
        ..Default::default()
    };
    let e = world(&mut c, Some(noisy_camera)).await.unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("settings.camera.noise"), "{e:?}");
    let mut glowing = scene();
    glowing.objects[0].physics = Some(v1::Physics {
        mass: 0.3,
        friction: 0.4,
        brightness: Some(300.0),
    });
    let e = c
        .create_world(v1::CreateWorldRequest {
            scene: Some(glowing),
            settings: None,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(
        e.message().contains("objects[0].physics.brightness"),
        "{e:?}"
    );
}
