//! `taskspace plan`: stream a plan for a scenario from a planner service and write PLAN.json.

use crate::scenario::{ModelsFile, Pose, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;
use taskspace_proto::v1::planner_client::PlannerClient;
use tonic::Code;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};

/// A connection to a planner or bridge: a channel (plaintext or TLS) that adds the bearer token,
/// if any, to every request.
pub type Conn = InterceptedService<Channel, BearerToken>;

/// How the client reaches a server: a token (`--token`, `TASKSPACE_TOKEN`) and the CA that
/// signed an `https://` server's certificate (`--tls-ca`).
#[derive(Clone, Default)]
pub struct ClientSecurity {
    /// Sent as `authorization: Bearer TOKEN`.
    pub token: Option<String>,
    /// PEM of the CA (or the self-signed certificate) to trust for `https://` URLs.
    pub tls_ca: Option<Vec<u8>>,
}

impl std::fmt::Debug for ClientSecurity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClientSecurity")
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .field("tls_ca", &self.tls_ca.is_some())
            .finish()
    }
}

/// Adds `authorization: Bearer TOKEN` to each request (nothing without a token).
#[derive(Clone, Default)]
pub struct BearerToken(Option<MetadataValue<Ascii>>);

impl BearerToken {
    /// The interceptor for `token`.
    pub fn new(token: Option<&str>) -> anyhow::Result<Self> {
        Ok(BearerToken(match token {
            Some(t) => Some(
                format!("Bearer {t}")
                    .parse()
                    .map_err(|_| anyhow::anyhow!("the token must be printable ASCII"))?,
            ),
            None => None,
        }))
    }
}

impl tonic::service::Interceptor for BearerToken {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(v) = &self.0 {
            request.metadata_mut().insert("authorization", v.clone());
        }
        Ok(request)
    }
}

/// A channel to `url` (`http://` or `https://`, the latter verified against `--tls-ca`),
/// connected now so a wrong address or certificate fails here. It reconnects by itself after
/// the server restarts; calls in between fail with `UNAVAILABLE` (see [`retryable`]).
///
/// `url` may list several servers separated by commas (`http://a:50051,http://b:50051`, e.g.
/// planner replicas): calls are then spread over them by a power-of-two-choices balancer, and
/// the channel connects lazily, each endpoint when it is first needed.
pub async fn channel(url: &str, security: &ClientSecurity) -> anyhow::Result<Conn> {
    let token = BearerToken::new(security.token.as_deref())?;
    let urls: Vec<&str> = url
        .split(',')
        .map(str::trim)
        .filter(|u| !u.is_empty())
        .collect();
    if urls.len() > 1 {
        let endpoints = urls
            .iter()
            .map(|u| endpoint(u, security))
            .collect::<anyhow::Result<Vec<_>>>()?;
        return Ok(InterceptedService::new(
            Channel::balance_list(endpoints.into_iter()),
            token,
        ));
    }
    Ok(InterceptedService::new(
        endpoint(url, security)?.connect().await?,
        token,
    ))
}

/// The endpoint of one server URL, with TLS for `https://`.
fn endpoint(url: &str, security: &ClientSecurity) -> anyhow::Result<Endpoint> {
    let mut endpoint = Endpoint::from_shared(url.to_string())?
        .connect_timeout(Duration::from_secs(5))
        .tcp_nodelay(true);
    if url.starts_with("https://") {
        let ca = security.tls_ca.as_ref().ok_or_else(|| {
            anyhow::anyhow!("{url}: an https:// server needs --tls-ca PEM (the CA or self-signed certificate to trust)")
        })?;
        endpoint = endpoint
            .tls_config(ClientTlsConfig::new().ca_certificate(Certificate::from_pem(ca)))?;
    }
    Ok(endpoint)
}

/// Whether a failed call may succeed if retried after a pause: the server is down or
/// restarting (`UNAVAILABLE`, a broken connection as `UNKNOWN`/`CANCELLED`) or busy
/// (`RESOURCE_EXHAUSTED`), or the connection itself failed under the call — a server shutting
/// down gracefully sends HTTP/2 `GOAWAY`, which tonic reports as `INTERNAL "h2 protocol
/// error"` with the transport error as its source. Everything else is the request's fault and
/// is not retried.
pub fn retryable(status: &tonic::Status) -> bool {
    matches!(
        status.code(),
        Code::Unavailable | Code::Unknown | Code::Cancelled | Code::ResourceExhausted
    ) || broke_in_transport(status)
}

