//! Whole requests → what the core runs: a problem, planner options and limits.

use crate::error::{FieldError, clip, derived_finite, finite, non_negative, positive, required};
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
        check_cost(&objective, &start.poses)?;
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
        check_cost(&objective, &start.poses)?;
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
        taskspace_core::objective::ObjectiveError::EmptySelection { term, selectors } => {
            FieldError::new(
                format!("objective.terms[{term}].select"),
                format!("selectors {} match no movable object", clip(&selectors)),
            )
        }
        taskspace_core::objective::ObjectiveError::SpreadNeedsPairs { term, .. } => {
            FieldError::new(format!("objective.terms[{term}].select"), e.to_string())
        }
    })
}

/// The objective's cost at `poses` and every term's, checked finite: a request whose fields
/// are each in range must not make the planner compute with infinities.
fn check_cost(objective: &Objective, poses: &[taskspace_core::Pose]) -> Result<(), FieldError> {
    derived_finite("objective", "the cost at the start", objective.cost(poses))?;
    for (k, (_, c)) in objective.breakdown(poses).into_iter().enumerate() {
        derived_finite(
            format!("objective.terms[{k}]"),
            "the term's cost at the start",
            c,
        )?;
    }
    Ok(())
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
        options.epsilon = epsilon_from(e)?;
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
    let pusher_radius = length_at_most(
        "options.pusher_radius",
        pusher_radius,
        0.25,
        DEFAULT_PUSHER_RADIUS,
    )?;
    let clearance = length_at_most("options.clearance", clearance, 0.1, DEFAULT_CLEARANCE)?;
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

/// `options.epsilon`: finite, in [0, 1].
fn epsilon_from(e: f64) -> Result<f64, FieldError> {
    let e = finite("options.epsilon", e)?;
    if !(0.0..=1.0).contains(&e) {
        return Err(FieldError::new(
            "options.epsilon",
            format!("must lie in [0, 1], got {e}"),
        ));
    }
    Ok(e)
}

/// A length option: `default` when unset, else non-negative and at most `max` meters.
fn length_at_most(
    field: &str,
    value: Option<f64>,
    max: f64,
    default: f64,
) -> Result<f64, FieldError> {
    let Some(v) = value else {
        return Ok(default);
    };
    let v = non_negative(field, v)?;
    if v > max {
        return Err(FieldError::new(
            field,
            format!("must be at most {max} m, got {v}"),
        ));
    }
    Ok(v)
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

#[cfg(test)]
mod tests {
    use super::*;

    use crate::fixtures::two_disks_plan as request;

    fn error_of(f: impl FnOnce(&mut v1::PlanRequest)) -> FieldError {
        let mut r = request();
        f(&mut r);
        match PlanJob::try_from(&r) {
            Ok(_) => panic!("accepted"),
            Err(e) => e,
        }
    }

    fn table(r: &mut v1::PlanRequest) -> &mut v1::Table {
        r.scene.as_mut().unwrap().table.as_mut().unwrap()
    }

    #[test]
    fn the_request_is_valid() {
        PlanJob::try_from(&request()).unwrap();
    }

    #[test]
    fn a_table_whose_depth_overflows_is_refused_naming_the_field() {
        let e = error_of(|r| {
            let t = table(r);
            t.y_min = -1e308;
            t.y_max = 1e308;
        });
        assert!(e.field.starts_with("scene.table.y_"), "{e}");
        // Within the coordinate bound, the derived width is checked too (defence in depth).
        let e = crate::error::derived_finite("scene.table.x_max", "the width", 1e308 * 10.0)
            .unwrap_err();
        assert_eq!(e.field, "scene.table.x_max");
    }

    #[test]
    fn coordinates_beyond_the_physical_range_are_refused() {
        let e = error_of(|r| {
            r.scene.as_mut().unwrap().objects[0]
                .pose
                .as_mut()
                .unwrap()
                .x = 1e307
        });
        assert_eq!(e.field, "scene.objects[0].pose.x", "{e}");
        let e = error_of(|r| {
            r.objective.as_mut().unwrap().terms[0] = v1::Term {
                kind: v1::TermKind::Distance as i32,
                select: vec!["*".into()],
                weight: 1.0,
                target: Some(v1::Point2 { x: 1e308, y: 0.0 }),
                period: None,
            }
        });
        assert_eq!(e.field, "objective.terms[0].target.x", "{e}");
        let e = error_of(|r| r.objective.as_mut().unwrap().terms[0].weight = 1e300);
        assert_eq!(e.field, "objective.terms[0].weight", "{e}");
        let e = error_of(|r| {
            r.scene.as_mut().unwrap().objects[0].shape = Some(v1::Shape {
                kind: Some(v1::shape::Kind::Disk(v1::Disk { radius: 1e200 })),
            })
        });
        assert_eq!(e.field, "scene.objects[0].shape.disk.radius", "{e}");
    }

    #[test]
    fn long_ids_and_selectors_are_refused_and_never_echoed_whole() {
        let long = "x".repeat(16 * 1024);
        let e = error_of(|r| r.scene.as_mut().unwrap().objects[0].id = long.clone());
        assert_eq!(e.field, "scene.objects[0].id");
        assert!(e.to_string().len() < 200, "{e}");
        let e = error_of(|r| r.objective.as_mut().unwrap().terms[0].select[0] = long.clone());
        assert_eq!(e.field, "objective.terms[0].select[0]");
        assert!(e.to_string().len() < 200, "{e}");
        // At the limit an unknown selector is echoed clipped.
        let e = error_of(|r| {
            r.objective.as_mut().unwrap().terms[0].select[0] = format!("id:{}", "y".repeat(250))
        });
        assert!(
            e.to_string().len() < 200 && e.to_string().contains('…'),
            "{e}"
        );
        let e =
            error_of(|r| r.models[0].key = Some(v1::action_model::Key::ObjectId("z".repeat(200))));
        assert!(e.to_string().len() < 200, "{e}");
    }

    #[test]
    fn polygons_have_at_most_256_points() {
        let e = error_of(|r| {
            let n = 300;
            r.scene.as_mut().unwrap().objects[0].shape = Some(v1::Shape {
                kind: Some(v1::shape::Kind::Polygon(v1::Polygon {
                    points: (0..n)
                        .map(|i| {
                            let a = i as f64 / n as f64 * std::f64::consts::TAU;
                            v1::Point2 {
                                x: 0.05 * a.cos(),
                                y: 0.05 * a.sin(),
                            }
                        })
                        .collect(),
                })),
            })
        });
        assert_eq!(e.field, "scene.objects[0].shape.polygon.points", "{e}");
    }

    #[test]
    fn invalid_covariances_are_refused_with_the_field_path() {
        let e = error_of(|r| {
            r.models[0].primitives[2].covariance =
                vec![1e-4, 0.0, 0.0, 0.0, -1e-4, 0.0, 0.0, 0.0, 1e-4]
        });
        assert_eq!(e.field, "models[0].primitives[2].covariance[4]", "{e}");
    }

    #[test]
    fn a_model_given_twice_names_its_first_occurrence() {
        let e = error_of(|r| {
            let class = r.models[0].clone();
            let own = v1::ActionModel {
                key: Some(v1::action_model::Key::ObjectId("a".into())),
                ..class.clone()
            };
            r.models = vec![class.clone(), own.clone(), class];
        });
        assert_eq!(e.field, "models[2].class_name", "{e}");
        assert_eq!(
            e.reason, "class \"disk\" is given twice (first at models[0])",
            "{e}"
        );
        let e = error_of(|r| {
            let own = v1::ActionModel {
                key: Some(v1::action_model::Key::ObjectId("a".into())),
                ..r.models[0].clone()
            };
            r.models = vec![own.clone(), r.models[0].clone(), own];
        });
        assert_eq!(e.field, "models[2].object_id", "{e}");
        assert_eq!(
            e.reason, "object \"a\" is given twice (first at models[0])",
            "{e}"
        );
    }
}
