//! What an independent client broke in the bridge's worlds (issue 25, rows 5, 6, 7 and 9), over
//! real gRPC: worlds a dead client left behind held the bridge until restart, worlds were
//! admitted whatever their size, world ids were sequential (any client could push another's
//! world), and a tiny `grpc-timeout` sometimes answered CANCELLED instead of
//! DEADLINE_EXCEEDED. Also the contract after a push stopped by its deadline: the status says
//! so, and Observe shows where it left the world.

use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;
use std::time::Duration;
use taskspace_proto::v1::{self, bridge_client::BridgeClient};
use taskspace_sim::{BridgeService, SimLimits};
use taskspace_tests::{Server, start_sim_service, start_sim_with, within};
use tonic::Code;
use tonic::transport::{Channel, Endpoint};

use taskspace_proto::fixtures::disk_grid as disks;

/// A server under `limits` with its defaults for the rest.
async fn bridge(limits: SimLimits) -> Server {
    start_sim_with(limits, Default::default()).await
}

/// [`bridge`], and its service, to wait on what its sweep does.
async fn bridge_kept(limits: SimLimits) -> (Server, Arc<BridgeService>) {
    let service = Arc::new(BridgeService::with_limits(limits));
    (start_sim_service(service.clone()).await, service)
}

/// Returns once the bridge's sweep has expired `n` worlds in all.
async fn expired(service: &BridgeService, n: u64) {
    let what = format!("{n} worlds expire");
    within(
        30,
        &what,
        service.wait_until(|s| s.world_tally().expired >= n),
    )
    .await;
}

/// A client whose connections leave from `ip` (any of 127.0.0.0/8 reaches the server): a
/// different client to the bridge's per-client cap.
async fn client_from(server: &Server, ip: Ipv4Addr) -> BridgeClient<Channel> {
    let channel = Endpoint::from_shared(server.url.clone())
        .unwrap()
        .local_address(Some(IpAddr::V4(ip)))
        .connect()
        .await
        .unwrap();
    BridgeClient::new(channel)
}

async fn client(server: &Server) -> BridgeClient<Channel> {
    client_from(server, Ipv4Addr::LOCALHOST).await
}

async fn create(c: &mut BridgeClient<Channel>, n: usize) -> Result<String, tonic::Status> {
    Ok(c.create_world(disks(n)).await?.into_inner().world_id)
}

async fn observe(c: &mut BridgeClient<Channel>, w: &str) -> Result<v1::Observation, tonic::Status> {
    let r = v1::ObserveRequest {
        ground_truth: false,
        world_id: w.into(),
    };
    Ok(c.observe(r).await?.into_inner())
}

fn push(w: &str) -> v1::ApplyPrimitiveRequest {
    v1::ApplyPrimitiveRequest {
        world_id: w.into(),
        object_id: "d0".into(),
        primitive: v1::Primitive::PushPosX as i32,
        distance: None,
    }
}

fn assert_code<T: std::fmt::Debug>(r: Result<T, tonic::Status>, code: Code, says: &[&str]) {
    let status = r.expect_err(&format!("expected {code:?}"));
    assert_eq!(status.code(), code, "{status:?}");
    for s in says {
        assert!(
            status.message().contains(s),
            "{:?} should say {s:?}",
            status.message()
        );
    }
}

fn ttl_limits(ttl_ms: u64) -> SimLimits {
    SimLimits {
        world_ttl: Some(Duration::from_millis(ttl_ms)),
        ..Default::default()
    }
}

// 5. Worlds of a client that was killed stayed forever.
#[tokio::test]
async fn an_idle_world_expires_after_its_ttl_and_calls_keep_it_alive() {
    let (server, service) = bridge_kept(ttl_limits(300)).await;
    let mut c = client(&server).await;
    let w = create(&mut c, 1).await.unwrap();
    // A client calling every 100 ms for 600 ms, twice the TTL: each call restarts it. (The
    // pauses are the client's behaviour under test, not a wait for the server.)
    for _ in 0..6 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        observe(&mut c, &w).await.expect("a world in use stays");
    }
    assert_eq!(service.world_tally().expired, 0);
    // Left alone, it goes.
    expired(&service, 1).await;
    assert_code(
        observe(&mut c, &w).await,
        Code::NotFound,
        &["expired", "0.3 s"],
    );
    let close = c
        .close_world(v1::CloseWorldRequest {
            world_id: w.clone(),
        })
        .await;
    assert_code(close, Code::NotFound, &["expired"]);
}