/// Whether the status's cause chain holds a transport (connection) error rather than an
/// answer from the server.
fn broke_in_transport(status: &tonic::Status) -> bool {
    let mut cause = std::error::Error::source(status);
    while let Some(e) = cause {
        if e.is::<tonic::transport::Error>() {
            return true;
        }
        cause = e.source();
    }
    false
}

/// Exponential backoff with a bounded number of attempts.
#[derive(Clone, Debug)]
pub struct Backoff {
    next: Duration,
    max: Duration,
    left: u32,
}

impl Backoff {
    /// `attempts` retries, the first after `first`, doubling up to `max`.
    pub fn new(first: Duration, max: Duration, attempts: u32) -> Self {
        Backoff {
            next: first,
            max,
            left: attempts,
        }
    }

    /// Sleeps before the next retry; `false` when no retry is left.
    pub async fn wait(&mut self) -> bool {
        if self.left == 0 {
            return false;
        }
        self.left -= 1;
        tokio::time::sleep(self.next).await;
        self.next = (self.next * 2).min(self.max);
        true
    }
}

impl Default for Backoff {
    /// 8 retries from 100 ms, doubling to 3 s: about 12 s in all.
    fn default() -> Self {
        Backoff::new(Duration::from_millis(100), Duration::from_secs(3), 8)
    }
}

/// What to ask the planner.
#[derive(Clone, Debug, Default)]
pub struct PlanSettings {
    /// Time budget, ms (0: the server's default).
    pub budget_ms: u64,
    /// Node cap (0: the server's default).
    pub max_nodes: u64,
    /// Seed.
    pub seed: u64,
    /// Turn DIRECTGD off.
    pub no_gd: bool,
    /// Parallel trees.
    pub workers: u32,
    /// Stop at this cost.
    pub target_cost: Option<f64>,
    /// Room pushes keep from edges and other objects (m); `None`: the planner's default.
    pub clearance: Option<f64>,
    /// Stop when the best cost has not improved for this long, ms (`None`: never).
    pub stall_ms: Option<u32>,
    /// The least fraction of a push a step may carry (`None`: the planner's default; 1: whole
    /// pushes only).
    pub min_fraction: Option<f64>,
}

/// PLAN.json.
#[derive(Clone, Debug, Serialize)]
pub struct PlanFile {
    /// The scenario planned.
    pub scenario: String,
    /// The planner's status (`PlannerStatus` name).
    pub status: String,
    /// Why the planner stopped (`StopReason` name).
    pub reason: String,
    /// The pushes, in order.
    pub steps: Vec<StepEntry>,
    /// Every object's predicted pose at the end: the target arrangement.
    pub final_poses: BTreeMap<String, Pose>,
    /// The start's cost.
    pub initial_cost: f64,
    /// The predicted cost at the end.
    pub cost: f64,
    /// Tree nodes grown.
    pub nodes: u64,
    /// The planner's own time, seconds.
    pub seconds: f64,
    /// When each improved plan arrived (s) and its cost: the anytime curve.
    pub improvements: Vec<(f64, f64)>,
}

/// `taskspace plan`'s exit status when the planner answered `INVALID_START`.
pub const EXIT_INVALID_START: u8 = 3;
/// `taskspace plan`'s exit status when the planner found nothing in its budget (`TIMEOUT`),
/// was cancelled, or answered a status this client does not know.
pub const EXIT_NO_PLAN: u8 = 4;

impl PlanFile {
    /// The exit status of `taskspace plan` for this plan: 0 for a plan (`EXACT_SOLUTION`,
    /// `APPROXIMATE_SOLUTION`) or `NO_IMPROVEMENT` (the start is already a minimum: an answer,
    /// not a failure); [`EXIT_INVALID_START`]; else [`EXIT_NO_PLAN`]. (1 is an error, 2 a usage
    /// error.)
    pub fn exit_code(&self) -> u8 {
        match v1::PlannerStatus::from_str_name(&self.status) {
            Some(
                v1::PlannerStatus::ExactSolution
                | v1::PlannerStatus::ApproximateSolution
                | v1::PlannerStatus::NoImprovement,
            ) => 0,
            Some(v1::PlannerStatus::InvalidStart) => EXIT_INVALID_START,
            _ => EXIT_NO_PLAN,
        }
    }
}

