//! `taskspace run`: the paper's whole experiment in a closed loop — learn the models, plan
//! toward the objective, execute on the bridge push by push, and repair the plan from the
//! observed state when it no longer reaches its target.
//!
//! The loop keeps the goal: the first plan commits to a target arrangement (its predicted end)
//! and every replan sends that target back, so the planner repairs toward it — warm-started
//! from the pushes not yet executed — instead of starting over. Feedback comes from
//! re-predicting the remaining plan from each *observed* state (one-push predictions are good
//! to a few mm; compounded chains are not): the loop replans only when that re-prediction
//! breaks the constraints or no longer reaches the target within tolerance, and it stops when
//! the observed cost is within tolerance of the target or no plan is predicted to gain more.
//!
//! What the loop promises about cost:
//! - every plan it begins stays inside the cost envelope (`envelope.rs`): its path climbs
//!   above the observed cost by at most [`RunSettings::envelope`] × the gain it promises, and a
//!   path that climbs above the start's cost is begun only when the pushes left (less the
//!   retreat's reserve) can finish it;
//! - of the plans a planner streams it takes the one with the lowest expected end cost, its
//!   Monte Carlo reliability weighing its end against its climb, and a switch to another
//!   arrangement only when that beats the best plan toward the kept target (`choice.rs`);
//! - it stops at a state it chose — converged, or [`RunSettings::good_enough`] of the gap
//!   closed when a replan is due — or, on a plateau, when no reliable plan improves on it;
//!   any other stop (a stall, a budget, no gain) that leaves the observed cost above the
//!   start's is followed by a retreat of descent pushes from the reserve.

mod choice;
mod envelope;
mod episode;
mod judge;
pub mod proposal;
pub mod record;
pub mod stop;

use crate::plan::QuerySettings;
use crate::scenario::{ModelsFile, Scenario};
use crate::transport::Conn as Channel;
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;
use taskspace_proto::v1::planner_client::PlannerClient;

pub use envelope::EXECUTION_OVERHEAD;
pub use record::{PlanRecord, RunRecord, StepRecord, Summary, format_summary};
pub use stop::{Stop, Why};

/// Room the loop's plans keep from edges and other objects, for the pushes that land off
/// their prediction (m). Feedback re-aims every push from the observed pose, so execution error
/// does not pile up along a plan and the margin need only cover a push or two of it: a wider
/// one makes longer plans, a narrower one leaves objects touching at the end (the sweep that
/// chose it: docs/design.md, "The loop's clearances").
pub const EXECUTION_CLEARANCE: f64 = 0.0075;

/// Room the pushes the loop executes must keep (m): a third of what its plans keep, so an
/// object that landed a few millimetres toward a neighbour can still follow a route planned at
/// [`EXECUTION_CLEARANCE`] from it — with the plans' clearance that route would be blocked.
pub const FEEDBACK_CLEARANCE: f64 = 0.0025;

/// How deep a violation of Eq. 4 in an observation may be and still be taken for camera noise
/// (m): three times the bridge's default 1 mm. Two touching plates are seen overlapping half
/// the time, and taking such an observation for the world's state would cost a planner call
/// and a recovery push that can knock an object off its path.
pub const OBSERVATION_TOLERANCE: f64 = 0.003;

/// A first plan is deepened when it gains less than this share of the way from the start's
/// cost to the known minimum.
pub const DEEPEN_SHARE: f64 = 0.8;

/// Time the loop gives basin hopping for the known minimum, ms.
pub const KNOWN_MINIMUM_MS: u64 = 100;

/// The bridge's push distance when its settings give none (m), as `SimSettings.push_distance`
/// documents: a step of fraction f is executed as a push of f × this.
pub const DEFAULT_PUSH_DISTANCE: f64 = 0.05;

