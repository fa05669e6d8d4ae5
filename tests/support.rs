//! Helpers for the end-to-end tests: real servers on port 0, scenarios from the repo.

use std::future::Future;
use std::path::PathBuf;
use std::pin::Pin;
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

/// The plan request of a shipped scenario with its reference models.
pub fn plan_request(name: &str, options: v1::PlannerOptions) -> v1::PlanRequest {
    let s = scenario(name);
    s.plan_request(
        s.reference_models().expect("reference models"),
        None,
        Some(options),
    )
}

/// A plan stream's outcome: `Ok(final message)` or the status it ended with. A stream that
/// ends OK without `PlanFinished` fails the test.
pub async fn plan_to_end(
    client: &mut v1::planner_client::PlannerClient<tonic::transport::Channel>,
    r: v1::PlanRequest,
) -> Result<v1::PlanFinished, tonic::Status> {
    let mut stream = client.plan(r).await?.into_inner();
    let mut finished = None;
    while let Some(u) = stream.message().await? {
        if let Some(v1::plan_update::Update::Finished(f)) = u.update {
            finished = Some(f);
        }
    }
    Ok(finished.expect("the stream ended OK without a PlanFinished"))
}

/// A server on a free port until dropped.
pub struct Server {
    /// `http://127.0.0.1:PORT` (or `https://` with TLS).
    pub url: String,
    _stop: oneshot::Sender<()>,
}

/// Binds 127.0.0.1:0 and runs `serve(listener, shutdown)` on it in the background; the
/// server stops when the returned `Server` is dropped.
async fn spawn_server<S, F, E>(tls: bool, serve: S) -> Server
where
    S: FnOnce(TcpListener, Pin<Box<dyn Future<Output = ()> + Send>>) -> F,
    F: Future<Output = Result<(), E>> + Send + 'static,
    E: std::fmt::Debug,
{
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port 0");
    let scheme = if tls { "https" } else { "http" };
    let url = format!("{scheme}://{}", listener.local_addr().expect("local addr"));
    let (tx, rx) = oneshot::channel::<()>();
    let running = serve(
        listener,
        Box::pin(async {
            let _ = rx.await;
        }),
    );
    tokio::spawn(async move { running.await.expect("server serves") });
    Server { url, _stop: tx }
}

/// Starts a planner server on 127.0.0.1:0.
pub async fn start_planner(limits: taskspace_server::Limits) -> Server {
    spawn_server(false, |l, stop| taskspace_server::serve(l, limits, stop)).await
}

/// Starts a sim bridge on 127.0.0.1:0.
pub async fn start_sim() -> Server {
    spawn_server(false, |l, stop| {
        taskspace_sim::serve(l, taskspace_sim::DEFAULT_MAX_WORLDS, stop)
    })
    .await
}

/// Starts a planner serving `service` (keep a clone to read its gauges) with `security`.
pub async fn start_planner_with(
    service: taskspace_server::PlannerService,
    security: taskspace_server::Security,
) -> Server {
    let tls = security.tls.is_some();
    spawn_server(tls, |l, stop| {
        taskspace_server::serve_with(l, service, security, Default::default(), stop)
    })
    .await
}

/// Starts a planner serving `service` under `transport`'s HTTP/2 limits (plaintext, no token).
pub async fn start_planner_on(
    service: taskspace_server::PlannerService,
    transport: taskspace_serving::transport::Transport,
) -> Server {
    spawn_server(false, |l, stop| {
        taskspace_server::serve_with(l, service, Default::default(), transport, stop)
    })
    .await
}

/// Starts a sim bridge under `limits` with `security` on 127.0.0.1:0.
pub async fn start_sim_with(
    limits: taskspace_sim::SimLimits,
    security: taskspace_sim::Security,
) -> Server {
    let tls = security.tls.is_some();
    spawn_server(tls, |l, stop| {
        taskspace_sim::serve_with(l, limits, security, Default::default(), stop)
    })
    .await
}

/// Starts `service` (keep a clone of the `Arc` to read its figures or wait on them) as a sim
/// bridge on 127.0.0.1:0, plaintext, no token.
pub async fn start_sim_service(service: std::sync::Arc<taskspace_sim::BridgeService>) -> Server {
    spawn_server(false, |l, stop| {
        taskspace_sim::serve_service(
            l,
            None,
            service,
            Default::default(),
            Default::default(),
            stop,
        )
    })
    .await
}

/// `f`, which must finish within `secs`: a guard against a hang (the state waited for never
/// came), not a measure of speed — the bound is many times what the wait takes.
pub async fn within<T>(secs: u64, what: &str, f: impl Future<Output = T>) -> T {
    tokio::time::timeout(std::time::Duration::from_secs(secs), f)
        .await
        .unwrap_or_else(|_| panic!("{what}: not within {secs} s"))
}

/// Closed-loop settings capped by nodes rather than time — the same seeds give the same run on
/// any machine — with a 150-push budget and the bridge settings `sim`; straighten and escalate
/// as by default, for each test to set.
pub fn node_capped_run(sim: v1::SimSettings) -> taskspace_client::run::RunSettings {
    use taskspace_client::run::RunSettings;
    RunSettings {
        query: taskspace_client::plan::QuerySettings {
            budget_ms: 20_000,
            max_nodes: 1500,
            stall_ms: None,
            ..RunSettings::default().query
        },
        repair_budget_ms: 20_000,
        repair_stall_ms: None,
        push_budget: 150,
        sim,
        ..Default::default()
    }
}
