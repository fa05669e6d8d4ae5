//! The operators' metrics over real servers: a planner and a bridge each with a metrics
//! listener on port 0, a few calls, `/metrics` scraped over plain HTTP and parsed, and every
//! counter moved by exactly the calls made; any other path is 404, and the port closes with
//! the service.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;
use taskspace_client::plan::connect;
use taskspace_proto::v1;
use taskspace_tests::plan_request;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tonic::Code;

/// A service on port 0 with its metrics on another port 0, until `stop` is sent or dropped.
struct Metered {
    url: String,
    metrics: SocketAddr,
    stop: oneshot::Sender<()>,
    serving: tokio::task::JoinHandle<()>,
}

/// Binds the two ports and runs `serve(grpc, metrics, shutdown)` in the background.
async fn metered<F, E>(
    serve: impl FnOnce(TcpListener, TcpListener, oneshot::Receiver<()>) -> F,
) -> Metered
where
    F: Future<Output = Result<(), E>> + Send + 'static,
    E: std::fmt::Debug,
{
    let grpc = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let metrics_port = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", grpc.local_addr().unwrap());
    let metrics = metrics_port.local_addr().unwrap();
    let (stop, stopped) = oneshot::channel();
    let running = serve(grpc, metrics_port, stopped);
    let serving = tokio::spawn(async move { running.await.expect("serves") });
    Metered {
        url,
        metrics,
        stop,
        serving,
    }
}

/// One HTTP/1.1 GET of `path`: the status, the content type and the body.
async fn get(addr: SocketAddr, path: &str) -> (u16, String, String) {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    let request = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    s.write_all(request.as_bytes()).await.unwrap();
    let mut raw = String::new();
    s.read_to_string(&mut raw).await.unwrap();
    let (head, body) = raw.split_once("\r\n\r\n").expect("a head and a body");
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    let content_type = head
        .lines()
        .find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.eq_ignore_ascii_case("content-type")
                .then(|| v.trim().to_string())
        })
        .unwrap_or_default();
    (status, content_type, body.to_string())
}

/// Every sample of an exposition, by name and its labels (sorted), e.g.
/// `("taskspace_pushes_total", [("outcome", "ok")])`.
type Samples = BTreeMap<(String, Vec<(String, String)>), f64>;

fn parse(text: &str) -> Samples {
    let mut out = Samples::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
    {
        let (series, value) = line.rsplit_once(' ').expect("a sample and its value");
        let (name, labels) = match series.split_once('{') {
            Some((n, rest)) => (n, rest.trim_end_matches('}')),
            None => (series, ""),
        };
        let mut labels: Vec<(String, String)> = labels
            .split(',')
            .filter(|l| !l.is_empty())
            .map(|l| {
                let (k, v) = l.split_once('=').expect("label=value");
                (k.to_string(), v.trim_matches('"').to_string())
            })
            .collect();
        labels.sort();
        out.insert((name.to_string(), labels), value.parse().expect("a number"));
    }
    out
}

/// The sample `name{labels}`, 0 when absent (a series appears with its first count).
fn value(s: &Samples, name: &str, labels: &[(&str, &str)]) -> f64 {
    let mut l: Vec<(String, String)> = labels
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    l.sort();
    s.get(&(name.to_string(), l)).copied().unwrap_or(0.0)
}

/// `/metrics`, as text and parsed. A call is counted before its client sees its answer end,
/// so what a test's calls did is all there once they returned.
async fn scrape(addr: SocketAddr) -> (String, Samples) {
    let (status, content_type, body) = get(addr, "/metrics").await;
    assert_eq!(status, 200, "{body}");
    assert!(
        content_type.starts_with("application/openmetrics-text"),
        "{content_type}"
    );
    let samples = parse(&body);
    (body, samples)
}

fn calls(s: &Samples, service: &str, method: &str, code: &str) -> f64 {
    let labels = [("service", service), ("method", method), ("code", code)];
    value(s, "taskspace_requests_total", &labels)
}

/// Every call counted, over all series.
fn all_calls(s: &Samples) -> f64 {
    s.iter()
        .filter(|((n, _), _)| n == "taskspace_requests_total")
        .map(|(_, v)| v)
        .sum()
}

