//! `taskspace run`: the paper's whole experiment in a closed loop — learn the models, plan
//! toward the objective, execute on the bridge step by step, and replan from the observed
//! state when the world drifts from the prediction or a plan ends before the objective stalls.

use crate::plan::Conn as Channel;
use crate::plan::{PlanSettings, stream_plan};
use crate::scenario::{ModelsFile, PoseSpec, Scenario};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;
use taskspace_proto::v1::planner_client::PlannerClient;

/// Room the loop's plans keep from edges and other objects, for the pushes that land off
/// their prediction (m).
pub const EXECUTION_CLEARANCE: f64 = 0.015;

/// How the loop runs.
#[derive(Clone, Debug)]
pub struct RunSettings {
    /// Planning settings of each (re)plan.
    pub plan: PlanSettings,
    /// Most pushes executed in all.
    pub push_budget: usize,
    /// Replan when an object is observed this far from its predicted position (m)…
    pub drift_position: f64,
    /// …or turned this far from its predicted orientation (rad).
    pub drift_angle: f64,
    /// Stop when a plan's execution lowers the observed cost by less than this.
    pub stall: f64,
    /// Most plans (the first and the replans).
    pub max_plans: usize,
    /// The bridge's settings for the run's world (noise, seed).
    pub sim: v1::SimSettings,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            plan: PlanSettings {
                budget_ms: 2000,
                ..Default::default()
            },
            push_budget: 400,
            drift_position: 0.02,
            drift_angle: 0.25,
            stall: 1e-3,
            max_plans: 25,
            sim: v1::SimSettings::default(),
        }
    }
}

/// One executed push.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    /// Which plan it came from (0: the first).
    pub plan: usize,
    pub object: String,
    pub primitive: String,
    /// The planner's predicted pose of the pushed object.
    pub predicted: PoseSpec,
    /// Every object's observed pose after the push.
    pub observed: BTreeMap<String, PoseSpec>,
    /// The objective at the observed state.
    pub observed_cost: f64,
    /// The largest position error of any object against the prediction (m).
    pub drift: f64,
    /// True if this push triggered a replan.
    pub replan: bool,
}

/// One plan the planner returned.
#[derive(Clone, Debug, Serialize)]
pub struct PlanRecord {
    /// Pushes executed before it was asked for.
    pub after_pushes: usize,
    pub status: String,
    pub pushes: usize,
    pub predicted_cost: f64,
    pub seconds: f64,
}

/// The one-screen summary and `run.json`'s headline figures.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub pushes: usize,
    pub replans: usize,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// Of the observed state at the end.
    pub final_valid: bool,
    pub learn_pushes: usize,
    pub learn_seconds: f64,
    pub plan_seconds: f64,
    pub execute_seconds: f64,
    pub stop: String,
}

/// `run.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    #[serde(flatten)]
    pub summary: Summary,
    pub initial_observed_poses: BTreeMap<String, PoseSpec>,
    pub final_observed_poses: BTreeMap<String, PoseSpec>,
    pub steps: Vec<StepRecord>,
    pub plans: Vec<PlanRecord>,
    pub models: ModelsFile,
}

/// The services the loop talks to.
pub struct Services {
    pub planner: PlannerClient<Channel>,
    pub bridge: BridgeClient<Channel>,
}

fn poses_of(o: &v1::Observation) -> BTreeMap<String, PoseSpec> {
    o.objects
        .iter()
        .filter_map(|x| {
            x.pose.map(|p| {
                (
                    x.id.clone(),
                    PoseSpec {
                        x: p.x,
                        y: p.y,
                        theta: p.theta,
                    },
                )
            })
        })
        .collect()
}

async fn evaluate(
    planner: &mut PlannerClient<Channel>,
    s: &Scenario,
    poses: &BTreeMap<String, PoseSpec>,
) -> anyhow::Result<v1::EvaluateResponse> {
    Ok(planner
        .evaluate(v1::EvaluateRequest {
            scene: Some(s.scene(Some(poses))),
            objective: Some(s.objective()),
        })
        .await?
        .into_inner())
}

