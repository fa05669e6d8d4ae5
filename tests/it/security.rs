//! Security over real gRPC: the bearer token on the Planner and the Bridge (missing or wrong →
//! UNAUTHENTICATED, right → works, health open to probes), and TLS with a certificate made in
//! the test by rcgen (a test CA signing a leaf for 127.0.0.1 and localhost).

use taskspace_client::plan::{ClientSecurity, connect_bridge, connect_with};
use taskspace_proto::v1;
use taskspace_server::{Limits, PlannerService, Security};
use taskspace_tests::{plan_request, start_planner_with, start_sim_with};
use tonic::Code;

fn quick() -> v1::PlanRequest {
    plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms: 50,
            ..Default::default()
        },
    )
}

fn with_token(token: &str) -> Security {
    Security {
        token: Some(token.into()),
        ..Default::default()
    }
}

fn client_token(token: Option<&str>, ca: Option<&[u8]>) -> ClientSecurity {
    ClientSecurity {
        token: token.map(Into::into),
        tls_ca: ca.map(<[u8]>::to_vec),
    }
}

async fn health(url: &str, ca: Option<&[u8]>, service: &str) -> i32 {
    let channel = taskspace_client::plan::channel(url, &client_token(None, ca))
        .await
        .unwrap();
    tonic_health::pb::health_client::HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest {
            service: service.into(),
        })
        .await
        .expect("health answers without a token")
        .into_inner()
        .status
}

const SERVING: i32 = tonic_health::pb::health_check_response::ServingStatus::Serving as i32;

/// Plans `quick()` to the end; the final message's status.
async fn plan_ok(client: &mut v1::planner_client::PlannerClient<taskspace_client::plan::Conn>) {
    let mut stream = client
        .plan(quick())
        .await
        .expect("plan accepted")
        .into_inner();
    let mut finished = false;
    while let Some(u) = stream.message().await.expect("stream") {
        finished |= matches!(u.update, Some(v1::plan_update::Update::Finished(_)));
    }
    assert!(finished, "the stream ends with a final message");
}

#[tokio::test]
async fn the_planner_needs_the_right_token() {
    let server =
        start_planner_with(PlannerService::new(Limits::default()), with_token("s3cret")).await;
    for (given, why) in [(None, "missing"), (Some("nope"), "wrong")] {
        let mut c = connect_with(&server.url, &client_token(given, None))
            .await
            .unwrap();
        let e = c.plan(quick()).await.expect_err(why);
        assert_eq!(e.code(), Code::Unauthenticated, "{why}: {e:?}");
        assert!(e.message().starts_with("authorization"), "{why}: {e:?}");
        let e = c
            .evaluate(v1::EvaluateRequest {
                scene: quick().scene,
                objective: quick().objective,
            })
            .await
            .expect_err(why);
        assert_eq!(e.code(), Code::Unauthenticated, "evaluate, {why}");
    }
    assert_eq!(
        health(&server.url, None, "taskspace.v1.Planner").await,
        SERVING
    );
    let mut c = connect_with(&server.url, &client_token(Some("s3cret"), None))
        .await
        .unwrap();
    plan_ok(&mut c).await;
}

#[tokio::test]
async fn the_bridge_needs_the_right_token() {
    let server = start_sim_with(Default::default(), with_token("bridge-token")).await;
    let create = || v1::CreateWorldRequest {
        scene: quick().scene,
        settings: None,
    };
    for (given, why) in [(None, "missing"), (Some("bridge-tokeN"), "wrong")] {
        let mut c = connect_bridge(&server.url, &client_token(given, None))
            .await
            .unwrap();
        let e = c.create_world(create()).await.expect_err(why);
        assert_eq!(e.code(), Code::Unauthenticated, "{why}: {e:?}");
        let e = c
            .observe(v1::ObserveRequest {
                ground_truth: false,
                world_id: "world-1".into(),
            })
            .await
            .expect_err(why);
        assert_eq!(e.code(), Code::Unauthenticated, "observe, {why}: {e:?}");
    }
    assert_eq!(
        health(&server.url, None, taskspace_sim::SERVICE_NAME).await,
        SERVING
    );
    let mut c = connect_bridge(&server.url, &client_token(Some("bridge-token"), None))
        .await
        .unwrap();
    let world = c
        .create_world(create())
        .await
        .unwrap()
        .into_inner()
        .world_id;
    c.observe(v1::ObserveRequest {
        ground_truth: false,
        world_id: world,
    })
    .await
    .expect("observes with the token");
}

/// A test CA and a leaf certificate it signed for 127.0.0.1 and localhost: (CA PEM, server).
fn test_pki() -> (String, taskspace_serving::security::TlsPem) {
    use rcgen::{BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair};
    let mut ca_params = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(DnType::CommonName, "taskspace test CA");
    let ca = CertifiedIssuer::self_signed(ca_params, KeyPair::generate().unwrap()).unwrap();
    let key = KeyPair::generate().unwrap();
    let leaf = CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()])
        .unwrap()
        .signed_by(&key, &ca)
        .unwrap();
    (
        ca.pem(),
        taskspace_serving::security::TlsPem {
            cert: leaf.pem().into_bytes(),
            key: key.serialize_pem().into_bytes(),
        },
    )
}

#[tokio::test]
async fn both_servers_speak_tls_with_a_token() {
    let (ca, identity) = test_pki();
    let security = Security {
        tls: Some(identity),
        token: Some("tls-token".into()),
    };
    let planner =
        start_planner_with(PlannerService::new(Limits::default()), security.clone()).await;
    let sim = start_sim_with(Default::default(), security).await;
    assert!(planner.url.starts_with("https://"));
    // Without the CA the client refuses to start; a plaintext client cannot talk to it.
    assert!(
        connect_with(&planner.url, &client_token(Some("tls-token"), None))
            .await
            .is_err()
    );
    let plain = planner.url.replacen("https://", "http://", 1);
    if let Ok(mut c) = connect_with(&plain, &client_token(Some("tls-token"), None)).await {
        c.plan(quick())
            .await
            .expect_err("plaintext to a TLS port fails");
    }
    // A certificate from another CA is not trusted.
    let (other_ca, _) = test_pki();
    let untrusted = connect_with(
        &planner.url,
        &client_token(Some("tls-token"), Some(other_ca.as_bytes())),
    )
    .await;
    if let Ok(mut c) = untrusted {
        c.plan(quick())
            .await
            .expect_err("an untrusted certificate fails");
    }
    // With the CA: health is open, the token still counts, and planning works.
    assert_eq!(
        health(&planner.url, Some(ca.as_bytes()), "taskspace.v1.Planner").await,
        SERVING
    );
    let mut c = connect_with(&planner.url, &client_token(None, Some(ca.as_bytes())))
        .await
        .unwrap();
    assert_eq!(
        c.plan(quick()).await.unwrap_err().code(),
        Code::Unauthenticated
    );
    let mut c = connect_with(
        &planner.url,
        &client_token(Some("tls-token"), Some(ca.as_bytes())),
    )
    .await
    .unwrap();
    plan_ok(&mut c).await;
    let mut b = connect_bridge(
        &sim.url,
        &client_token(Some("tls-token"), Some(ca.as_bytes())),
    )
    .await
    .unwrap();
    b.create_world(v1::CreateWorldRequest {
        scene: quick().scene,
        settings: None,
    })
    .await
    .expect("a world over TLS");
}