async fn health_check(url: &str, service: &str) {
    let channel = tonic::transport::Endpoint::from_shared(url.to_string())
        .unwrap()
        .connect()
        .await
        .unwrap();
    tonic_health::pb::health_client::HealthClient::new(channel)
        .check(tonic_health::pb::HealthCheckRequest {
            service: service.into(),
        })
        .await
        .unwrap();
}

const PLANNER: &str = "taskspace.v1.Planner";

#[tokio::test]
async fn the_planners_metrics_count_exactly_the_calls_made() {
    let limits = taskspace_server::Limits {
        max_jobs: 1,
        ..Default::default()
    };
    let service = taskspace_server::PlannerService::new(limits);
    let serving = service.clone();
    let server = metered(|grpc, metrics, stop| {
        taskspace_server::serve_with_metrics(
            grpc,
            Some(metrics),
            serving,
            Default::default(),
            Default::default(),
            async {
                let _ = stop.await;
            },
        )
    })
    .await;
    let (_, before) = scrape(server.metrics).await;
    assert_eq!(all_calls(&before), 0.0, "nothing counted before a call");
    let mut client = connect(&server.url).await.unwrap();
    // Runs out its budget: the one planning slot is busy meanwhile.
    let long = plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 800,
            ..Default::default()
        },
    );
    let mut stream = client.plan(long.clone()).await.unwrap().into_inner();
    let busy = client.plan(long).await.expect_err("the slot is busy");
    assert_eq!(busy.code(), Code::ResourceExhausted);
    let mut finished = None;
    while let Some(u) = stream.message().await.unwrap() {
        if let Some(v1::plan_update::Update::Finished(f)) = u.update {
            finished = Some(f);
        }
    }
    let finished = finished.expect("a PlanFinished");
    let invalid = client
        .plan(v1::PlanRequest::default())
        .await
        .expect_err("no scene");
    assert_eq!(invalid.code(), Code::InvalidArgument);
    health_check(&server.url, PLANNER).await;

    // The plan's stream closes once tonic has sent its end (after the client saw it).
    let closed = service.wait_until(|s| s.metrics().active_streams() == 0);
    taskspace_tests::within(30, "the plan's stream closes", closed).await;
    let (text, s) = scrape(server.metrics).await;
    assert_eq!(calls(&s, PLANNER, "Plan", "OK"), 1.0, "{text}");
    assert_eq!(calls(&s, PLANNER, "Plan", "RESOURCE_EXHAUSTED"), 1.0);
    assert_eq!(calls(&s, PLANNER, "Plan", "INVALID_ARGUMENT"), 1.0);
    assert_eq!(calls(&s, "grpc.health.v1.Health", "Check", "OK"), 1.0);
    assert_eq!(all_calls(&s), 4.0, "{text}");
    let slots = [("reason", "slots")];
    assert_eq!(value(&s, "taskspace_admission_refusals_total", &slots), 1.0);
    assert_eq!(value(&s, "taskspace_active_streams", &[]), 0.0);
    // Only the admitted plan ran, and its nodes are the ones it reported.
    assert_eq!(value(&s, "taskspace_plan_duration_seconds_count", &[]), 1.0);
    assert_eq!(value(&s, "taskspace_first_plan_seconds_count", &[]), 1.0);
    assert_eq!(value(&s, "taskspace_plan_nodes_per_second_count", &[]), 1.0);
    assert!(finished.nodes > 0);
    assert_eq!(
        value(&s, "taskspace_plan_nodes_total", &[]),
        finished.nodes as f64
    );
    let run = value(&s, "taskspace_plan_duration_seconds_sum", &[]);
    assert!(
        (0.8..60.0).contains(&run),
        "the plan ran its budget: {run} s"
    );
    for name in [
        "taskspace_requests",
        "taskspace_plan_duration_seconds",
        "taskspace_first_plan_seconds",
        "taskspace_active_streams",
        "taskspace_admission_refusals",
        "taskspace_plan_nodes",
        "taskspace_plan_nodes_per_second",
    ] {
        assert!(text.contains(&format!("# HELP {name} ")), "{name}: {text}");
    }
    let first_ms = [("le", "0.001")];
    assert!(value(&s, "taskspace_first_plan_seconds_bucket", &first_ms) <= 1.0);
    let (status, _, _) = get(server.metrics, "/").await;
    assert_eq!(status, 404);
    let (status, _, _) = get(server.metrics, "/metrics/more").await;
    assert_eq!(status, 404);
}

