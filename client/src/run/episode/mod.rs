//! One run of the loop: the world, the kept target, the remaining plan, and the record.
//!
//! The run's state is grouped by purpose in the structs below. The loop's steps are in the
//! files beside this one: what to push next, by feedback, and the retreat after a stop
//! (`next.rs`); executing a push and reading the world after it (`execute.rs`); asking the
//! planner again, and when (`replan.rs`); choosing among and adopting what it proposed
//! (`adopt.rs`); and the record at the end (`finish.rs`).

mod adopt;
mod execute;
mod finish;
mod next;
mod replan;

use super::judge::Judge;
use super::proposal::{PlannedStep, Proposal};
use super::record::{PlanRecord, StepRecord};
use super::stop::{Stop, Why};
use super::{RunSettings, Services};
use crate::scenario::{ModelsFile, Pose, Scenario};
use crate::sight::Eyes;
use execute::Landing;
use indicatif::ProgressBar;
use next::Next;
use std::collections::{BTreeMap, VecDeque};
use taskspace_proto::v1;

/// The loop stops as stalled, plan or no plan, when this many stall windows
/// ([`RunSettings::stall_pushes`]) of pushes and [`LIVELOCK_PLANS`] plans passed without a new
/// best observed cost: long plans may climb for a while, but not through plan after plan.
const LIVELOCK_STALLS: usize = 5;

/// See [`LIVELOCK_STALLS`].
const LIVELOCK_PLANS: usize = 6;

/// Every object's pose, by id.
type Poses = BTreeMap<String, Pose>;

/// What the run was given, besides its services and settings.
struct Given<'a> {
    /// The scenario run.
    scenario: &'a Scenario,
    /// The models the loop plans and predicts with…
    models: &'a ModelsFile,
    /// …as every request carries them.
    wire_models: Vec<v1::ActionModel>,
    /// Where the loop shows what it is doing, if anywhere.
    bar: Option<&'a ProgressBar>,
}

/// The run's world on the bridge, and what the loop knows of it.
struct World {
    /// The bridge's id of the world.
    id: String,
    /// How the loop reads the world: the bridge's poses or the camera.
    eyes: Eyes,
    /// What the camera saw last: recorded, and judged at the end.
    seen: Poses,
    /// What it stands for ([`Judge::estimate`]): what the loop plans and pushes from.
    observed: Poses,
}

/// Where the run began.
struct Start {
    /// The start as seen: the record's initial poses.
    seen: Poses,
    /// What the start's observation stands for: where the retreat heads when descent cannot.
    estimated: Poses,
    /// The cost of the estimated start.
    cost: f64,
    /// The known minimum from the start (`Judge::known_minimum`), once asked for.
    known_minimum: Option<f64>,
}

/// The target arrangement the loop keeps: the start, until a plan commits the loop to one.
struct KeptTarget {
    /// Every movable object's pose in it.
    poses: Poses,
    /// Its predicted cost.
    cost: f64,
    /// True once a plan has committed the loop to a target.
    committed: bool,
}

/// The plan being executed, push by push.
#[derive(Default)]
struct Course {
    /// Its pushes not yet executed.
    remaining: VecDeque<PlannedStep>,
    /// The index of its record in the run's plans.
    record: usize,
    /// Correction pushes spent on the current waypoint.
    corrections: usize,
    /// True while the remaining plan is a recovery push, to be executed from an invalid state.
    recovering: bool,
    /// Recovery pushes in the run so far.
    recoveries: usize,
    /// The push count when the remaining plan ran out and polishing began.
    polish_from: Option<usize>,
}

impl Course {
    /// Follows `steps` from the first: no correction spent, not recovering, not polishing.
    fn follow(&mut self, steps: Vec<PlannedStep>) {
        self.corrections = 0;
        self.remaining = steps.into();
        self.recovering = false;
        self.polish_from = None;
    }
}

/// A proposal with the index of its record in the run's plans.
struct Recorded {
    /// The plan proposed.
    proposal: Proposal,
    /// Its record's index.
    record: usize,
}

