//! What `run.json` holds: every executed push, every plan asked for, the summary. These are
//! the file's types; the loop itself works on typed plans ([`super::proposal::Proposal`]).

use crate::scenario::{ModelsFile, Pose};
use serde::Serialize;
use std::collections::BTreeMap;

/// One executed push.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    /// Which plan it came from (0: the first), `plan` in run.json.
    #[serde(rename = "plan")]
    pub from_plan: usize,
    /// The object pushed.
    pub object: String,
    /// The primitive's name.
    pub primitive: String,
    /// The share of the primitive's full push executed, in (0, 1] (1: a whole push).
    pub fraction: f64,
    /// The pushed object's pose predicted one push ahead, from where it was observed before
    /// the push (Eq. 7 with the learned mean).
    pub predicted: Pose,
    /// The objective the plan predicted after this push (compounded from the plan's start).
    pub planned_cost: f64,
    /// Every object's observed pose after the push.
    pub observed: BTreeMap<String, Pose>,
    /// The objective at the observed state.
    pub observed_cost: f64,
    /// How far the pushed object landed from the one-push prediction (m).
    pub drift: f64,
    /// …and how far it turned from it (rad).
    pub turn_error: f64,
    /// True if a replan followed this push.
    pub replan: bool,
    /// True for a correction: a push toward the same waypoint as the push before, which had
    /// left its object short of it.
    pub correction: bool,
}

/// One plan the planner returned.
#[derive(Clone, Debug, Serialize)]
pub struct PlanRecord {
    /// Pushes executed before it was asked for.
    pub after_pushes: usize,
    /// Why it was asked for.
    pub why: String,
    /// The planner's status (`PlannerStatus` name).
    pub status: String,
    /// Why the planner stopped.
    pub reason: String,
    /// Pushes (of the plan, or executed in the run).
    pub pushes: usize,
    /// The plan's predicted cost at its end.
    pub predicted_cost: f64,
    /// True when the plan heads for a different target arrangement than the one kept.
    pub switched_target: bool,
    /// The planner's Monte Carlo estimate that the plan, run open loop, stays valid and ends
    /// within `reliability_tolerance` of its predicted cost.
    pub reliability: Option<f64>,
    /// The cost tolerance of `reliability`.
    pub reliability_tolerance: Option<f64>,
    /// Plans the stream carried (improvements and the final one) that the loop chose among.
    pub candidates: usize,
    /// The highest predicted cost on the adopted plan's path.
    pub peak_cost: f64,
    /// Why the cheapest plan outside the loop's cost envelope was refused, if one was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    /// True when a plan that switched target was priced out by one toward the kept target.
    pub kept_over_switch: bool,
    /// For an invalid start: the objects in a broken constraint (off the table or touching).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub culprits: Vec<String>,
    /// Wall time of the request, seconds.
    pub seconds: f64,
}

/// The one-screen summary and `run.json`'s headline figures.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// Pushes (of the plan, or executed in the run).
    pub pushes: usize,
    /// Plans after the first.
    pub replans: usize,
    /// Of the pushes, corrections toward a waypoint an earlier push fell short of.
    pub corrections: usize,
    /// The observed start's cost.
    pub initial_cost: f64,
    /// The final observed state's cost, judged by `Planner.Evaluate`.
    pub final_cost: f64,
    /// The predicted cost of the target arrangement kept at the end.
    pub target_cost: f64,
    /// Of the observed state at the end.
    pub final_valid: bool,
    /// Pushes spent learning the models.
    pub learn_pushes: usize,
    /// Wall time spent learning, seconds.
    pub learn_seconds: f64,
    /// Wall time spent waiting for plans, seconds.
    pub plan_seconds: f64,
    /// Wall time spent executing pushes on the bridge, seconds.
    pub execute_seconds: f64,
    /// Why the loop stopped.
    pub stop: String,
    /// The rule that stopped it, one word (`converged`, `good-enough`, `plateau`, `stalled`…).
    pub stop_rule: String,
    /// Pushes spent after the stop to bring the cost back under the start's.
    pub retreat_pushes: usize,
    /// The cost of the sim's true final poses (`final_true_poses`), by the planner's
    /// `Evaluate`: what really happened, where `final_cost` is what the loop observed. Absent
    /// on a bridge without ground truth.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_final_cost: Option<f64>,
    /// Whether the true final poses are valid (Eq. 4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_final_valid: Option<bool>,
}

/// `run.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    #[serde(flatten)]
    /// The headline figures.
    pub summary: Summary,
    /// Every object as observed at the start.
    pub initial_observed_poses: BTreeMap<String, Pose>,
    /// Every object as observed at the end.
    pub final_observed_poses: BTreeMap<String, Pose>,
    /// The target arrangement kept at the end.
    pub target_poses: BTreeMap<String, Pose>,
    /// Every push executed, in order.
    pub steps: Vec<StepRecord>,
    /// Every plan asked for, in order.
    pub plans: Vec<PlanRecord>,
    /// The models the run planned with.
    pub models: ModelsFile,
    /// The sim's true poses at the end (`Observe` with `ground_truth`), to judge a run by what
    /// really happened rather than by what was observed; absent on a real robot's bridge.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_true_poses: Option<BTreeMap<String, Pose>>,
    /// What the camera saw, with `--observe camera`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<crate::sight::CameraTally>,
    /// The camera's last picture and its reading, for the report (not in `run.json`).
    #[serde(skip)]
    pub snapshot: Option<crate::sight::Snapshot>,
}

/// The one-screen summary.
pub fn format_summary(s: &Summary) -> String {
    format!(
        "{}: {} pushes ({} corrections), {} replans, cost {:.4} -> {:.4} (observed, {}; target {:.4}), stopped: {}\n  learning {:.1} s ({} pushes), planning {:.2} s, executing {:.2} s\n",
        s.scenario,
        s.pushes,
        s.corrections,
        s.replans,
        s.initial_cost,
        s.final_cost,
        if s.final_valid { "valid" } else { "INVALID" },
        s.target_cost,
        s.stop,
        s.learn_seconds,
        s.learn_pushes,
        s.plan_seconds,
        s.execute_seconds
    )
}