/// One step of PLAN.json.
#[derive(Clone, Debug, Serialize)]
pub struct StepEntry {
    /// The object pushed.
    pub object: String,
    /// The primitive's name (`push+x` …).
    pub primitive: String,
    /// The object's predicted pose after the push.
    pub predicted: Pose,
    /// The share of the primitive's full push, in (0, 1); omitted for a whole push.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fraction: Option<f64>,
}

/// The models to plan with: a model file if given, else the scenario's reference models.
pub fn models_for(s: &Scenario, models: Option<&Path>) -> anyhow::Result<Vec<v1::ActionModel>> {
    Ok(match models {
        Some(p) => ModelsFile::load(p)?.to_wire(&p.display().to_string())?,
        None => s.reference_models()?,
    })
}

/// The request for a scenario, with the objects at `poses` where given.
pub fn request(
    s: &Scenario,
    models: Vec<v1::ActionModel>,
    poses: Option<&BTreeMap<String, Pose>>,
    settings: &PlanSettings,
) -> v1::PlanRequest {
    s.plan_request(
        models,
        poses,
        Some(v1::PlannerOptions {
            disable_gradient_descent: settings.no_gd,
            max_nodes: settings.max_nodes,
            budget_ms: settings.budget_ms,
            target_cost: settings.target_cost,
            seed: settings.seed,
            workers: settings.workers,
            clearance: settings.clearance,
            stall_ms: settings.stall_ms,
            min_fraction: settings.min_fraction,
            ..Default::default()
        }),
    )
}

/// Streams one plan, showing best cost, nodes and elapsed live on `bar` (if any). If the
/// planner is down, restarting or busy (see [`retryable`]), the whole request is sent again
/// with [`Backoff::default`] (the plan starts over: a planner keeps no state between requests).
pub async fn stream_plan(
    client: &mut PlannerClient<Conn>,
    name: &str,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<PlanFile> {
    let streamed = stream_finished(client, request, bar).await?;
    Ok(plan_file(name, streamed.finished, streamed.improvements))
}

/// What one planner stream brought: its final message, the anytime curve, and every improved
/// plan in the order it arrived (the closed loop chooses among them, not only the last).
#[derive(Clone, Debug, Default)]
pub struct Streamed {
    /// The planner's final message.
    pub finished: v1::PlanFinished,
    /// When each improved plan arrived (s) and its cost.
    pub improvements: Vec<(f64, f64)>,
    /// The improved plans themselves, oldest first.
    pub plans: Vec<v1::Plan>,
}

/// Streams one plan as [`stream_plan`] does, returning all the stream brought.
pub async fn stream_finished(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Streamed> {
    let mut backoff = Backoff::default();
    loop {
        match stream_plan_once(client, request.clone(), bar).await {
            Err(status) if retryable(&status) && backoff.wait().await => {
                tracing::warn!(%status, "planner call failed; retrying");
                if let Some(b) = bar {
                    b.set_message(format!("retrying after {}", status.code()));
                }
            }
            Err(status) => return Err(status.into()),
            Ok(None) => anyhow::bail!("the planner's stream ended without a final message"),
            Ok(Some(done)) => return Ok(done),
        }
    }
}

async fn stream_plan_once(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> Result<Option<Streamed>, tonic::Status> {
    let mut stream = client.plan(request).await?.into_inner();
    let mut improvements = Vec::new();
    let mut plans = Vec::new();
    while let Some(update) = stream.message().await? {
        match update.update {
            Some(v1::plan_update::Update::Improved(i)) => {
                let cost = i.plan.as_ref().map_or(f64::NAN, |p| p.cost);
                improvements.push((i.elapsed_s, cost));
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {cost:.4}  pushes {}  nodes {}  {:.0} ms",
                        i.plan.as_ref().map_or(0, |p| p.steps.len()),
                        i.nodes,
                        i.elapsed_s * 1e3
                    ));
                }
                plans.extend(i.plan);
            }
            Some(v1::plan_update::Update::Progress(p)) => {
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {:.4}  nodes {}  {:.0} ms",
                        p.best_cost,
                        p.nodes,
                        p.elapsed_s * 1e3
                    ));
                }
            }
            Some(v1::plan_update::Update::Finished(f)) => {
                return Ok(Some(Streamed {
                    finished: f,
                    improvements,
                    plans,
                }));
            }
            None => {}
        }
    }
    Ok(None)
}