// 5. A client that died holding the limit blocked the bridge until restart.
#[tokio::test]
async fn a_dead_clients_worlds_stop_blocking_the_bridge_after_the_ttl() {
    let (server, service) = bridge_kept(SimLimits {
        max_worlds: 4,
        ..ttl_limits(300)
    })
    .await;
    {
        let mut dying = client(&server).await;
        for _ in 0..4 {
            create(&mut dying, 1).await.unwrap();
        }
    }
    let mut other = client_from(&server, Ipv4Addr::new(127, 0, 0, 2)).await;
    assert_code(
        create(&mut other, 1).await,
        Code::ResourceExhausted,
        &["4 worlds"],
    );
    // No call reaches the dead worlds: the sweep alone removes them.
    expired(&service, 4).await;
    for _ in 0..4 {
        create(&mut other, 1)
            .await
            .expect("the dead client's room is free");
    }
}

// 5. One client could take every world of the bridge.
#[tokio::test]
async fn one_client_is_capped_and_another_client_is_not() {
    let server = bridge(SimLimits {
        max_worlds_per_client: 3,
        ..Default::default()
    })
    .await;
    let mut greedy = client(&server).await;
    let mut held = Vec::new();
    for _ in 0..3 {
        held.push(create(&mut greedy, 1).await.unwrap());
    }
    assert_code(
        create(&mut greedy, 1).await,
        Code::ResourceExhausted,
        &["127.0.0.1", "3 worlds", "--max-worlds-per-client"],
    );
    let mut other = client_from(&server, Ipv4Addr::new(127, 0, 0, 3)).await;
    create(&mut other, 1)
        .await
        .expect("another client has its own cap");
    greedy
        .close_world(v1::CloseWorldRequest {
            world_id: held.pop().unwrap(),
        })
        .await
        .unwrap();
    create(&mut greedy, 1).await.expect("closing makes room");
}

// 6. 500-disk worlds were admitted whatever the memory they took together.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worlds_are_admitted_by_their_objects_against_a_budget() {
    let server = bridge(SimLimits {
        max_world_objects: 1200,
        ..Default::default()
    })
    .await;
    let mut c = client(&server).await;
    let first = create(&mut c, 500).await.unwrap();
    create(&mut c, 500).await.unwrap();
    assert_code(
        create(&mut c, 500).await,
        Code::ResourceExhausted,
        &["budget of 1200 objects", "1000 in use", "asks 500"],
    );
    create(&mut c, 200).await.expect("200 more fit exactly");
    c.close_world(v1::CloseWorldRequest { world_id: first })
        .await
        .unwrap();
    create(&mut c, 500)
        .await
        .expect("closing returns its objects");
    // A scene larger than the whole budget can never fit: the request itself is wrong.
    let server = bridge(SimLimits {
        max_objects: 2000,
        max_world_objects: 600,
        ..Default::default()
    })
    .await;
    let mut c = client(&server).await;
    assert_code(
        create(&mut c, 700).await,
        Code::InvalidArgument,
        &["scene.objects", "600"],
    );
}

// 7. Ids were `world-N`: another client could observe, push and close them.
#[tokio::test]
async fn world_ids_carry_128_random_bits_and_sequential_guesses_find_nothing() {
    let server = bridge(SimLimits::default()).await;
    let mut c = client(&server).await;
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(create(&mut c, 1).await.unwrap());
    }
    for id in &ids {
        let hex = id.strip_prefix("world-").expect("world- prefix");
        assert_eq!(hex.len(), 32, "{id}");
        assert!(u128::from_str_radix(hex, 16).is_ok(), "{id}");
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 3);
    let mut intruder = client_from(&server, Ipv4Addr::new(127, 0, 0, 4)).await;
    for n in 0..8 {
        let guess = format!("world-{n}");
        assert_code(observe(&mut intruder, &guess).await, Code::NotFound, &[]);
        assert_code(
            intruder.apply_primitive(push(&guess)).await,
            Code::NotFound,
            &[],
        );
        let close = v1::CloseWorldRequest { world_id: guess };
        assert_code(intruder.close_world(close).await, Code::NotFound, &[]);
    }
    for id in &ids {
        observe(&mut c, id)
            .await
            .expect("the owner's worlds are intact");
    }
}

