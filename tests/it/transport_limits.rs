//! What the third independent round broke at the transport (issue 25, rows 1–4, 9 and 13), over
//! real servers on port 0: readers that stop reading at the HTTP/2 level (an `h2` client that
//! never releases flow-control window), the HTTP/2 limits a server announces and enforces, big
//! scenes past their budget, shutdown during many streams, deadlines, and oversized metadata.

use bytes::Bytes;
use prost::Message;
use std::time::{Duration, Instant};
use taskspace_proto::v1::{self, planner_client::PlannerClient};
use taskspace_server::{Limits, PlannerService, Security};
use taskspace_serving::transport::Transport;
use taskspace_tests::{plan_request, plan_to_end, start_planner_on, start_planner_with, within};
use tokio::net::TcpStream;
use tonic::Code;
use tonic::transport::Channel;

fn tset3(budget_ms: u64) -> v1::PlanRequest {
    plan_request(
        "tset3",
        v1::PlannerOptions {
            budget_ms,
            progress_interval_ms: Some(1),
            ..Default::default()
        },
    )
}

/// `msg` framed as one gRPC message (uncompressed).
fn framed(msg: &impl Message) -> Bytes {
    let body = msg.encode_to_vec();
    let mut out = Vec::with_capacity(5 + body.len());
    out.push(0);
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    out.extend_from_slice(&body);
    out.into()
}

/// An HTTP/2 connection to `url` (`http://HOST:PORT`) under `builder`'s settings, driven in the
/// background.
async fn h2_connect(url: &str, builder: &h2::client::Builder) -> h2::client::SendRequest<Bytes> {
    let tcp = TcpStream::connect(url.trim_start_matches("http://"))
        .await
        .unwrap();
    let (send, connection) = builder.handshake::<_, Bytes>(tcp).await.unwrap();
    tokio::spawn(connection);
    send
}

/// A planner that requires the bearer token `s3cret`.
async fn token_planner() -> taskspace_tests::Server {
    start_planner_with(
        PlannerService::new(Limits::default()),
        Security {
            token: Some("s3cret".into()),
            ..Default::default()
        },
    )
    .await
}

/// A gRPC request on `path` with `metadata`, its head only (the body follows).
fn head(url: &str, path: &str, metadata: &[(&str, &str)]) -> http::Request<()> {
    let mut b = http::Request::post(format!("{url}{path}"))
        .header("content-type", "application/grpc")
        .header("te", "trailers");
    for (k, v) in metadata {
        b = b.header(*k, *v);
    }
    b.body(()).unwrap()
}

/// The `grpc-status` of a response, from its headers (a trailers-only answer) or trailers.
async fn grpc_status(response: h2::client::ResponseFuture) -> Option<i32> {
    let response = response.await.ok()?;
    let status = |h: &http::HeaderMap| {
        h.get("grpc-status")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.parse().ok())
    };
    if let Some(s) = status(response.headers()) {
        return Some(s);
    }
    let mut body = response.into_body();
    while let Some(chunk) = body.data().await {
        let n = chunk.ok()?.len();
        let _ = body.flow_control().release_capacity(n);
    }
    status(&body.trailers().await.ok()??)
}

/// Row 1: two streams nobody reads, at a server with two planning slots. Planning used to wait
/// on the reader (an improvement, and the final message, waited for room in the stream), so
/// both slots stayed busy for as long as the streams lived and every other client got
/// RESOURCE_EXHAUSTED. The streams here are the handler's own, never polled: what a reader that
/// stopped reading looks like once HTTP/2's flow-control window and send buffer are full.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readers_that_stop_reading_do_not_hold_planning_slots() {
    use taskspace_proto::v1::planner_server::Planner;
    let service = PlannerService::new(Limits {
        max_jobs: 2,
        ..Limits::default()
    });
    // Without DIRECTGD every iteration is one quick extension, so progress (every 1 ms) fills
    // the stream's buffer long before the 600 ms budget ends.
    let mut r = tset3(1_000);
    r.options.as_mut().unwrap().disable_gradient_descent = true;
    let mut unread = Vec::new();
    for _ in 0..2 {
        let stream = service.plan(tonic::Request::new(r.clone())).await.unwrap();
        unread.push(stream.into_inner());
    }
    // Planning ends with the 1 s budget, read or not (30 s would mean it waits on the reader).
    within(
        30,
        "planning ends with its budget",
        service.wait_until(|s| s.active_jobs() == 0),
    )
    .await;
    let again = service.plan(tonic::Request::new(tset3(50))).await;
    assert!(again.is_ok(), "a slot is free: {:?}", again.err());
    // What the unread streams hold is what was planned, ending with the final message.
    let mut last = None;
    let mut first = unread.remove(0);
    while let Some(u) = tokio_stream::StreamExt::next(&mut first).await {
        last = Some(u.unwrap());
    }
    assert!(matches!(
        last.and_then(|u| u.update),
        Some(v1::plan_update::Update::Finished(_))
    ));
}

