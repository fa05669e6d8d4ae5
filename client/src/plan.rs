//! `taskspace plan`: stream a plan for a scenario from a planner service and write PLAN.json.

use crate::scenario::{ModelsFile, PoseSpec, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;
use tonic::transport::Channel;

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
}

/// PLAN.json.
#[derive(Clone, Debug, Serialize)]
pub struct PlanFile {
    pub scenario: String,
    pub status: String,
    pub reason: String,
    pub steps: Vec<StepEntry>,
    pub final_poses: BTreeMap<String, PoseSpec>,
    pub initial_cost: f64,
    pub cost: f64,
    pub nodes: u64,
    pub seconds: f64,
    /// When each improved plan arrived (s) and its cost: the anytime curve.
    pub improvements: Vec<(f64, f64)>,
}

/// One step of PLAN.json.
#[derive(Clone, Debug, Serialize)]
pub struct StepEntry {
    pub object: String,
    pub primitive: String,
    pub predicted: PoseSpec,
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
    poses: Option<&BTreeMap<String, PoseSpec>>,
    settings: &PlanSettings,
) -> v1::PlanRequest {
    v1::PlanRequest {
        scene: Some(s.scene(poses)),
        objective: Some(s.objective()),
        models,
        options: Some(v1::PlannerOptions {
            disable_gradient_descent: settings.no_gd,
            max_nodes: settings.max_nodes,
            budget_ms: settings.budget_ms,
            target_cost: settings.target_cost,
            seed: settings.seed,
            workers: settings.workers,
            clearance: settings.clearance,
            ..Default::default()
        }),
    }
}

/// Streams one plan, showing best cost, nodes and elapsed live on `bar` (if any).
pub async fn stream_plan(
    client: &mut PlannerClient<Channel>,
    name: &str,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<PlanFile> {
    let mut stream = client.plan(request).await?.into_inner();
    let mut improvements = Vec::new();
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
                return Ok(plan_file(name, f, improvements));
            }
            None => {}
        }
    }
    anyhow::bail!("the planner's stream ended without a final message")
}

fn plan_file(name: &str, f: v1::PlanFinished, improvements: Vec<(f64, f64)>) -> PlanFile {
    let plan = f.plan.unwrap_or_default();
    let pose = |p: Option<v1::Pose2>| {
        p.map_or(
            PoseSpec {
                x: f64::NAN,
                y: f64::NAN,
                theta: f64::NAN,
            },
            |p| PoseSpec {
                x: p.x,
                y: p.y,
                theta: p.theta,
            },
        )
    };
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

/// Connects to a planner at `url`.
pub async fn connect(url: &str) -> anyhow::Result<PlannerClient<Channel>> {
    let channel = tonic::transport::Endpoint::from_shared(url.to_string())?
        .connect_timeout(Duration::from_secs(5))
        .connect()
        .await?;
    Ok(PlannerClient::new(channel).max_decoding_message_size(64 * 1024 * 1024))
}