/// Plans, executes and replans on `scenario` with `models` until the cost stalls, the push
/// budget runs out, or a plan cannot start. `learn_pushes`/`learn_seconds` go into the summary.
pub async fn run_loop(
    services: &mut Services,
    scenario: &Scenario,
    models: &ModelsFile,
    settings: &RunSettings,
    (learn_pushes, learn_seconds): (usize, f64),
    bar: Option<&indicatif::ProgressBar>,
) -> anyhow::Result<RunRecord> {
    let wire_models = models.to_wire("models")?;
    let created = services
        .bridge
        .create_world(v1::CreateWorldRequest {
            scene: Some(scenario.scene(None)),
            settings: Some(settings.sim),
        })
        .await?
        .into_inner();
    let world = created.world_id.clone();
    let mut observed = poses_of(&created.observation.unwrap_or_default());
    let initial_observed = observed.clone();
    let initial_cost = evaluate(&mut services.planner, scenario, &observed)
        .await?
        .cost;
    let (mut steps, mut plans) = (Vec::new(), Vec::new());
    let (mut plan_seconds, mut execute_seconds) = (0.0, 0.0);
    let mut stalls = 0;
    let mut recoveries = 0;
    let mut best = initial_cost;
    let stop = loop {
        if plans.len() >= settings.max_plans {
            break "plan limit".to_string();
        }
        if steps.len() >= settings.push_budget {
            break "push budget".to_string();
        }
        let mut plan_settings = settings.plan.clone();
        plan_settings.seed = settings.plan.seed.wrapping_add(plans.len() as u64);
        let request = crate::plan::request(
            scenario,
            wire_models.clone(),
            Some(&observed),
            &plan_settings,
        );
        let t = Instant::now();
        if let Some(b) = bar {
            b.set_message(format!("planning (plan {})", plans.len() + 1));
        }
        let plan = stream_plan(&mut services.planner, &scenario.name, request, None).await?;
        plan_seconds += t.elapsed().as_secs_f64();
        let index = plans.len();
        plans.push(PlanRecord {
            after_pushes: steps.len(),
            status: plan.status.clone(),
            pushes: plan.steps.len(),
            predicted_cost: plan.cost,
            seconds: plan.seconds,
        });
        if plan.status == "INVALID_START" {
            // Execution error left objects touching or over an edge; a push predicted to end
            // in a valid state gets the loop going again.
            let push = if recoveries < MAX_RECOVERIES {
                recovery_push(services, scenario, models, &observed).await?
            } else {
                None
            };
            let Some((object, primitive, predicted)) = push else {
                break "the observed state breaks the constraints".to_string();
            };
            recoveries += 1;
            let outcome = services
                .bridge
                .apply_primitive(v1::ApplyPrimitiveRequest {
                    world_id: world.clone(),
                    object_id: object.clone(),
                    primitive: taskspace_proto::models::primitive_to(primitive) as i32,
                    distance: None,
                })
                .await?
                .into_inner();
            observed = poses_of(&outcome.observation.unwrap_or_default());
            let observed_cost = evaluate(&mut services.planner, scenario, &observed)
                .await?
                .cost;
            let drift = observed.get(&object).map_or(f64::INFINITY, |o| {
                (o.x - predicted.x).hypot(o.y - predicted.y)
            });
            steps.push(StepRecord {
                plan: index,
                object,
                primitive: primitive.name().to_string(),
                predicted,
                observed: observed.clone(),
                observed_cost,
                drift,
                replan: true,
            });
            continue;
        }
        if plan.steps.is_empty() {
            break "no push lowers the cost".to_string();
        }
        let t = Instant::now();
        let mut expected = observed.clone();
        let mut cut_short = false;
        for step in &plan.steps {
            if steps.len() >= settings.push_budget {
                break;
            }
            let primitive = taskspace_core::Primitive::from_name(&step.primitive)
                .ok_or_else(|| anyhow::anyhow!("unknown primitive {}", step.primitive))?;
            if !next_push_is_safe(services, scenario, models, &observed, step).await? {
                cut_short = true;
                break;
            }
            let outcome = services
                .bridge
                .apply_primitive(v1::ApplyPrimitiveRequest {
                    world_id: world.clone(),
                    object_id: step.object.clone(),
                    primitive: taskspace_proto::models::primitive_to(primitive) as i32,
                    distance: None,
                })
                .await?
                .into_inner();
            observed = poses_of(&outcome.observation.unwrap_or_default());
            expected.insert(step.object.clone(), step.predicted);
            let (drift, turn) = drift(&expected, &observed);
            let replan = drift > settings.drift_position || turn > settings.drift_angle;
            let observed_cost = evaluate(&mut services.planner, scenario, &observed)
                .await?
                .cost;
            steps.push(StepRecord {
                plan: index,
                object: step.object.clone(),
                primitive: step.primitive.clone(),
                predicted: step.predicted,
                observed: observed.clone(),
                observed_cost,
                drift,
                replan,
            });
            if let Some(b) = bar {
                b.set_message(format!(
                    "push {} of plan {}: cost {observed_cost:.4}, drift {:.1} mm",
                    steps.len(),
                    index + 1,
                    drift * 1e3
                ));
            }
            if replan {
                break;
            }
        }
        execute_seconds += t.elapsed().as_secs_f64();
        let after = evaluate(&mut services.planner, scenario, &observed)
            .await?
            .cost;
        // A plan cut short by drift is replanned at once; only plans run to their end can
        // stall — when they no longer beat the best observed cost.
        let interrupted = cut_short || steps.last().is_some_and(|s| s.replan);
        if !interrupted {
            stalls = if best - after < settings.stall {
                stalls + 1
            } else {
                0
            };
        }
        best = best.min(after);
        if stalls >= 2 {
            break "the cost stalled".to_string();
        }
    };
    let end = evaluate(&mut services.planner, scenario, &observed).await?;
    let _ = services
        .bridge
        .close_world(v1::CloseWorldRequest { world_id: world })
        .await;
    let summary = Summary {
        scenario: scenario.name.clone(),
        pushes: steps.len(),
        replans: plans.len().saturating_sub(1),
        initial_cost,
        final_cost: end.cost,
        final_valid: end.valid,
        learn_pushes,
        learn_seconds,
        plan_seconds,
        execute_seconds,
        stop,
    };
    Ok(RunRecord {
        summary,
        initial_observed_poses: initial_observed,
        final_observed_poses: observed,
        steps,
        plans,
        models: models.clone(),
    })
}