/// The plans asked for again before one is adopted.
#[derive(Default)]
struct Reasking {
    /// A plan held while it is asked again — a short repair that missed the kept target
    /// (escalated), an unreliable one (roomier), or a shallow first plan (deepened): the
    /// cheaper of the two by price is adopted.
    held: Option<Recorded>,
    /// First plans deepened so far ([`RunSettings::deep_tries`]).
    deepened: usize,
}

/// The best observed cost, and the push and plan counts when it was reached.
#[derive(Clone, Copy, Debug)]
struct Best {
    /// The cost.
    cost: f64,
    /// Pushes executed when it was reached.
    at_push: usize,
    /// Plans asked for when it was reached.
    at_plan: usize,
}

/// What the run's record will hold, as it grows.
#[derive(Default)]
struct Log {
    /// Every push executed.
    steps: Vec<StepRecord>,
    /// Every plan asked for.
    plans: Vec<PlanRecord>,
    /// Pushes spent retreating after the stop.
    retreat_pushes: usize,
    /// Wall time spent waiting for plans, seconds.
    plan_seconds: f64,
    /// Wall time spent executing pushes on the bridge, seconds.
    execute_seconds: f64,
}

/// The loop's state.
pub(super) struct Episode<'a> {
    /// The planner and the bridge.
    services: &'a mut Services,
    /// How the loop runs.
    settings: &'a RunSettings,
    /// The scenario, its models and the progress bar.
    given: Given<'a>,
    /// The loop's own predictions and costs ([`Judge`]).
    judge: Judge,
    /// The world and what the loop sees of it.
    world: World,
    /// Where the run began.
    start: Start,
    /// The target arrangement kept.
    target: KeptTarget,
    /// The plan being executed.
    course: Course,
    /// Plans held while the planner is asked again.
    reask: Reasking,
    /// The best observed cost so far.
    best: Best,
    /// The record, as it grows.
    log: Log,
}

