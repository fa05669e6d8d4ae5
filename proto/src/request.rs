//! Whole requests → what the core runs: a problem, planner options and limits.

use crate::error::{FieldError, finite, non_negative, positive, required};
use crate::kept_target::kept_target_from;
use crate::models::models_from;
use crate::objective::terms_from;
use crate::scene::SceneParts;
use crate::v1;
use std::time::Duration;
use taskspace_core::constraints::DEFAULT_PUSHER_RADIUS;

/// Default clearance of pushes from the table's edge and from other objects (m).
pub const DEFAULT_CLEARANCE: f64 = 0.005;
use taskspace_core::{Configuration, Objective, Options, Problem, Scene};

/// A validated `PlanRequest`.
pub struct PlanJob {
    /// Scene, start, objective, models and constraints.
    pub problem: Problem,
    /// Planner settings.
    pub options: Options,
    /// Seed of the first worker's RNG.
    pub seed: u64,
    /// The request's time budget, if it gave one.
    pub budget: Option<Duration>,
    /// The request's node cap, if it gave one.
    pub max_nodes: Option<usize>,
    /// Stop when a plan reaches this cost.
    pub target_cost: Option<f64>,
    /// Stop when the best cost has not improved for this long.
    pub stall: Option<Duration>,
    /// Monte Carlo samples behind each plan's reliability (0: none).
    pub reliability_samples: usize,
    /// The cost tolerance of the reliability; `None`: the default for each plan.
    pub reliability_tolerance: Option<f64>,
}

/// Default Monte Carlo samples behind a plan's reliability.
pub const DEFAULT_RELIABILITY_SAMPLES: usize = 64;
/// Most Monte Carlo samples a request may ask for.
pub const MAX_RELIABILITY_SAMPLES: u32 = 4096;

impl TryFrom<&v1::PlanRequest> for PlanJob {
    type Error = FieldError;

    fn try_from(msg: &v1::PlanRequest) -> Result<Self, FieldError> {
        let v1::PlanRequest {
            scene,
            objective,
            models,
            options,
            target_poses,
            warm_start,
        } = msg;
        let SceneParts { scene, start } = SceneParts::try_from(required("scene", scene.as_ref())?)?;
        let objective = objective_for(&scene, required("objective", objective.as_ref())?)?;
        let models = models_from(&scene, models)?;
        let default = v1::PlannerOptions::default();
        let o = options.as_ref().unwrap_or(&default);
        let (options, pusher_radius, limits) = options_from(o)?;
        let mut problem = Problem::new(scene, start, objective, models, pusher_radius)
            .map_err(|e| FieldError::new("scene", e.to_string()))?;
        problem.set_clearance(limits.clearance);
        if let Some(kept) = kept_target_from(&problem.scene, target_poses, warm_start)? {
            problem
                .set_kept_target(kept)
                .map_err(|e| FieldError::new("target_poses", e.to_string()))?;
        }
        Ok(PlanJob {
            problem,
            options,
            seed: limits.seed,
            budget: limits.budget,
            max_nodes: limits.max_nodes,
            target_cost: limits.target_cost,
            stall: limits.stall,
            reliability_samples: limits.reliability_samples,
            reliability_tolerance: limits.reliability_tolerance,
        })
    }
}

/// A validated `EvaluateRequest`.
pub struct EvaluateJob {
    /// The scene.
    pub scene: Scene,
    /// The state to judge.
    pub state: Configuration,
    /// The objective, resolved against the scene.
    pub objective: Objective,
}

impl TryFrom<&v1::EvaluateRequest> for EvaluateJob {
    type Error = FieldError;

    fn try_from(msg: &v1::EvaluateRequest) -> Result<Self, FieldError> {
        let v1::EvaluateRequest { scene, objective } = msg;
        let SceneParts { scene, start } = SceneParts::try_from(required("scene", scene.as_ref())?)?;
        let objective = objective_for(&scene, required("objective", objective.as_ref())?)?;
        Ok(EvaluateJob {
            scene,
            state: start,
            objective,
        })
    }
}

fn objective_for(scene: &Scene, msg: &v1::Objective) -> Result<Objective, FieldError> {
    let specs = terms_from(msg)?;
    Objective::new(scene, &specs).map_err(|e| match e {
        taskspace_core::objective::ObjectiveError::EmptySelection { term, .. }
        | taskspace_core::objective::ObjectiveError::SpreadNeedsPairs { term, .. } => {
            FieldError::new(format!("objective.terms[{term}].select"), e.to_string())
        }
    })
}

struct Limits {
    clearance: f64,
    seed: u64,
    budget: Option<Duration>,
    max_nodes: Option<usize>,
    target_cost: Option<f64>,
    stall: Option<Duration>,
    reliability_samples: usize,
    reliability_tolerance: Option<f64>,
}

