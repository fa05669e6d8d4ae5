//! The planner: TASK_SPACE_RRT with DIRECTGD and RRT-CONNECT (Sect. III-C, Fig. 4), anytime,
//! with plan shortcutting; one tree, or several in parallel streaming the global best.
//!
//! Its contract follows OMPL's: the caller passes a [`Termination`] condition, a seeded RNG
//! and an [`Observer`] for anytime results; the run ends with an [`Outcome`] whose
//! [`PlannerStatus`] says what was achieved — partial results are statuses, not errors.

mod arrange;
mod candidate;
mod connect;
mod descend;
pub mod direct_gd;
mod extend;
mod greedy;
mod land;
mod order;
mod pack;
pub mod repair;
pub mod restart;
pub mod route;
mod search;
pub mod shortcut;

use crate::constraints::Violation;
use crate::metric::{DEFAULT_ORIENTATION_WEIGHT, DEFAULT_POSITION_WEIGHT};
use crate::plan::Plan;
use crate::problem::Problem;
use crate::status::PlannerStatus;
use crate::termination::{StopReason, Termination};
use crate::tolerance::COST_EPS;
use direct_gd::DescentSettings;
use rand::{RngCore, SeedableRng};
use route::RouteSettings;
use search::Search;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The default least fraction of a push a plan's step may carry ([`Options::min_fraction`]).
pub const DEFAULT_MIN_FRACTION: f64 = 0.1;

/// Planner settings (the request's options, resolved to values).
#[derive(Clone, Debug)]
pub struct Options {
    /// Probability of sampling a random configuration rather than the DIRECTGD state (Fig. 4).
    pub epsilon: f64,
    /// Weight of position error in ρ (Eq. 11).
    pub position_weight: f64,
    /// Weight of orientation error in ρ (Eq. 11).
    pub orientation_weight: f64,
    /// Whether DIRECTGD and RRT-CONNECT guide the tree.
    pub gradient_descent: bool,
    /// Extensions between DIRECTGD rounds.
    pub gd_period: usize,
    /// Settings of each descent.
    pub descent: DescentSettings,
    /// Probability that a DIRECTGD round descends from a perturbation of the best minimum
    /// found so far (a multi-start, basin-hopping restart) rather than from a tree node.
    pub restart_probability: f64,
    /// How much a longer plan must gain per extra push to replace a shorter one, as a
    /// fraction of the shorter plan's gain over the start (0: any cheaper plan wins).
    pub push_penalty: f64,
    /// Bounds of RRT-CONNECT's per-object route searches.
    pub route: RouteSettings,
    /// The least fraction of a primitive's full length a planned push may carry, in (0, 1]:
    /// LAND ends plans with such pushes to put objects exactly at the minimum, and EXTEND takes
    /// them where no whole push comes closer to its sample. 1: whole pushes only, as in the
    /// paper.
    pub min_fraction: f64,
    /// Whether plans are shortcut before they are reported.
    pub shortcut: bool,
    /// Least time between two reported improvements.
    pub improve_interval: Duration,
    /// Time between progress reports.
    pub progress_interval: Duration,
    /// Independent trees planned in parallel.
    pub workers: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            epsilon: 0.8,
            position_weight: DEFAULT_POSITION_WEIGHT,
            orientation_weight: DEFAULT_ORIENTATION_WEIGHT,
            gradient_descent: true,
            gd_period: 50,
            descent: DescentSettings::default(),
            restart_probability: 0.7,
            push_penalty: 0.001,
            route: RouteSettings::default(),
            min_fraction: DEFAULT_MIN_FRACTION,
            shortcut: true,
            improve_interval: Duration::from_millis(5),
            progress_interval: Duration::from_millis(100),
            workers: 1,
        }
    }
}

/// Counters reported with anytime results.
#[derive(Clone, Copy, Debug)]
pub struct Stats {
    /// Nodes in the tree (summed over workers in the outcome).
    pub nodes: usize,
    /// Best cost so far.
    pub best_cost: f64,
    /// Time since the planner started.
    pub elapsed: Duration,
}

/// Receives anytime results while the planner runs (from the planner's threads).
pub trait Observer: Sync {
    /// A plan cheaper than every plan reported before.
    fn improved(&self, plan: &Plan, stats: &Stats);
    /// Periodic progress.
    fn progress(&self, stats: &Stats);
}

/// An observer that ignores everything.
pub struct Silent;

impl Observer for Silent {
    fn improved(&self, _: &Plan, _: &Stats) {}
    fn progress(&self, _: &Stats) {}
}

/// The result of a planning run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// What was achieved.
    pub status: PlannerStatus,
    /// Why the planner stopped.
    pub reason: StopReason,
    /// The best plan (empty when nothing lowers the cost or the start is invalid).
    pub plan: Plan,
    /// Nodes grown, over all workers.
    pub nodes: usize,
    /// Wall time.
    pub elapsed: Duration,
    /// The objective at the start.
    pub initial_cost: f64,
    /// The start's broken constraints, for [`PlannerStatus::InvalidStart`].
    pub violations: Vec<Violation>,
}