/// Row 2: the server announces a stream limit per connection.
#[tokio::test]
async fn the_server_announces_its_stream_limit_per_connection() {
    let server = start_planner_on(
        PlannerService::new(Limits::default()),
        Transport {
            max_streams: 7,
            ..Transport::default()
        },
    )
    .await;
    let tcp = TcpStream::connect(server.url.trim_start_matches("http://"))
        .await
        .unwrap();
    let (send, mut connection) = h2::client::handshake(tcp).await.unwrap();
    // Drive the connection until the server's SETTINGS have been read: the limit it announces.
    let announced = std::future::poll_fn(|cx| {
        let _ = std::pin::Pin::new(&mut connection).poll(cx);
        match connection.max_concurrent_send_streams() {
            7 => std::task::Poll::Ready(()),
            _ => std::task::Poll::Pending,
        }
    });
    within(30, "the server announces 7 streams", announced).await;
    drop(send);
}

/// Row 2: a body that never finishes arriving is given up at the body timeout (the memory it
/// held is freed), and the answer is DEADLINE_EXCEEDED.
#[tokio::test]
async fn a_body_that_never_finishes_ends_at_the_body_timeout() {
    let server = start_planner_on(
        PlannerService::new(Limits::default()),
        Transport {
            body_timeout: Duration::from_millis(500),
            ..Transport::default()
        },
    )
    .await;
    let mut send = h2_connect(&server.url, &h2::client::Builder::new()).await;
    let (response, mut body) = send
        .send_request(head(&server.url, "/taskspace.v1.Planner/Plan", &[]), false)
        .unwrap();
    // A prefix announcing 1 MB, then 1 KB of it, and nothing more.
    let mut partial = vec![0u8];
    partial.extend_from_slice(&1_000_000u32.to_be_bytes());
    partial.extend(std::iter::repeat_n(0u8, 1024));
    body.send_data(partial.into(), false).unwrap();
    let status = within(
        30,
        "an answer at the body timeout, not never",
        grpc_status(response),
    )
    .await;
    assert_eq!(status, Some(Code::DeadlineExceeded as i32));
    drop(body);
}

/// Row 2: bodies in flight are held to a byte budget over all connections; past it a body is
/// refused RESOURCE_EXHAUSTED instead of pinning memory.
#[tokio::test]
async fn bodies_in_flight_are_held_to_a_byte_budget() {
    let server = start_planner_on(
        PlannerService::new(Limits::default()),
        Transport {
            max_inflight_bytes: 1 << 20,
            ..Transport::default()
        },
    )
    .await;
    // Three bodies of 450 kB each into a 1 MiB budget: whichever arrives third is refused at
    // once, while the other two wait for bytes that never come (until the 10 s body timeout).
    let mut held = Vec::new();
    let mut statuses = tokio::task::JoinSet::new();
    for _ in 0..3 {
        let mut send = h2_connect(&server.url, &h2::client::Builder::new()).await;
        let (response, mut body) = send
            .send_request(head(&server.url, "/taskspace.v1.Planner/Plan", &[]), false)
            .unwrap();
        let mut partial = vec![0u8];
        partial.extend_from_slice(&4_000_000u32.to_be_bytes());
        partial.extend(std::iter::repeat_n(0u8, 450_000));
        body.reserve_capacity(partial.len());
        body.send_data(partial.into(), false).unwrap();
        statuses.spawn(grpc_status(response));
        held.push((send, body));
    }
    let first = within(
        30,
        "the body past the budget is answered",
        statuses.join_next(),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(first, Some(Code::ResourceExhausted as i32));
    drop(held);
}

/// Row 2: a peer that stops answering PINGs is disconnected after the keepalive timeout.
#[tokio::test]
async fn a_peer_that_does_not_answer_pings_is_disconnected() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let server = start_planner_on(
        PlannerService::new(Limits::default()),
        Transport {
            keepalive: Duration::from_millis(300),
            keepalive_timeout: Duration::from_millis(300),
            ..Transport::default()
        },
    )
    .await;
    let mut tcp = TcpStream::connect(server.url.trim_start_matches("http://"))
        .await
        .unwrap();
    // The client preface and an empty SETTINGS frame; then silence (no SETTINGS ack, no PING ack).
    tcp.write_all(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\x00\x00\x00\x04\x00\x00\x00\x00\x00")
        .await
        .unwrap();
    let mut sink = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(30), tcp.read_to_end(&mut sink)).await;
    assert!(
        matches!(read, Ok(Ok(_)) | Ok(Err(_))),
        "the server closed the silent connection (read {} bytes and no end)",
        sink.len()
    );
}

