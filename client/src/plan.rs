//! Plans as the planner is asked for them and as `taskspace plan` writes them: what to ask
//! ([`QuerySettings`], turned into a request by [`request`]) and PLAN.json ([`PlanFile`], from a
//! finished stream). How the request reaches a planner — the connection, TLS, the token,
//! retries — is `transport`'s; reading the stream to its end with failover is `stream`'s.

use crate::scenario::{ModelsFile, Pose, Scenario};
use indicatif::ProgressBar;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;

// What the integration tests reach through this module from when it held the transport and
// the stream; the client itself uses `crate::transport` and `crate::stream`.
pub use crate::stream::stream_finished;
pub use crate::transport::{ClientSecurity, Conn, channel, connect, connect_bridge, connect_with};

/// What to ask the planner: the budgets, seed and options of one plan query (the request's
/// `PlannerOptions`).
#[derive(Clone, Debug, Default)]
pub struct QuerySettings {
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
    /// Members of a portfolio query (0 or 1: one stream; see [`crate::portfolio`]).
    pub portfolio: u32,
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
    /// With `--portfolio`: how each member ended.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub portfolio: Vec<crate::portfolio::Member>,
}

/// `taskspace plan`'s exit status when the planner answered `INVALID_START`.
pub const EXIT_INVALID_START: u8 = 3;
/// `taskspace plan`'s exit status when the planner found nothing in its budget (`TIMEOUT`),
/// was cancelled, or answered a status this client does not know.
pub const EXIT_NO_PLAN: u8 = 4;

impl PlanFile {
    /// This plan, recording how a portfolio's members ended.
    pub fn with_portfolio(mut self, members: Vec<crate::portfolio::Member>) -> Self {
        self.portfolio = members;
        self
    }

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
    settings: &QuerySettings,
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

/// Streams one plan into PLAN.json, showing best cost, nodes and elapsed live on `bar` (if
/// any). If the planner is down, restarting or busy (`transport::retryable`), or the stream
/// breaks, the request is sent again with the default `Backoff`, to another replica where there
/// are several, with what is left of its budget (see [`stream_finished`]).
pub async fn stream_plan(
    client: &mut PlannerClient<Conn>,
    name: &str,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<PlanFile> {
    let streamed = stream_finished(client, request, bar).await?;
    Ok(plan_file(name, streamed.finished, streamed.improvements))
}

/// PLAN.json of a finished stream.
pub fn plan_file(name: &str, f: v1::PlanFinished, improvements: Vec<(f64, f64)>) -> PlanFile {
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
        portfolio: Vec::new(),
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