impl<'a> Episode<'a> {
    /// Creates the run's world on the bridge and observes its start.
    pub(super) async fn start(
        services: &'a mut Services,
        scenario: &'a Scenario,
        models: &'a ModelsFile,
        settings: &'a RunSettings,
        bar: Option<&'a ProgressBar>,
    ) -> anyhow::Result<Episode<'a>> {
        let wire_models = models.to_wire("models")?;
        let mut judge = Judge::new(&crate::plan::request(
            scenario,
            wire_models.clone(),
            None,
            &settings.query,
        ))?;
        judge.set_clearance(settings.feedback_clearance);
        let created = services
            .bridge
            .create_world(v1::CreateWorldRequest {
                scene: Some(scenario.scene(None)),
                settings: Some(settings.sim),
            })
            .await?
            .into_inner();
        let mut eyes = Eyes::new(settings.sight, &scenario.objects, settings.pixel_size);
        let seen = eyes
            .look(
                &mut services.bridge,
                &created.world_id,
                &created.observation.unwrap_or_default(),
            )
            .await?
            .poses;
        let observed = judge.estimate(&seen, settings.observation_tolerance);
        let initial_cost = judge.cost(&observed);
        Ok(Episode {
            services,
            settings,
            given: Given {
                scenario,
                models,
                wire_models,
                bar,
            },
            judge,
            start: Start {
                seen: seen.clone(),
                estimated: observed.clone(),
                cost: initial_cost,
                known_minimum: None,
            },
            target: KeptTarget {
                poses: observed.clone(),
                cost: initial_cost,
                committed: false,
            },
            world: World {
                id: created.world_id,
                eyes,
                seen,
                observed,
            },
            course: Course::default(),
            reask: Reasking::default(),
            best: Best {
                cost: initial_cost,
                at_push: 0,
                at_plan: 0,
            },
            log: Log::default(),
        })
    }

    /// Runs until a stop; a stop the loop did not choose (a stall, a budget, no gain) that left
    /// the observed cost above the start's is followed by the retreat.
    pub(super) async fn run(&mut self) -> anyhow::Result<Stop> {
        let stop = self.run_until_stop().await?;
        if !stop.chosen() && !matches!(stop, Stop::ObjectLost(_)) {
            self.retreat().await?;
        }
        Ok(stop)
    }

    /// The loop proper, until a stop.
    async fn run_until_stop(&mut self) -> anyhow::Result<Stop> {
        let first = if self.judge.valid(&self.world.observed) {
            Why::First
        } else {
            Why::InvalidState
        };
        if let Some(stop) = self.replan(first).await? {
            return Ok(stop);
        }
        loop {
            // The reserve stays for the retreat.
            let budget = self.settings.push_budget - self.reserve();
            if self.pushes() >= budget {
                return Ok(Stop::PushBudget);
            }
            // Replans that keep the cost where it is — an object that cannot follow its route,
            // repaired onto the same route again — are a livelock, not progress.
            if self.livelocked() {
                return Ok(Stop::Stalled);
            }
            if self.course.remaining.is_empty() {
                let pushes = self.pushes();
                let from = *self.course.polish_from.get_or_insert(pushes);
                if pushes >= from.max(self.best.at_push) + self.settings.stall_pushes {
                    return Ok(Stop::Stalled);
                }
            }
            if let Some(stop) = self.advance().await? {
                return Ok(stop);
            }
        }
    }

    /// One turn of the loop: the next push, executed — then corrected, or followed by a
    /// replan when it landed far from its prediction — or the replan it calls for instead;
    /// `Some` at a stop.
    async fn advance(&mut self) -> anyhow::Result<Option<Stop>> {
        match self.next() {
            Next::Done => Ok(Some(Stop::Converged)),
            Next::Replan(why) => self.replan(why).await,
            Next::Push(step) => {
                // A push toward a plan's waypoint (not a recovery or a polishing push).
                let tracked = !self.course.remaining.is_empty() && !self.course.recovering;
                match self.execute_step(&step).await? {
                    Landing::Stop(stop) => Ok(Some(stop)),
                    Landing::Surprise => self.replan(Why::Drift).await,
                    Landing::AsPredicted => {
                        if tracked {
                            self.correct(step);
                        }
                        Ok(None)
                    }
                }
            }
        }
    }

    /// The cost of the observed state.
    fn observed_cost(&self) -> f64 {
        self.judge.cost(&self.world.observed)
    }

    /// Pushes executed so far.
    fn pushes(&self) -> usize {
        self.log.steps.len()
    }

    /// True when many pushes and plans in a row have not lowered the best observed cost.
    fn livelocked(&self) -> bool {
        self.pushes() >= self.best.at_push + LIVELOCK_STALLS * self.settings.stall_pushes
            && self.log.plans.len() >= self.best.at_plan + LIVELOCK_PLANS
    }

    /// The tolerance on the target's cost.
    fn tolerance(&self) -> f64 {
        (self.settings.tolerance * (self.start.cost - self.target.cost).abs()).max(1e-3)
    }

    /// The least predicted gain worth a push or a plan.
    fn min_gain(&self) -> f64 {
        self.settings.min_gain * self.tolerance()
    }

    /// The pushes kept back for the retreat: [`RunSettings::reserve`], at most a quarter of
    /// the budget.
    fn reserve(&self) -> usize {
        self.settings.reserve.min(self.settings.push_budget / 4)
    }

    /// Share of the gap from the start's cost to the best known minimum — the kept target's
    /// cost, or the known minimum (`Judge::known_minimum`) where that is lower — that the
    /// observed state closed (1 when neither is cheaper than the start).
    fn gap_closed(&self) -> f64 {
        let best = self
            .start
            .known_minimum
            .map_or(self.target.cost, |k| k.min(self.target.cost));
        let gap = self.start.cost - best;
        if gap <= 0.0 {
            return 1.0;
        }
        (self.start.cost - self.observed_cost()) / gap
    }

    /// True when the observed state, valid as estimated and as seen, closed the user's share
    /// of the gap ([`RunSettings::good_enough`]).
    fn good_enough(&self) -> bool {
        self.target.committed
            && self.judge.valid(&self.world.observed)
            && self.judge.valid(&self.world.seen)
            && self.gap_closed() >= self.settings.good_enough
    }

    /// True when the observed cost has been within tolerance of its best for
    /// [`RunSettings::plateau_pushes`] pushes without a new best.
    fn plateaued(&self) -> bool {
        self.pushes() >= self.best.at_push + self.settings.plateau_pushes
            && self.observed_cost() <= self.best.cost + self.tolerance()
    }
}
