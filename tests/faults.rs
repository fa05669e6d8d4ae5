//! Faults: the bridge restarting mid-learn (the client recreates its worlds with backoff and
//! loses no sample), and the planner going away mid-plan (the client retries the request).

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use taskspace_client::learn::{self, LearnSettings, stopping::StoppingRule};
use taskspace_client::plan::{connect, connect_bridge, stream_plan};
use taskspace_proto::v1;
use taskspace_tests::{plan_request, scenario, start_planner};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{oneshot, watch};
use tokio::task::JoinHandle;

mod replicas;

/// A sim on a fixed address that can be stopped and started again on the same port.
struct Sim {
    stop: oneshot::Sender<()>,
    task: JoinHandle<()>,
}

async fn start_sim_on(addr: SocketAddr) -> Sim {
    let started = Instant::now();
    let listener = loop {
        match TcpListener::bind(addr).await {
            Ok(l) => break l,
            Err(e) if started.elapsed() < Duration::from_secs(10) => {
                eprintln!("rebinding {addr}: {e}");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            Err(e) => panic!("cannot bind {addr} again: {e}"),
        }
    };
    let (stop, rx) = oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        taskspace_sim::serve(listener, taskspace_sim::DEFAULT_MAX_WORLDS, async {
            let _ = rx.await;
        })
        .await
        .expect("sim serves");
    });
    Sim { stop, task }
}

impl Sim {
    /// Stops the server (its worlds are gone) and waits until its port is free.
    async fn stop(self) {
        let _ = self.stop.send(());
        tokio::time::timeout(Duration::from_secs(20), self.task)
            .await
            .expect("the sim stops within 20 s")
            .expect("the sim task ends cleanly");
    }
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
    let sim = start_sim_on(addr).await;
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
    // Let it log some samples, then restart the bridge under it.
    let t = Instant::now();
    while lines(&log) < 8 {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "learn makes progress"
        );
        assert!(!learning.is_finished(), "learn ended before the restart");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    sim.stop().await;
    let at_restart = lines(&log);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let down_for = Duration::from_millis(300);
    let sim = start_sim_on(addr).await;
    let learned = tokio::time::timeout(Duration::from_secs(240), learning)
        .await
        .expect("learn finishes")
        .unwrap()
        .expect("learn survives the restart");
    let total = lines(&log);
    println!(
        "bridge down for {down_for:?} after {at_restart} samples; learn recreated its world {} times; {} samples in all",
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

/// A TCP proxy in front of a server whose connections can all be cut at once, with new ones
/// refused for a while: to the client, the server crashed and came back.
struct Proxy {
    url: String,
    cut: watch::Sender<u64>,
    down: Arc<AtomicBool>,
    accepted: Arc<AtomicUsize>,
}

async fn proxy(target: String) -> Proxy {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (cut, cuts) = watch::channel(0u64);
    let down = Arc::new(AtomicBool::new(false));
    let accepted = Arc::new(AtomicUsize::new(0));
    let (d, a) = (down.clone(), accepted.clone());
    tokio::spawn(async move {
        loop {
            let Ok((mut inbound, _)) = listener.accept().await else {
                return;
            };
            if d.load(Ordering::SeqCst) {
                continue; // dropped: refused while "down"
            }
            a.fetch_add(1, Ordering::SeqCst);
            let mut cuts = cuts.clone();
            cuts.borrow_and_update(); // only cuts after this connection opened count
            let target = target.clone();
            tokio::spawn(async move {
                let Ok(mut outbound) = TcpStream::connect(&target).await else {
                    return;
                };
                tokio::select! {
                    _ = tokio::io::copy_bidirectional(&mut inbound, &mut outbound) => {}
                    _ = cuts.changed() => {}
                }
            });
        }
    });
    Proxy {
        url,
        cut,
        down,
        accepted,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_is_retried_when_the_planner_goes_away_mid_stream() {
    let planner = start_planner(Default::default()).await;
    let p = proxy(planner.url.trim_start_matches("http://").to_string()).await;
    let mut client = connect(&p.url).await.unwrap();
    let request = plan_request(
        "clean30",
        v1::PlannerOptions {
            budget_ms: 1500,
            ..Default::default()
        },
    );
    let started = Instant::now();
    let planning =
        tokio::spawn(async move { stream_plan(&mut client, "clean30", request, None).await });
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert!(
        !planning.is_finished(),
        "still planning when the planner goes away"
    );
    p.down.store(true, Ordering::SeqCst);
    p.cut.send_modify(|g| *g += 1);
    tokio::time::sleep(Duration::from_millis(300)).await;
    p.down.store(false, Ordering::SeqCst);
    let file = tokio::time::timeout(Duration::from_secs(60), planning)
        .await
        .expect("the retried plan finishes")
        .unwrap()
        .expect("the client retried after the planner went away");
    println!(
        "planner cut 400 ms into a 1.5 s plan, down 300 ms; plan {} ({}) after {:?}, {} connections",
        file.status,
        file.reason,
        started.elapsed(),
        p.accepted.load(Ordering::SeqCst)
    );
    assert_eq!(file.status, "APPROXIMATE_SOLUTION");
    assert!(
        p.accepted.load(Ordering::SeqCst) >= 2,
        "the client reconnected"
    );
    // The retried plan is a whole new one: it ran to its budget, not to the cut.
    assert_eq!(file.reason, "BUDGET", "the plan started over");
}
