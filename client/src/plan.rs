//! `taskspace plan`: stream a plan for a scenario from a planner service and write PLAN.json.

use crate::scenario::{ModelsFile, Pose, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;

pub use crate::transport::{
    Backoff, BearerToken, ClientSecurity, Conn, channel, connect, connect_bridge, connect_with,
    retryable,
};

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
///
/// Failover: when the stream breaks or its replica shuts down (`SERVER_SHUTDOWN`) the request
/// goes again (to another replica, where there are several) with what is left of its budget
/// (at least a quarter of it); plans that arrived before are kept, and the final message
/// carries the best of them if the retry found nothing better.
pub async fn stream_finished(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Streamed> {
    let started = Instant::now();
    let mut backoff = Backoff::default();
    let mut got = Streamed::default();
    let mut shut_down: Option<v1::PlanFinished> = None;
    loop {
        let attempt = with_budget_left(&request, started);
        let offset = started.elapsed().as_secs_f64();
        match stream_plan_once(client, attempt, bar, offset, &mut got).await {
            Err(status) if retryable(&status) && backoff.wait().await => {
                tracing::warn!(%status, "planner call failed; retrying");
                if let Some(b) = bar {
                    b.set_message(format!("retrying after {}", status.code()));
                }
            }
            // No replica took the retry: the one that shut down gave the last word.
            Err(status) => match shut_down {
                Some(f) => {
                    got.finished = keep_best(f, &got.plans);
                    return Ok(got);
                }
                None => return Err(status.into()),
            },
            Ok(None) => anyhow::bail!("the planner's stream ended without a final message"),
            Ok(Some(f)) if went_away(&f) && backoff.wait().await => {
                tracing::warn!("the planner shut down mid-plan; going on on another");
                got.plans.extend(f.plan.clone());
                shut_down = Some(f);
            }
            Ok(Some(f)) => {
                got.finished = keep_best(f, &got.plans);
                return Ok(got);
            }
        }
    }
}

/// Whether the replica stopped planning because it is shutting down (it ends the stream with
/// its best plan and `SERVER_SHUTDOWN`).
fn went_away(f: &v1::PlanFinished) -> bool {
    f.reason == v1::StopReason::ServerShutdown as i32
}

/// `request` with its budget lowered to what is left of it since `started` (at least a
/// quarter); unchanged when it has none (the server's default).
fn with_budget_left(request: &v1::PlanRequest, started: Instant) -> v1::PlanRequest {
    let mut r = request.clone();
    if let Some(o) = r.options.as_mut().filter(|o| o.budget_ms > 0) {
        let spent = started.elapsed().as_millis() as u64;
        o.budget_ms = o
            .budget_ms
            .saturating_sub(spent)
            .max(o.budget_ms / 4)
            .max(1);
    }
    r
}

/// The final message, carrying the cheapest of its own plan and `earlier` ones (from attempts
/// cut short): a retry that found nothing better does not lose what was found before.
pub(crate) fn keep_best(mut f: v1::PlanFinished, earlier: &[v1::Plan]) -> v1::PlanFinished {
    let own = f.plan.as_ref().map_or(f64::INFINITY, |p| p.cost);
    let best = earlier
        .iter()
        .filter(|p| p.cost < own && p.cost < f.initial_cost)
        .min_by(|a, b| a.cost.total_cmp(&b.cost));
    if let Some(p) = best {
        f.plan = Some(p.clone());
        let planned = [
            v1::PlannerStatus::ExactSolution as i32,
            v1::PlannerStatus::ApproximateSolution as i32,
        ];
        if !planned.contains(&f.status) {
            f.status = v1::PlannerStatus::ApproximateSolution as i32;
        }
    }
    f
}

/// One stream, its improvements (times shifted by `offset`, s) added to `got`.
async fn stream_plan_once(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
    offset: f64,
    got: &mut Streamed,
) -> Result<Option<v1::PlanFinished>, tonic::Status> {
    let mut stream = client.plan(request).await?.into_inner();
    while let Some(update) = stream.message().await? {
        match update.update {
            Some(v1::plan_update::Update::Improved(i)) => {
                let cost = i.plan.as_ref().map_or(f64::NAN, |p| p.cost);
                got.improvements.push((offset + i.elapsed_s, cost));
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {cost:.4}  pushes {}  nodes {}  {:.0} ms",
                        i.plan.as_ref().map_or(0, |p| p.steps.len()),
                        i.nodes,
                        (offset + i.elapsed_s) * 1e3
                    ));
                }
                got.plans.extend(i.plan);
            }
            Some(v1::plan_update::Update::Progress(p)) => {
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {:.4}  nodes {}  {:.0} ms",
                        p.best_cost,
                        p.nodes,
                        (offset + p.elapsed_s) * 1e3
                    ));
                }
            }
            Some(v1::plan_update::Update::Finished(f)) => return Ok(Some(f)),
            None => {}
        }
    }
    Ok(None)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn plan_costing(cost: f64) -> v1::Plan {
        v1::Plan {
            cost,
            ..Default::default()
        }
    }

    #[test]
    fn a_retry_that_found_nothing_better_keeps_the_earlier_plan() {
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::Timeout as i32,
            initial_cost: 5.0,
            ..Default::default()
        };
        let kept = keep_best(f, &[plan_costing(3.0), plan_costing(2.0)]);
        assert_eq!(kept.plan.unwrap().cost, 2.0);
        assert_eq!(kept.status, v1::PlannerStatus::ApproximateSolution as i32);
        // Its own plan, when better, stays, and so does its status.
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::ExactSolution as i32,
            initial_cost: 5.0,
            plan: Some(plan_costing(1.0)),
            ..Default::default()
        };
        let kept = keep_best(f, &[plan_costing(2.0)]);
        assert_eq!(kept.plan.unwrap().cost, 1.0);
        assert_eq!(kept.status, v1::PlannerStatus::ExactSolution as i32);
        // A plan no better than the start is no plan.
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::NoImprovement as i32,
            initial_cost: 5.0,
            ..Default::default()
        };
        assert!(keep_best(f, &[plan_costing(5.0)]).plan.is_none());
    }

    #[test]
    fn a_retry_gets_what_is_left_of_the_budget_and_at_least_a_quarter() {
        let r = |budget_ms| v1::PlanRequest {
            options: Some(v1::PlannerOptions {
                budget_ms,
                ..Default::default()
            }),
            ..Default::default()
        };
        let budget = |r: v1::PlanRequest| r.options.unwrap().budget_ms;
        let now = Instant::now();
        assert!(budget(with_budget_left(&r(10_000), now)) > 9_000);
        let long_ago = now - Duration::from_secs(60);
        assert_eq!(budget(with_budget_left(&r(1000), long_ago)), 250);
        assert_eq!(
            budget(with_budget_left(&r(0), long_ago)),
            0,
            "the server's default"
        );
    }
}