fn options_from(o: &v1::PlannerOptions) -> Result<(Options, f64, Limits), FieldError> {
    let v1::PlannerOptions {
        epsilon,
        rho_position_weight,
        rho_orientation_weight,
        disable_gradient_descent,
        gd_period,
        max_nodes,
        budget_ms,
        target_cost,
        seed,
        workers,
        pusher_radius,
        disable_shortcut,
        progress_interval_ms,
        clearance,
        stall_ms,
        reliability_samples,
        reliability_tolerance,
        min_fraction,
    } = *o;
    let mut options = Options::default();
    if let Some(f) = min_fraction {
        options.min_fraction = min_fraction_from(f)?;
    }
    if let Some(e) = epsilon {
        let e = finite("options.epsilon", e)?;
        if !(0.0..=1.0).contains(&e) {
            return Err(FieldError::new(
                "options.epsilon",
                format!("must lie in [0, 1], got {e}"),
            ));
        }
        options.epsilon = e;
    }
    if let Some(w) = rho_position_weight {
        options.position_weight = non_negative("options.rho_position_weight", w)?;
    }
    if let Some(w) = rho_orientation_weight {
        options.orientation_weight = non_negative("options.rho_orientation_weight", w)?;
    }
    if options.position_weight == 0.0 && options.orientation_weight == 0.0 {
        return Err(FieldError::new(
            "options.rho_position_weight",
            "rho needs a positive position or orientation weight",
        ));
    }
    options.gradient_descent = !disable_gradient_descent;
    if let Some(p) = gd_period {
        if p == 0 {
            return Err(FieldError::new("options.gd_period", "must be at least 1"));
        }
        options.gd_period = p as usize;
    }
    options.shortcut = !disable_shortcut;
    options.workers = workers.max(1) as usize;
    if let Some(ms) = progress_interval_ms {
        options.progress_interval = Duration::from_millis(ms.max(1) as u64);
    }
    let pusher_radius = match pusher_radius {
        Some(r) => {
            let r = non_negative("options.pusher_radius", r)?;
            if r > 0.25 {
                return Err(FieldError::new(
                    "options.pusher_radius",
                    format!("must be at most 0.25 m, got {r}"),
                ));
            }
            r
        }
        None => DEFAULT_PUSHER_RADIUS,
    };
    let clearance = match clearance {
        Some(c) => {
            let c = non_negative("options.clearance", c)?;
            if c > 0.1 {
                return Err(FieldError::new(
                    "options.clearance",
                    format!("must be at most 0.1 m, got {c}"),
                ));
            }
            c
        }
        None => DEFAULT_CLEARANCE,
    };
    // DIRECTGD's minima keep a little more room than pushes need, so they can be reached.
    options.descent.margin = options.descent.margin.max(clearance + 0.002);
    let target_cost = target_cost
        .map(|c| finite("options.target_cost", c))
        .transpose()?;
    let (reliability_samples, reliability_tolerance) =
        reliability_from(reliability_samples, reliability_tolerance)?;
    let limits = Limits {
        stall: stall_ms
            .filter(|&ms| ms > 0)
            .map(|ms| Duration::from_millis(ms as u64)),
        reliability_samples,
        reliability_tolerance,
        clearance,
        seed,
        budget: (budget_ms > 0).then(|| Duration::from_millis(budget_ms)),
        max_nodes: (max_nodes > 0).then_some(max_nodes.min(usize::MAX as u64) as usize),
        target_cost,
    };
    Ok((options, pusher_radius, limits))
}

/// `options.min_fraction`: finite, in (0, 1].
fn min_fraction_from(f: f64) -> Result<f64, FieldError> {
    let f = finite("options.min_fraction", f)?;
    if !(f > 0.0 && f <= 1.0) {
        return Err(FieldError::new(
            "options.min_fraction",
            format!("must lie in (0, 1] (1: whole pushes only), got {f}"),
        ));
    }
    Ok(f)
}

/// `options.reliability_samples` and `options.reliability_tolerance`, resolved.
fn reliability_from(
    reliability_samples: Option<u32>,
    reliability_tolerance: Option<f64>,
) -> Result<(usize, Option<f64>), FieldError> {
    let reliability_samples = match reliability_samples {
        Some(n) if n > MAX_RELIABILITY_SAMPLES => {
            return Err(FieldError::new(
                "options.reliability_samples",
                format!("must be at most {MAX_RELIABILITY_SAMPLES}, got {n}"),
            ));
        }
        Some(n) => n as usize,
        None => DEFAULT_RELIABILITY_SAMPLES,
    };
    let reliability_tolerance = reliability_tolerance
        .map(|t| positive("options.reliability_tolerance", t))
        .transpose()?;
    Ok((reliability_samples, reliability_tolerance))
}