const BRIDGE: &str = "taskspace.v1.Bridge";

fn one_disk() -> v1::CreateWorldRequest {
    let d = taskspace_proto::fixtures::disk("d", 0.03, 0.5, 0.4);
    v1::CreateWorldRequest {
        scene: Some(taskspace_proto::fixtures::scene(1.0, 0.8, vec![d])),
        settings: None,
    }
}

fn push(world: &str, object: &str) -> v1::ApplyPrimitiveRequest {
    v1::ApplyPrimitiveRequest {
        world_id: world.into(),
        object_id: object.into(),
        primitive: v1::Primitive::PushPosX as i32,
        distance: None,
    }
}

#[tokio::test]
async fn the_bridges_metrics_count_exactly_the_calls_made_and_close_with_it() {
    let server = metered(|grpc, metrics, stop| {
        taskspace_sim::serve_with_metrics(
            grpc,
            Some(metrics),
            Default::default(),
            Default::default(),
            Default::default(),
            async {
                let _ = stop.await;
            },
        )
    })
    .await;
    let mut c = v1::bridge_client::BridgeClient::connect(server.url.clone())
        .await
        .unwrap();
    let world = c
        .create_world(one_disk())
        .await
        .unwrap()
        .into_inner()
        .world_id;
    c.apply_primitive(push(&world, "d")).await.unwrap();
    let unknown = c.apply_primitive(push(&world, "nobody")).await.unwrap_err();
    assert_eq!(unknown.code(), Code::InvalidArgument);
    let gone = c.apply_primitive(push("world-0", "d")).await.unwrap_err();
    assert_eq!(gone.code(), Code::NotFound);
    let (_, s) = scrape(server.metrics).await;
    assert_eq!(value(&s, "taskspace_open_worlds", &[]), 1.0);
    c.close_world(v1::CloseWorldRequest { world_id: world })
        .await
        .unwrap();

    let (text, s) = scrape(server.metrics).await;
    assert_eq!(calls(&s, BRIDGE, "CreateWorld", "OK"), 1.0, "{text}");
    assert_eq!(calls(&s, BRIDGE, "ApplyPrimitive", "OK"), 1.0);
    assert_eq!(calls(&s, BRIDGE, "ApplyPrimitive", "INVALID_ARGUMENT"), 1.0);
    assert_eq!(calls(&s, BRIDGE, "ApplyPrimitive", "NOT_FOUND"), 1.0);
    assert_eq!(calls(&s, BRIDGE, "CloseWorld", "OK"), 1.0);
    assert_eq!(all_calls(&s), 5.0, "{text}");
    let pushes = |outcome| value(&s, "taskspace_pushes_total", &[("outcome", outcome)]);
    assert_eq!((pushes("ok"), pushes("refused")), (1.0, 2.0), "{text}");
    assert_eq!(value(&s, "taskspace_open_worlds", &[]), 0.0);
    assert_eq!(value(&s, "taskspace_worlds_created_total", &[]), 1.0);
    assert_eq!(value(&s, "taskspace_worlds_closed_total", &[]), 1.0);
    assert_eq!(value(&s, "taskspace_worlds_expired_total", &[]), 0.0);
    let (status, _, body) = get(server.metrics, "/healthz").await;
    assert_eq!(status, 404, "{body}");

    // The metrics port closes with the service, on the same signal.
    let Metered {
        stop,
        serving,
        metrics,
        ..
    } = server;
    drop(stop);
    tokio::time::timeout(Duration::from_secs(10), serving)
        .await
        .expect("the service stops")
        .unwrap();
    assert!(tokio::net::TcpStream::connect(metrics).await.is_err());
}