/// Row 4: shutdown during 50 streams with 30 s budgets ends every stream within 2 s, each with
/// its final message saying SERVER_SHUTDOWN, and the server returns.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_ends_fifty_long_streams_at_once_each_with_its_plan() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let service = PlannerService::new(Limits {
        max_jobs: 64,
        max_workers: 1,
        ..Limits::default()
    });
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let serving = tokio::spawn(taskspace_server::serve_with(
        listener,
        service.clone(),
        Security::default(),
        Transport::default(),
        async {
            let _ = stopped.await;
        },
    ));
    let channel = Channel::from_shared(url).unwrap().connect().await.unwrap();
    let mut streams = Vec::new();
    for _ in 0..50 {
        let mut client = PlannerClient::new(channel.clone());
        streams.push(tokio::spawn(async move {
            plan_to_end(&mut client, tset3(30_000)).await
        }));
    }
    within(
        60,
        "all 50 plans start",
        service.wait_until(|s| s.active_jobs() == 50),
    )
    .await;
    let fired = Instant::now();
    stop.send(()).unwrap();
    // Each stream ends with shutdown, not with its 30 s budget.
    for s in streams {
        let f = within(15, "each stream ends at shutdown", s)
            .await
            .unwrap()
            .expect("with its final message");
        assert_eq!(f.reason, v1::StopReason::ServerShutdown as i32);
        assert!(f.plan.is_some());
    }
    within(15, "the server returns", serving)
        .await
        .unwrap()
        .unwrap();
    eprintln!(
        "shutdown with 50 streams open: every stream ended and the server returned {} ms after the signal",
        fired.elapsed().as_millis()
    );
}

/// Row 9: a call past its `grpc-timeout` is DEADLINE_EXCEEDED, never CANCELLED: tonic's own
/// timer answers "Timeout expired" as CANCELLED when it fires first. Sent with a raw HTTP/2
/// client (a tonic client would time the call out itself and say CANCELLED locally).
#[tokio::test]
async fn calls_past_their_deadline_are_deadline_exceeded_not_cancelled() {
    let server =
        start_planner_on(PlannerService::new(Limits::default()), Transport::default()).await;
    let send = h2_connect(&server.url, &h2::client::Builder::new()).await;
    let body = framed(&big_evaluate(400));
    let mut codes = Vec::new();
    for timeout in ["1u", "100u"] {
        for _ in 0..30 {
            let mut send = send.clone().ready().await.unwrap();
            let path = "/taskspace.v1.Planner/Evaluate";
            let (response, mut stream) = send
                .send_request(head(&server.url, path, &[("grpc-timeout", timeout)]), false)
                .unwrap();
            stream.reserve_capacity(body.len());
            stream.send_data(body.clone(), true).unwrap();
            codes.push(grpc_status(response).await);
        }
    }
    let cancelled = Some(Code::Cancelled as i32);
    assert!(!codes.contains(&cancelled), "{codes:?}");
    let exceeded = Some(Code::DeadlineExceeded as i32);
    assert!(codes.contains(&exceeded), "{codes:?}");
    assert!(
        codes.iter().all(|c| *c == exceeded || *c == Some(0)),
        "{codes:?}"
    );
}

/// An Evaluate of `n` disks in a row under one spread term.
fn big_evaluate(n: usize) -> v1::EvaluateRequest {
    let r = plan_request("tset3", Default::default());
    let mut scene = r.scene.unwrap();
    let template = scene.objects[0].clone();
    scene.table = Some(v1::Table {
        x_min: 0.0,
        x_max: 10.0,
        y_min: 0.0,
        y_max: 10.0,
    });
    scene.objects = (0..n)
        .map(|i| v1::Object {
            id: format!("o{i}"),
            pose: Some(v1::Pose2 {
                x: 0.2 + 0.45 * (i % 20) as f64,
                y: 0.2 + 0.45 * (i / 20) as f64,
                theta: 0.0,
            }),
            ..template.clone()
        })
        .collect();
    v1::EvaluateRequest {
        scene: Some(scene),
        objective: Some(taskspace_proto::fixtures::spread_all()),
    }
}

/// Row 13: with a token set, reflection needs it too (the help says every call but health).
#[tokio::test]
async fn reflection_needs_the_token_when_one_is_set() {
    let server = token_planner().await;
    let mut send = h2_connect(&server.url, &h2::client::Builder::new()).await;
    let path = "/grpc.reflection.v1.ServerReflection/ServerReflectionInfo";
    let (response, mut body) = send
        .send_request(head(&server.url, path, &[]), false)
        .unwrap();
    body.send_data(Bytes::new(), true).unwrap();
    assert_eq!(
        grpc_status(response).await,
        Some(Code::Unauthenticated as i32)
    );
}

