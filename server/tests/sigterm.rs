//! SIGTERM to the `taskspace-planner` binary during 50 streams with 30 s budgets: every stream
//! ends at once with its final message (reason SERVER_SHUTDOWN) and the process exits 0
//! (issue 25, row 4: it used to run each stream's budget out, past compose's 10 s grace).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use taskspace_proto::v1::{self, planner_client::PlannerClient};

/// Two disks on a table under one spread term, a model for every primitive, a 30 s budget.
fn long_plan() -> v1::PlanRequest {
    v1::PlanRequest {
        options: Some(v1::PlannerOptions {
            budget_ms: 30_000,
            workers: 1,
            ..Default::default()
        }),
        ..taskspace_proto::fixtures::two_disks_plan()
    }
}

/// One long plan's final message; says on `admitted` once the planner has taken the call (its
/// job is running when the answer's headers arrive).
async fn final_message(
    mut client: PlannerClient<tonic::transport::Channel>,
    admitted: tokio::sync::mpsc::Sender<()>,
) -> Result<v1::PlanFinished, tonic::Status> {
    let mut stream = client.plan(long_plan()).await?.into_inner();
    let _ = admitted.send(()).await;
    let mut last = None;
    while let Some(u) = stream.message().await? {
        if let Some(v1::plan_update::Update::Finished(f)) = u.update {
            last = Some(f);
        }
    }
    last.ok_or_else(|| tonic::Status::internal("the stream ended without PlanFinished"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_ends_fifty_long_streams_at_once_each_with_its_plan() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_taskspace-planner"))
        .args(["--listen", "127.0.0.1:0", "--max-jobs", "64"])
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut log = BufReader::new(child.stderr.take().unwrap());
    let addr = loop {
        let mut line = String::new();
        assert!(log.read_line(&mut line).unwrap() > 0, "the planner exited");
        if let Some(rest) = line.split("addr=").nth(1) {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    // Keep reading the log so the planner never blocks on a full pipe.
    std::thread::spawn(move || for _ in log.lines() {});
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let (admitted, mut running) = tokio::sync::mpsc::channel(50);
    let streams: Vec<_> = (0..50)
        .map(|_| {
            let client = PlannerClient::new(channel.clone());
            tokio::spawn(final_message(client, admitted.clone()))
        })
        .collect();
    // Every plan under way before the signal.
    for _ in 0..50 {
        tokio::time::timeout(Duration::from_secs(60), running.recv())
            .await
            .expect("the 50 plans are admitted")
            .expect("a stream said so");
    }
    let signalled = Instant::now();
    // The shell's own `kill`, so no procps is needed.
    let kill = Command::new("sh")
        .args(["-c", &format!("kill -TERM {}", child.id())])
        .status()
        .unwrap();
    assert!(kill.success());
    // Each ends with the signal, not with its 30 s budget (how soon is the figure printed).
    for s in streams {
        let f = tokio::time::timeout(Duration::from_secs(15), s)
            .await
            .expect("every stream ends at SIGTERM")
            .unwrap()
            .expect("with its final message");
        assert_eq!(f.reason, v1::StopReason::ServerShutdown as i32);
        assert!(f.plan.is_some());
    }
    let ended = signalled.elapsed();
    let exited = tokio::task::spawn_blocking(move || child.wait());
    let status = tokio::time::timeout(Duration::from_secs(15), exited)
        .await
        .expect("the planner exits")
        .unwrap()
        .unwrap();
    assert!(status.success(), "{status:?}");
    eprintln!(
        "SIGTERM during 50 streams: all ended after {} ms, the process exited after {} ms",
        ended.as_millis(),
        signalled.elapsed().as_millis()
    );
}