fn plan_file(name: &str, f: v1::PlanFinished, improvements: Vec<(f64, f64)>) -> PlanFile {
    let plan = f.plan.unwrap_or_default();
    let pose = pose_of;
    PlanFile {
        scenario: name.to_string(),
        status: v1::PlannerStatus::try_from(f.status)
            .map_or("UNKNOWN".into(), |s| s.as_str_name().to_string()),
        reason: v1::StopReason::try_from(f.reason)
            .map_or("UNKNOWN".into(), |s| s.as_str_name().to_string()),
        steps: plan
            .steps
            .iter()
            .map(|s| StepEntry {
                object: s.object_id.clone(),
                primitive: primitive_name(s.primitive),
                predicted: pose(s.predicted),
                fraction: (s.fraction > 0.0 && s.fraction < 1.0).then_some(s.fraction),
            })
            .collect(),
        final_poses: plan
            .final_poses
            .iter()
            .map(|o| (o.id.clone(), pose(o.pose)))
            .collect(),
        initial_cost: f.initial_cost,
        cost: plan.cost,
        nodes: f.nodes,
        seconds: f.elapsed_s,
        improvements,
    }
}

/// A wire pose as the scenario format writes it (NaN where the message left it unset).
pub fn pose_of(p: Option<v1::Pose2>) -> Pose {
    p.map_or(
        Pose {
            x: f64::NAN,
            y: f64::NAN,
            theta: f64::NAN,
        },
        |p| Pose {
            x: p.x,
            y: p.y,
            theta: p.theta,
        },
    )
}

/// The scenario-format name of a wire primitive.
pub fn primitive_name(p: i32) -> String {
    taskspace_proto::models::primitive_from("primitive", p).map_or_else(
        |_| format!("unknown({p})"),
        |p: Primitive| p.name().to_string(),
    )
}

/// A spinner for a stream.
pub fn spinner(prefix: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {prefix} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.set_prefix(prefix.to_string());
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}

/// Connects to a planner at `url`, without a token or CA (see [`connect_with`]).
pub async fn connect(url: &str) -> anyhow::Result<PlannerClient<Conn>> {
    connect_with(url, &ClientSecurity::default()).await
}

/// Connects to a planner at `url` with a token and/or TLS.
pub async fn connect_with(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<PlannerClient<Conn>> {
    let conn = channel(url, security).await?;
    Ok(PlannerClient::new(conn).max_decoding_message_size(64 * 1024 * 1024))
}

/// Connects to a bridge at `url` with a token and/or TLS.
pub async fn connect_bridge(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<BridgeClient<Conn>> {
    let conn = channel(url, security).await?;
    Ok(BridgeClient::new(conn).max_decoding_message_size(64 * 1024 * 1024))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn backoff_doubles_to_its_cap_and_runs_out() {
        let mut b = Backoff::new(Duration::from_millis(1), Duration::from_millis(4), 4);
        let mut waits = Vec::new();
        while {
            waits.push(b.next);
            b.wait().await
        } {}
        // Slept 1, 2, 4, 4 ms; the fifth call finds no retry left.
        let ms: Vec<u128> = waits.iter().map(Duration::as_millis).collect();
        assert_eq!(ms, vec![1, 2, 4, 4, 4]);
        assert!(!b.wait().await, "still none left");
    }

    #[test]
    fn only_transient_failures_are_retried() {
        for code in [
            tonic::Code::Unavailable,
            tonic::Code::Unknown,
            tonic::Code::Cancelled,
            tonic::Code::ResourceExhausted,
        ] {
            assert!(retryable(&tonic::Status::new(code, "")), "{code:?}");
        }
        for code in [
            tonic::Code::InvalidArgument,
            tonic::Code::FailedPrecondition,
            tonic::Code::Unauthenticated,
            tonic::Code::Internal,
            tonic::Code::DeadlineExceeded,
        ] {
            assert!(!retryable(&tonic::Status::new(code, "")), "{code:?}");
        }
    }

    #[tokio::test]
    async fn a_connection_that_broke_under_the_call_is_retried_whatever_its_code() {
        // What a server's graceful shutdown looks like to a call in flight: INTERNAL "h2
        // protocol error" caused by a transport error.
        let refused = Endpoint::from_static("http://127.0.0.1:1")
            .connect()
            .await
            .expect_err("nothing listens on port 1");
        let mut status = tonic::Status::internal("h2 protocol error: http2 error");
        status.set_source(std::sync::Arc::new(refused));
        assert!(retryable(&status));
        assert!(!retryable(&tonic::Status::internal("h2 protocol error")));
    }
}