/// Most recovery pushes in one run.
const MAX_RECOVERIES: usize = 5;

/// A push of one of the objects in a broken constraint whose predicted outcome is a valid
/// state, the cheapest such: `(object, primitive, predicted pose)`.
async fn recovery_push(
    services: &mut Services,
    scenario: &Scenario,
    models: &ModelsFile,
    observed: &BTreeMap<String, PoseSpec>,
) -> anyhow::Result<Option<(String, taskspace_core::Primitive, PoseSpec)>> {
    let now = evaluate(&mut services.planner, scenario, observed).await?;
    let mut culprits: Vec<String> = Vec::new();
    for v in &now.violations {
        for id in [&v.object_id, &v.other_id] {
            if scenario.objects.iter().any(|o| &o.id == id && o.movable) && !culprits.contains(id) {
                culprits.push(id.clone());
            }
        }
    }
    let mut best: Option<(f64, String, taskspace_core::Primitive, PoseSpec)> = None;
    for id in culprits {
        let class = scenario
            .objects
            .iter()
            .find(|o| o.id == id)
            .map_or("", |o| o.class.as_str());
        let Some(here) = observed.get(&id) else {
            continue;
        };
        for p in taskspace_core::Primitive::ALL {
            let Some(mean) = models.mean_of(&id, class, p.name()) else {
                continue;
            };
            let next = taskspace_core::Pose::new(here.x, here.y, here.theta).compose(
                &taskspace_core::Displacement {
                    dx: mean[0],
                    dy: mean[1],
                    dtheta: mean[2],
                },
            );
            let predicted = PoseSpec {
                x: next.x,
                y: next.y,
                theta: next.theta,
            };
            let mut trial = observed.clone();
            trial.insert(id.clone(), predicted);
            let e = evaluate(&mut services.planner, scenario, &trial).await?;
            if e.valid && best.as_ref().is_none_or(|b| e.cost < b.0) {
                best = Some((e.cost, id.clone(), p, predicted));
            }
        }
    }
    Ok(best.map(|(_, id, p, pose)| (id, p, pose)))
}

/// True when the next push, predicted from where its object is observed now (not where the
/// plan expected it), leads to a valid state: the plan's margin may have been eaten by
/// earlier pushes that landed off their prediction.
async fn next_push_is_safe(
    services: &mut Services,
    scenario: &Scenario,
    models: &ModelsFile,
    observed: &BTreeMap<String, PoseSpec>,
    step: &crate::plan::StepEntry,
) -> anyhow::Result<bool> {
    let class = scenario
        .objects
        .iter()
        .find(|o| o.id == step.object)
        .map_or("", |o| o.class.as_str());
    let (Some(mean), Some(here)) = (
        models.mean_of(&step.object, class, &step.primitive),
        observed.get(&step.object),
    ) else {
        return Ok(true);
    };
    let next = taskspace_core::Pose::new(here.x, here.y, here.theta).compose(
        &taskspace_core::Displacement {
            dx: mean[0],
            dy: mean[1],
            dtheta: mean[2],
        },
    );
    let mut trial = observed.clone();
    trial.insert(
        step.object.clone(),
        PoseSpec {
            x: next.x,
            y: next.y,
            theta: next.theta,
        },
    );
    Ok(evaluate(&mut services.planner, scenario, &trial)
        .await?
        .valid)
}

/// The largest position error (m) and turn error (rad) of any object against `expected`.
fn drift(
    expected: &BTreeMap<String, PoseSpec>,
    observed: &BTreeMap<String, PoseSpec>,
) -> (f64, f64) {
    expected
        .iter()
        .fold((0.0, 0.0), |(d, t), (id, e)| match observed.get(id) {
            Some(o) => (
                f64::max(d, (o.x - e.x).hypot(o.y - e.y)),
                f64::max(t, taskspace_core::pose::wrap_angle(o.theta - e.theta).abs()),
            ),
            None => (f64::INFINITY, f64::INFINITY),
        })
}

/// The one-screen summary.
pub fn format_summary(s: &Summary) -> String {
    format!(
        "{}: {} pushes, {} replans, cost {:.4} -> {:.4} (observed, {}), stopped: {}\n  learning {:.1} s ({} pushes), planning {:.1} s, executing {:.1} s\n",
        s.scenario,
        s.pushes,
        s.replans,
        s.initial_cost,
        s.final_cost,
        if s.final_valid { "valid" } else { "INVALID" },
        s.stop,
        s.learn_seconds,
        s.learn_pushes,
        s.plan_seconds,
        s.execute_seconds
    )
}