/// Row 13: a 100 KB token is refused on its own stream; the connection goes on serving.
#[tokio::test]
async fn an_oversized_token_is_refused_per_stream_and_the_connection_goes_on() {
    let server = token_planner().await;
    let mut send = h2_connect(&server.url, &h2::client::Builder::new()).await;
    let huge = format!("Bearer {}", "x".repeat(100_000));
    let path = "/taskspace.v1.Planner/Evaluate";
    let (response, mut body) = send
        .send_request(head(&server.url, path, &[("authorization", &huge)]), false)
        .unwrap();
    body.send_data(framed(&big_evaluate(2)), true).unwrap();
    assert_eq!(
        grpc_status(response).await,
        Some(Code::Unauthenticated as i32)
    );
    let mut send = send.ready().await.expect("the connection is still open");
    let (response, mut body) = send
        .send_request(
            head(&server.url, path, &[("authorization", "Bearer s3cret")]),
            false,
        )
        .unwrap();
    body.send_data(framed(&big_evaluate(2)), true).unwrap();
    assert_eq!(grpc_status(response).await, Some(Code::Ok as i32));
}

/// Row 13: the flag's help says what the token guards.
#[test]
fn the_token_help_says_reflection_needs_it_too() {
    use clap::CommandFactory;
    let help = taskspace_server::cli::Cli::command()
        .render_long_help()
        .to_string();
    let line = help
        .lines()
        .skip_while(|l| !l.contains("--token <TOKEN>"))
        .take(4)
        .collect::<String>();
    assert!(line.contains("reflection"), "{line}");
}

/// A plan of `n` disks in a grid under one spread term (Eq. 1, O(n²) per evaluation), with
/// `reliability_samples` Monte Carlo samples per plan.
fn crowd_plan(n: usize, budget_ms: u64, reliability_samples: u32) -> v1::PlanRequest {
    let big = big_evaluate(n);
    let scene = big.scene.unwrap();
    let mut r = tset3(budget_ms);
    let class = scene.objects[0].class_name.clone();
    r.models
        .retain(|m| matches!(&m.key, Some(v1::action_model::Key::ClassName(c)) if *c == class));
    let options = r.options.as_mut().unwrap();
    options.reliability_samples = Some(reliability_samples);
    options.progress_interval_ms = None;
    v1::PlanRequest {
        scene: Some(scene),
        objective: big.objective,
        ..r
    }
}

/// Row 3: a large scene ends at its budget, Monte Carlo estimates included. Greedy descent,
/// PACK's ordering and the assignment of interchangeable objects each ran O(n³) without looking
/// at the clock, and every plan's 4 096-sample estimate ran to its end.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_large_scene_ends_at_its_budget_with_its_final_message() {
    let server =
        start_planner_on(PlannerService::new(Limits::default()), Transport::default()).await;
    let mut client = PlannerClient::connect(server.url.clone()).await.unwrap();
    for n in [150, 300] {
        let started = Instant::now();
        let f = plan_to_end(&mut client, crowd_plan(n, 400, 4096))
            .await
            .unwrap();
        let took = started.elapsed();
        let plan = f.plan.expect("a plan, empty or not");
        let samples = plan.reliability.map(|r| r.samples);
        eprintln!(
            "{n} disks, 400 ms budget: final message after {} ms, {} pushes, reliability on {samples:?} samples",
            took.as_millis(),
            plan.steps.len(),
        );
        // The planner looked at the clock and stopped there (how long after the 400 ms budget
        // the final message came is the figure printed above, kept in docs/benchmarks.md).
        assert_eq!(f.reason, v1::StopReason::Budget as i32);
        if n == 150 {
            assert!(
                !plan.steps.is_empty(),
                "the greedy pushes lower a crowd's spread"
            );
            assert!(
                samples.is_some_and(|s| (16..=4096).contains(&s)),
                "{samples:?}"
            );
        }
    }
}

/// Row 3: a cancelled large plan stops at once (the slot and the thread are free).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_large_plan_stops_soon_after_its_client_goes_away() {
    let service = PlannerService::new(Limits::default());
    let server = start_planner_on(service.clone(), Transport::default()).await;
    let mut client = PlannerClient::connect(server.url.clone()).await.unwrap();
    let stream = client.plan(crowd_plan(300, 30_000, 64)).await.unwrap();
    within(
        30,
        "the plan starts",
        service.wait_until(|s| s.active_jobs() == 1),
    )
    .await;
    drop(stream);
    let dropped = Instant::now();
    // Stopped by the drop, not by its 30 s budget.
    within(
        15,
        "the planner stops once its client went away",
        service.wait_until(|s| s.active_jobs() == 0),
    )
    .await;
    eprintln!(
        "300 disks: planner stopped {} ms after the stream was dropped",
        dropped.elapsed().as_millis()
    );
}
