//! Faults: the bridge restarting mid-learn (the client recreates its worlds with backoff and
//! loses no sample), and the planner going away mid-plan (the client retries the request).

use crate::proxy::proxy;
use std::net::SocketAddr;
use std::sync::Arc;
use taskspace_client::learn::{self, LearnSettings, stopping::StoppingRule};
use taskspace_client::plan::{connect, connect_bridge, stream_plan};
use taskspace_proto::v1;
use taskspace_server::{PlannerService, Security};
use taskspace_sim::BridgeService;
use taskspace_tests::{plan_request, scenario, start_planner_with, within};
use tokio::net::{TcpListener, TcpSocket};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// A sim on a fixed address that can be stopped and started again on the same port.
struct Sim {
    service: Arc<BridgeService>,
    stop: oneshot::Sender<()>,
    task: JoinHandle<()>,
}

/// A listener on `addr`, which may be a port a stopped server just left (its connections in
/// TIME_WAIT): SO_REUSEADDR lets it be bound again at once.
fn listen_on(addr: SocketAddr) -> TcpListener {
    let socket = TcpSocket::new_v4().unwrap();
    socket.set_reuseaddr(true).unwrap();
    socket
        .bind(addr)
        .unwrap_or_else(|e| panic!("cannot bind {addr} again: {e}"));
    socket.listen(64).unwrap()
}

fn start_sim_on(addr: SocketAddr) -> Sim {
    let listener = listen_on(addr);
    let service = Arc::new(BridgeService::new(taskspace_sim::DEFAULT_MAX_WORLDS));
    let (stop, rx) = oneshot::channel::<()>();
    let serving = service.clone();
    let task = tokio::spawn(async move {
        let stopped = async {
            let _ = rx.await;
        };
        taskspace_sim::serve_service(
            listener,
            None,
            serving,
            Default::default(),
            Default::default(),
            stopped,
        )
        .await
        .expect("sim serves");
    });
    Sim {
        service,
        stop,
        task,
    }
}

impl Sim {
    /// Stops the server (its worlds are gone) and waits until its port is free.
    async fn stop(self) {
        let _ = self.stop.send(());
        within(20, "the sim stops", self.task)
            .await
            .expect("the sim task ends cleanly");
    }
}

/// The bridge is down on `addr` until a client has tried it: a listener that drops the
/// connection it accepts, as a restarting host's port would refuse it.
async fn down_until_tried(addr: SocketAddr) {
    let refusing = listen_on(addr);
    let (tried, _) = within(
        60,
        "the client tries the bridge while it is down",
        refusing.accept(),
    )
    .await
    .expect("accept");
    drop(tried);
}

/// The samples in a learn log (its lines but the header).
fn lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| {
        t.lines().filter(|l| !l.starts_with("{\"format\"")).count()
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn learn_survives_the_bridge_restarting_and_loses_no_sample() {
    let addr = TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap()
        .local_addr()
        .unwrap();
    let sim = start_sim_on(addr);
    let url = format!("http://{addr}");
    let mut bridge = connect_bridge(&url, &Default::default()).await.unwrap();
    let dir = std::env::temp_dir().join(format!("taskspace-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("samples.jsonl");
    let _ = std::fs::remove_file(&log);
    let settings = LearnSettings {
        rule: StoppingRule {
            min_samples: 3,
            max_samples: 5,
            ..Default::default()
        },
        ..Default::default()
    };
    let s = scenario("clean");
    let task_log = log.clone();
    let learning =
        tokio::spawn(
            async move { learn::learn(&mut bridge, &s, &settings, &task_log, None).await },
        );
    // Once the bridge has answered eight pushes (of 54 at least), restart it under the learn.
    let service = sim.service.clone();
    within(
        120,
        "learn makes progress",
        service.wait_until(|b| b.metrics().pushes_answered() >= 8),
    )
    .await;
    assert!(!learning.is_finished(), "learn ended before the restart");
    sim.stop().await;
    let at_restart = lines(&log);
    down_until_tried(addr).await;
    let sim = start_sim_on(addr);
    let learned = within(240, "learn finishes", learning)
        .await
        .unwrap()
        .expect("learn survives the restart");
    let total = lines(&log);
    println!(
        "bridge down after {at_restart} samples until the client tried it; learn recreated its world {} times; {} samples in all",
        learned.reconnects, total
    );
    assert!(learned.reconnects >= 1, "the restart was noticed");
    assert!(at_restart < total, "the restart happened mid-learn");
    assert_eq!(learned.resumed, 0);
    assert_eq!(total, learned.pushes, "every push made is in the log");
    let in_models: u64 = learned
        .models
        .objects
        .values()
        .flat_map(|m| m.values())
        .map(|g| g.samples)
        .sum();
    assert_eq!(
        in_models as usize, total,
        "every logged sample is in the models"
    );
    assert_eq!(learned.models.objects.len(), 3);
    for m in learned.models.objects.values() {
        assert_eq!(m.len(), 6, "all six primitives learned");
        assert!(m.values().all(|g| g.samples >= 3));
    }
    sim.stop().await;
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_is_retried_when_the_planner_goes_away_mid_stream() {
    let service = PlannerService::new(Default::default());
    let planner = start_planner_with(service.clone(), Security::default()).await;
    let p = proxy(planner.url.trim_start_matches("http://").to_string()).await;
    let mut client = connect(&p.url).await.unwrap();
    let request = plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 1500,
            ..Default::default()
        },
    );
    let started = std::time::Instant::now();
    let planning =
        tokio::spawn(async move { stream_plan(&mut client, "clean30", request, None).await });
    // Once the planner is at work and has answered, it goes away until the client tries again.
    within(
        60,
        "the plan starts",
        service.wait_until(|s| s.active_jobs() == 1),
    )
    .await;
    p.until("the planner answers", |t| t.answered >= 1).await;
    assert!(
        !planning.is_finished(),
        "still planning when the planner goes away"
    );
    p.crash();
    p.until("the client tries again while it is down", |t| {
        t.refused >= 1
    })
    .await;
    p.come_back();
    let file = within(60, "the retried plan finishes", planning)
        .await
        .unwrap()
        .expect("the client retried after the planner went away");
    println!(
        "planner cut once it answered a 1.5 s plan, down until the client tried again; plan {} ({}) after {:?}, {} connections",
        file.status,
        file.reason,
        started.elapsed(),
        p.tally().accepted
    );
    assert_eq!(file.status, "APPROXIMATE_SOLUTION");
    assert!(p.tally().accepted >= 2, "the client reconnected");
    // The retried plan is a whole new one: it ran to its budget, not to the cut.
    assert_eq!(file.reason, "BUDGET", "the plan started over");
}