/// How the loop runs.
#[derive(Clone, Debug)]
pub struct RunSettings {
    /// The first plan query (its budget, stall window, seed, clearance); replans derive theirs
    /// from it.
    pub query: QuerySettings,
    /// Budget of each repair, ms: a repair that reaches the kept target returns at once.
    pub repair_budget_ms: u64,
    /// Stall window of each repair, ms (`None`: none, e.g. for node-capped runs).
    pub repair_stall_ms: Option<u32>,
    /// Most pushes executed in all.
    pub push_budget: usize,
    /// Replan when one push lands this far from its one-push prediction (m): something
    /// unmodelled happened (a collision, a slip).
    pub drift_position: f64,
    /// …or turns this far from it (rad).
    pub drift_angle: f64,
    /// Repair when the best push toward the next waypoint still lands this far from it, in
    /// pushes (see the feedback in `next`).
    pub max_off_path: f64,
    /// After a push, an object still farther than this from its waypoint (in pushes) is pushed
    /// toward it again, rather than on to its next waypoint with the lag…
    pub on_path: f64,
    /// …up to this many times per waypoint (0: never).
    pub corrections: usize,
    /// Room every executed push keeps from edges and other objects (m); see
    /// [`FEEDBACK_CLEARANCE`].
    pub feedback_clearance: f64,
    /// Violations of Eq. 4 no deeper than this in an observation (m) are the camera's noise,
    /// not the world's state: the loop plans and pushes from the estimate that undoes them
    /// (see [`OBSERVATION_TOLERANCE`]).
    pub observation_tolerance: f64,
    /// Tolerance on the target's cost, as a share of the gain from the start's cost to the
    /// target's: the loop converges within it and repairs when the remaining plan would miss it.
    pub tolerance: f64,
    /// Least predicted gain, as a share of the tolerance, for a replan to be executed; below it
    /// the loop stops (no plan is predicted to lower the cost further).
    pub min_gain: f64,
    /// Whether repairs send the remaining pushes as a warm start.
    pub warm_start: bool,
    /// Whether the first plan is followed by a repair from the same start toward its target
    /// (on [`Self::straighten_budget_ms`]), adopted only when it reaches the target in fewer
    /// pushes. On by default (what it measured: docs/design.md, "The kept target").
    pub straighten: bool,
    /// Budget of the straighten repair, ms.
    pub straighten_budget_ms: u64,
    /// Whether a repair that does not reach the kept target is asked again with the first
    /// plan's budget before the loop executes the cheaper of the two.
    pub escalate: bool,
    /// Stop when this many pushes in a row have not lowered the best observed cost by the
    /// least gain: the cost is random-walking on execution noise.
    pub stall_pushes: usize,
    /// A repair is refused when one of its steps is predicted to raise the cost this many
    /// tolerances above the observed cost (a detour through disorder).
    pub detour: f64,
    /// Most plans (the first and the replans).
    pub max_plans: usize,
    /// How many times a first plan that gains less than [`DEEPEN_SHARE`] of the way to the
    /// known minimum (`Judge::known_minimum`) is asked again from scratch, each time on
    /// [`Self::deep_budget_ms`] and a new seed (0: never).
    pub deep_tries: usize,
    /// Budget of the deepened first plan, ms (the open-loop figure's 5 s less the first's 2).
    pub deep_budget_ms: u64,
    /// Stall window of the deepened first plan, ms.
    pub deep_stall_ms: Option<u32>,
    /// A repair whose Monte Carlo reliability is below this…
    pub low_reliability: f64,
    /// …is asked again with its clearance times this, and the better of the two by price is
    /// executed (1 or less: never).
    pub roomier: f64,
    /// "Good enough": the share of the gap from the start's cost to the best known minimum
    /// (the kept target's predicted cost, or the loop's own basin-hopping minimum where that
    /// is lower) at which the loop, when its plan ends or goes off,
    /// stops instead of replanning toward the rest. 1 or more: only convergence ends a run.
    pub good_enough: f64,
    /// How far above the observed cost an adopted plan's path may climb, as a share of the
    /// larger of the gain the plan promises and half the progress made (a detour round a
    /// blocker is paid for by what it gains; see `envelope.rs`).
    pub envelope: f64,
    /// Pushes of the budget kept back from planning for the retreat after a stop (at most a
    /// quarter of the budget).
    pub reserve: usize,
    /// The plateau rule: when the observed cost has stayed within tolerance of its best for
    /// this many pushes…
    pub plateau_pushes: usize,
    /// …a replan is executed only if its Monte Carlo reliability is at least this; else the
    /// loop stops on the plateau.
    pub plateau_reliability: f64,
    /// The bridge's settings for the run's world (noise, seed).
    pub sim: v1::SimSettings,
    /// What the loop reads the world from: the bridge's poses, or its camera and perception.
    pub sight: crate::sight::Sight,
    /// The camera's pixel, m (`None`: the bridge's default, 2 mm).
    pub pixel_size: Option<f64>,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            query: QuerySettings {
                budget_ms: 2000,
                stall_ms: Some(150),
                clearance: Some(EXECUTION_CLEARANCE),
                ..Default::default()
            },
            repair_budget_ms: 300,
            repair_stall_ms: Some(40),
            push_budget: 400,
            drift_position: 0.02,
            drift_angle: 0.25,
            max_off_path: 1.5,
            on_path: 0.5,
            corrections: 2,
            feedback_clearance: FEEDBACK_CLEARANCE,
            observation_tolerance: OBSERVATION_TOLERANCE,
            tolerance: 0.025,
            min_gain: 0.25,
            max_plans: 25,
            warm_start: true,
            straighten: true,
            straighten_budget_ms: 50,
            escalate: true,
            stall_pushes: 12,
            detour: 2.0,
            deep_tries: 2,
            deep_budget_ms: 3000,
            deep_stall_ms: Some(500),
            low_reliability: 0.05,
            roomier: 2.0,
            good_enough: 0.95,
            envelope: 1.0,
            reserve: 30,
            plateau_pushes: 24,
            plateau_reliability: 0.5,
            sim: v1::SimSettings::default(),
            sight: crate::sight::Sight::Poses,
            pixel_size: None,
        }
    }
}

/// The services the loop talks to.
pub struct Services {
    /// The planner service.
    pub planner: PlannerClient<Channel>,
    /// The sim / robot bridge.
    pub bridge: BridgeClient<Channel>,
}

/// Plans, executes and repairs on `scenario` with `models` until the observed cost reaches the
/// target, no plan gains, a budget runs out or an object is lost; the record is complete in
/// every case. `learn_pushes`/`learn_seconds` go into the summary.
pub async fn run_loop(
    services: &mut Services,
    scenario: &Scenario,
    models: &ModelsFile,
    settings: &RunSettings,
    learn: (usize, f64),
    bar: Option<&indicatif::ProgressBar>,
) -> anyhow::Result<RunRecord> {
    let mut episode = episode::Episode::start(services, scenario, models, settings, bar).await?;
    let stop = episode.run().await?;
    episode.finish(stop, learn).await
}
