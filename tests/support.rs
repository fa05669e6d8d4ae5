//! Helpers for the end-to-end tests: real servers on port 0, scenarios from the repo.

use std::path::PathBuf;
use taskspace_client::scenario::Scenario;
use taskspace_proto::v1;
use tokio::net::TcpListener;
use tokio::sync::oneshot;

/// The repository's `scenarios/` folder.
pub fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
}

/// A shipped scenario by name.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(&scenarios_dir().join(format!("{name}.json"))).expect("shipped scenario loads")
}

/// A planner server on a free port until dropped.
pub struct Server {
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    _stop: oneshot::Sender<()>,
}

/// Starts a planner server on 127.0.0.1:0.
pub async fn start_planner(limits: taskspace_server::Limits) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let url = format!("http://{}", listener.local_addr().expect("local addr"));
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        taskspace_server::serve(listener, limits, async {
            let _ = rx.await;
        })
        .await
        .expect("planner serves");
    });
    Server { url, _stop: tx }
}

/// The plan request of a shipped scenario with its reference models.
pub fn plan_request(name: &str, options: v1::PlannerOptions) -> v1::PlanRequest {
    let s = scenario(name);
    v1::PlanRequest {
        scene: Some(s.scene(None)),
        objective: Some(s.objective()),
        models: s.reference_models().expect("reference models"),
        options: Some(options),
    }
}

/// Starts a sim bridge on 127.0.0.1:0.
pub async fn start_sim() -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let url = format!("http://{}", listener.local_addr().expect("local addr"));
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        taskspace_sim::serve(listener, taskspace_sim::DEFAULT_MAX_WORLDS, async {
            let _ = rx.await;
        })
        .await
        .expect("sim serves");
    });
    Server { url, _stop: tx }
}

/// Starts a planner serving `service` (keep a clone to read its gauges) with `security`.
pub async fn start_planner_with(
    service: taskspace_server::PlannerService,
    security: taskspace_server::Security,
) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let scheme = if security.tls.is_some() {
        "https"
    } else {
        "http"
    };
    let url = format!("{scheme}://{}", listener.local_addr().expect("local addr"));
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        taskspace_server::serve_with(listener, service, security, async {
            let _ = rx.await;
        })
        .await
        .expect("planner serves");
    });
    Server { url, _stop: tx }
}

/// Starts a sim bridge under `limits` with `security` on 127.0.0.1:0.
pub async fn start_sim_with(
    limits: taskspace_sim::SimLimits,
    security: taskspace_sim::Security,
) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let scheme = if security.tls.is_some() {
        "https"
    } else {
        "http"
    };
    let url = format!("{scheme}://{}", listener.local_addr().expect("local addr"));
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        taskspace_sim::serve_with(listener, limits, security, async {
            let _ = rx.await;
        })
        .await
        .expect("sim serves");
    });
    Server { url, _stop: tx }
}