/// The `grpc-status` the server answers one ApplyPrimitive sent with the raw `grpc-timeout`
/// header `timeout`, over HTTP/2 without tonic's client: tonic's client runs its own timer on
/// that header and answers CANCELLED "Timeout expired" itself, whatever the server sends.
async fn raw_push_status(url: &str, w: &str, timeout: &str) -> String {
    let addr = url.trim_start_matches("http://");
    let tcp = tokio::net::TcpStream::connect(addr).await.unwrap();
    let (mut send, connection) = h2::client::handshake(tcp).await.unwrap();
    tokio::spawn(connection);
    let request = http::Request::post(format!("{url}/taskspace.v1.Bridge/ApplyPrimitive"))
        .header("content-type", "application/grpc")
        .header("te", "trailers")
        .header("grpc-timeout", timeout)
        .body(())
        .unwrap();
    let (answer, mut body) = send.send_request(request, false).unwrap();
    let message = prost::Message::encode_to_vec(&push(w));
    let mut frame = vec![0u8];
    frame.extend_from_slice(&(message.len() as u32).to_be_bytes());
    frame.extend_from_slice(&message);
    // The server may answer (and close the stream) before reading the body: the deadline has
    // passed already. The answer is what counts.
    let _ = body.send_data(frame.into(), true);
    let response = answer.await.unwrap();
    let status = |h: &http::HeaderMap| {
        h.get("grpc-status")
            .map(|v| v.to_str().unwrap().to_string())
    };
    if let Some(s) = status(response.headers()) {
        return s;
    }
    let mut rest = response.into_body();
    while let Some(chunk) = rest.data().await {
        drop(chunk.unwrap());
    }
    let trailers = rest.trailers().await.unwrap().unwrap_or_default();
    status(&trailers).unwrap_or_else(|| "none".into())
}

/// The `grpc-status` codes of `n` raw pushes under `timeout`, one after the other, then `n` at
/// once.
async fn codes_under(url: &str, w: &str, timeout: &str, n: usize) -> Vec<String> {
    let mut codes = Vec::new();
    for _ in 0..n {
        codes.push(raw_push_status(url, w, timeout).await);
    }
    let burst: Vec<_> = (0..n)
        .map(|_| {
            let (url, w, t) = (url.to_string(), w.to_string(), timeout.to_string());
            tokio::spawn(async move { raw_push_status(&url, &w, &t).await })
        })
        .collect();
    for call in burst {
        codes.push(call.await.unwrap());
    }
    codes
}

// 9. `grpc-timeout` 1u / 100u: 1 in 30 came back CANCELLED "Timeout expired".
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tiny_deadlines_always_answer_deadline_exceeded() {
    let server = bridge(SimLimits::default()).await;
    let mut c = client(&server).await;
    let w = create(&mut c, 30).await.unwrap();
    let before = observe(&mut c, &w).await.unwrap();
    for timeout in ["1u", "100u"] {
        let codes = codes_under(&server.url, &w, timeout, 30).await;
        let deadline_exceeded = (Code::DeadlineExceeded as i32).to_string();
        let other: Vec<_> = codes.iter().filter(|&k| *k != deadline_exceeded).collect();
        assert!(other.is_empty(), "grpc-timeout {timeout}: {other:?} of 60");
    }
    // Too short to start: nothing moved.
    let after = observe(&mut c, &w).await.unwrap();
    assert_eq!(after.sim_time_s, before.sim_time_s);
}

// 9. A push stopped by its deadline left the world part-pushed, and the client saw only
//    DEADLINE_EXCEEDED: the status says so, and Observe shows where it stopped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_push_stopped_by_its_deadline_says_observe_and_observe_shows_the_part_push() {
    let server = bridge(SimLimits {
        max_sim_seconds: 1e6,
        ..Default::default()
    })
    .await;
    let mut c = client(&server).await;
    let w = create(&mut c, 1).await.unwrap();
    let before = observe(&mut c, &w).await.unwrap();
    let slow = v1::ApplyTipPathRequest {
        world_id: w.clone(),
        waypoints: vec![
            v1::TipWaypoint {
                t: 0.0,
                x: 0.0,
                y: 0.05,
            },
            v1::TipWaypoint {
                t: 1e4,
                x: 0.1,
                y: 0.05,
            },
        ],
        object_id: "d0".into(),
        height: None,
    };
    // The server answers 2 ms before the client's deadline; on a loaded machine tonic's own
    // client timer can still fire first (CANCELLED "Timeout expired"), so a longer deadline is
    // tried then: the server's own answer must come on one of them.
    let mut answered = None;
    for ms in [300, 600, 1200] {
        let mut r = tonic::Request::new(slow.clone());
        r.set_timeout(Duration::from_millis(ms));
        match c.apply_tip_path(r).await {
            Err(s) if s.code() == Code::Cancelled && s.message() == "Timeout expired" => continue,
            other => {
                answered = Some(other);
                break;
            }
        }
    }
    assert_code(
        answered.expect("the server answered one of the three deadlines itself"),
        Code::DeadlineExceeded,
        &["part-pushed", "Observe before retrying"],
    );
    let after = observe(&mut c, &w).await.unwrap();
    assert!(
        after.sim_time_s > before.sim_time_s,
        "the stopped push's simulated time shows: {} → {}",
        before.sim_time_s,
        after.sim_time_s
    );
    let again = observe(&mut c, &w).await.unwrap();
    assert_eq!(after.sim_time_s, again.sim_time_s, "the push has stopped");
}