/// Plans with one tree, drawing randomness from `rng`: the same problem, options and seed give
/// the same plan when the run ends on its node cap.
pub fn plan(
    problem: &Problem,
    options: &Options,
    termination: &Termination,
    rng: &mut dyn RngCore,
    observer: &dyn Observer,
) -> Outcome {
    let started = Instant::now();
    if let Some(outcome) = invalid_start(problem, started) {
        return outcome;
    }
    let mut search = Search::new(problem, options, termination, rng, observer);
    let (reason, plan) = search.run();
    let run = Run {
        reason,
        nodes: search.nodes(),
        searched: search.searched(),
    };
    finish(problem, termination, run, plan, started)
}

/// Plans with `options.workers` independent trees on as many threads, seeded `seed`,
/// `seed + 1`, …; the observer sees only improvements on the best plan of all. With one worker
/// this is [`plan`] with a ChaCha8 generator seeded `seed`.
pub fn plan_parallel(
    problem: &Problem,
    options: &Options,
    termination: &Termination,
    seed: u64,
    observer: &dyn Observer,
) -> Outcome {
    let workers = options.workers.max(1);
    if workers == 1 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        return plan(problem, options, termination, &mut rng, observer);
    }
    let started = Instant::now();
    if let Some(outcome) = invalid_start(problem, started) {
        return outcome;
    }
    let global = GlobalBest {
        inner: observer,
        best: Mutex::new(f64::INFINITY),
    };
    let results: Vec<(StopReason, Plan, usize, bool)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|k| {
                let global = &global;
                scope.spawn(move || {
                    let mut rng =
                        rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64));
                    let mut search = Search::new(problem, options, termination, &mut rng, global);
                    let (reason, plan) = search.run();
                    (reason, plan, search.nodes(), search.searched())
                })
            })
            .collect();
        // A worker's panic is raised again here, so the caller's guard (the server's
        // catch_unwind) sees it instead of a plan from the surviving workers.
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let nodes = results.iter().map(|r| r.2).sum();
    let searched = results.iter().any(|r| r.3);
    let reason = results
        .iter()
        .map(|r| r.0)
        .find(|r| *r == StopReason::Cancelled)
        .unwrap_or_else(|| results.first().map_or(StopReason::Budget, |r| r.0));
    let plan = results
        .into_iter()
        .map(|r| r.1)
        .min_by(|a, b| a.cost.total_cmp(&b.cost).then(a.len().cmp(&b.len())))
        .unwrap_or_else(|| Plan::empty(problem));
    let run = Run {
        reason,
        nodes,
        searched,
    };
    finish(problem, termination, run, plan, started)
}

/// How a search (or all workers) ended.
struct Run {
    reason: StopReason,
    nodes: usize,
    /// Whether the search finished its first round before it stopped.
    searched: bool,
}

fn invalid_start(problem: &Problem, started: Instant) -> Option<Outcome> {
    let violations = problem.constraints.violations(&problem.start.poses);
    if violations.is_empty() {
        return None;
    }
    let plan = Plan::empty(problem);
    Some(Outcome {
        status: PlannerStatus::InvalidStart,
        reason: StopReason::NotStarted,
        initial_cost: plan.cost,
        plan,
        nodes: 0,
        elapsed: started.elapsed(),
        violations,
    })
}

fn finish(
    problem: &Problem,
    termination: &Termination,
    run: Run,
    plan: Plan,
    started: Instant,
) -> Outcome {
    let Run {
        reason,
        nodes,
        searched,
    } = run;
    let initial_cost = problem.objective.cost(&problem.start.poses);
    let improved = plan.cost < initial_cost - COST_EPS;
    let plan = if improved { plan } else { Plan::empty(problem) };
    let status = if reason == StopReason::Cancelled {
        PlannerStatus::Cancelled
    } else if termination.target_cost().is_some_and(|t| plan.cost <= t) {
        PlannerStatus::ExactSolution
    } else if improved {
        PlannerStatus::ApproximateSolution
    } else if searched {
        PlannerStatus::NoImprovement
    } else {
        PlannerStatus::Timeout
    };
    Outcome {
        status,
        reason,
        plan,
        nodes,
        elapsed: started.elapsed(),
        initial_cost,
        violations: Vec::new(),
    }
}

/// Forwards only improvements on the best plan reported by any worker.
struct GlobalBest<'a> {
    inner: &'a dyn Observer,
    best: Mutex<f64>,
}

impl Observer for GlobalBest<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let mut best = self.best.lock().unwrap_or_else(|e| e.into_inner());
        if plan.cost < *best {
            *best = plan.cost;
            self.inner.improved(plan, stats);
        }
    }

    fn progress(&self, stats: &Stats) {
        self.inner.progress(stats);
    }
}
