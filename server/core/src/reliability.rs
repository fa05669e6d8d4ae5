//! How far to trust a plan before executing it: a Monte Carlo estimate of the probability that
//! the plan, run open loop on objects that respond as the learned models say — each push's
//! displacement drawn from its model's Gaussian N(μ, Σ) (Eq. 9–10) rather than set to μ — keeps
//! every state valid (Eq. 4) and ends within a stated tolerance of its predicted cost. (Not in
//! the paper: it tells a closed loop which of two near-equal plans to trust.)

use crate::action_model::PrimitiveModel;
use crate::plan::Plan;
use crate::pose::Displacement;
use crate::problem::Problem;
use rand::{Rng, RngCore};

/// The estimate for one plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reliability {
    /// Share of the sampled executions that stayed valid and ended within `tolerance`.
    pub probability: f64,
    /// The cost tolerance the estimate was made for.
    pub tolerance: f64,
    /// Sampled executions.
    pub samples: usize,
}

/// The default tolerance for `plan` from a start of cost `initial`: a tenth of the gain the
/// plan predicts, and at least 1e-3.
pub fn default_tolerance(initial: f64, plan: &Plan) -> f64 {
    (0.1 * (initial - plan.cost).abs()).max(1e-3)
}

/// Samples an estimate draws even when told to stop at once (fewer if fewer are asked), so it
/// always rests on something; each costs one objective evaluation and a constraint check per
/// push.
pub const MIN_SAMPLES: usize = 16;

/// Estimates the reliability of `plan` (from the problem's start) from `samples` sampled
/// executions, drawing from `rng` — or from as many as were drawn when `stop()` turned true
/// (at least [`MIN_SAMPLES`]; the estimate says how many).
pub fn estimate(
    problem: &Problem,
    plan: &Plan,
    samples: usize,
    tolerance: f64,
    rng: &mut dyn RngCore,
    stop: &dyn Fn() -> bool,
) -> Reliability {
    let models: Vec<PrimitiveModel> = plan
        .steps
        .iter()
        .map(|s| {
            problem.models[s.action.object]
                .primitive(s.action.primitive)
                .scaled(s.action.fraction)
        })
        .collect();
    let factors: Vec<[[f64; 3]; 3]> = models.iter().map(|m| cholesky(&m.covariance)).collect();
    let mut drawn = 0;
    let mut ok = 0;
    while drawn < samples && (drawn < MIN_SAMPLES || !stop()) {
        ok += usize::from(sample_succeeds(
            problem, plan, &models, &factors, tolerance, rng,
        ));
        drawn += 1;
    }
    Reliability {
        probability: if drawn == 0 {
            0.0
        } else {
            ok as f64 / drawn as f64
        },
        tolerance,
        samples: drawn,
    }
}

fn sample_succeeds(
    problem: &Problem,
    plan: &Plan,
    models: &[PrimitiveModel],
    factors: &[[[f64; 3]; 3]],
    tolerance: f64,
    rng: &mut dyn RngCore,
) -> bool {
    let mut poses = problem.start.poses.clone();
    for ((step, model), l) in plan.steps.iter().zip(models).zip(factors) {
        let i = step.action.object;
        let mean = model.mean;
        let z = [normal(rng), normal(rng), normal(rng)];
        let d = Displacement {
            dx: mean.dx + l[0][0] * z[0],
            dy: mean.dy + l[1][0] * z[0] + l[1][1] * z[1],
            dtheta: mean.dtheta + l[2][0] * z[0] + l[2][1] * z[1] + l[2][2] * z[2],
        };
        poses[i] = poses[i].compose(&d);
        if !problem.constraints.object_clear(i, &poses[i], &poses) {
            return false;
        }
    }
    (problem.objective.cost(&poses) - plan.cost).abs() <= tolerance
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut dyn RngCore) -> f64 {
    let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The lower Cholesky factor of a covariance; directions with no (or negative, from rounding)
/// variance get none.
fn cholesky(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                l[i][i] = (a[i][i] - sum).max(0.0).sqrt();
            } else if l[j][j] > 1e-15 {
                l[i][j] = (a[i][j] - sum) / l[j][j];
            }
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action_model::{ActionModel, PrimitiveModel};
    use crate::planner::route::tests::problem;
    use crate::pose::Pose;
    use crate::primitive::Primitive;
    use crate::tree::Action;
    use rand::SeedableRng;

    #[test]
    fn cholesky_reproduces_the_covariance() {
        let a = [[4.0, 2.0, 0.4], [2.0, 5.0, 1.0], [0.4, 1.0, 3.0]];
        let l = cholesky(&a);
        for i in 0..3 {
            for j in 0..3 {
                let back: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                assert!((back - a[i][j]).abs() < 1e-12, "({i},{j})");
            }
        }
    }

    fn noisy(mut p: Problem, std: f64) -> Problem {
        let m = |dx, dy| PrimitiveModel {
            mean: Displacement {
                dx,
                dy,
                dtheta: 0.0,
            },
            covariance: [
                [std * std, 0.0, 0.0],
                [0.0, std * std, 0.0],
                [0.0, 0.0, 0.0],
            ],
            samples: 10,
        };
        let model = ActionModel::new([
            m(0.04, 0.0),
            m(-0.04, 0.0),
            m(0.0, 0.04),
            m(0.0, -0.04),
            m(0.0, 0.0),
            m(0.0, 0.0),
        ]);
        p.models = vec![model.clone(), model];
        p
    }

    fn pushes_toward_the_other(p: &Problem, n: usize) -> Plan {
        let a = Action::whole(0, Primitive::PushPosX);
        Plan::replay(p, &vec![a; n]).expect("the way is free")
    }

    #[test]
    fn exact_models_always_succeed_and_noise_near_an_obstacle_does_not() {
        // Disk a (r 5 cm) is pushed 4 cm at a time toward disk b, ending 2 cm from it.
        let poses = vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.48, 0.3, 0.0)];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let exact = noisy(problem(poses.clone(), false), 0.0);
        let plan = pushes_toward_the_other(&exact, 4);
        let r = estimate(&exact, &plan, 50, 1e-3, &mut rng, &|| false);
        assert_eq!(r.probability, 1.0);
        let loose = noisy(problem(poses, false), 0.01);
        let r = estimate(&loose, &plan, 400, 10.0, &mut rng, &|| false);
        // The end's x error has std 1 cm · √4 = 2 cm, so it often hits b, 2 cm away.
        assert!(
            r.probability > 0.5 && r.probability < 0.99,
            "{}",
            r.probability
        );
        assert_eq!(r.samples, 400);
    }

    #[test]
    fn a_stopped_estimate_draws_the_minimum_and_says_so() {
        let poses = vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.48, 0.3, 0.0)];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let p = noisy(problem(poses, false), 0.01);
        let plan = pushes_toward_the_other(&p, 4);
        let r = estimate(&p, &plan, 4096, 10.0, &mut rng, &|| true);
        assert_eq!(r.samples, MIN_SAMPLES);
        let r = estimate(&p, &plan, 5, 10.0, &mut rng, &|| true);
        assert_eq!(r.samples, 5);
    }
}
