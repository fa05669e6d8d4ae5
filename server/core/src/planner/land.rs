//! LAND: pushes of a chosen length that put objects exactly at the minimum. Whole pushes stop
//! helping within a push of the DIRECTGD minimum — each overshoots — so the plan would end up
//! to half a push (and half a turn) away. A push of a fraction of its primitive's length, its
//! displacement the model's mean × fraction (see [`crate::action_model::PrimitiveModel::scaled`]),
//! closes that last gap. (Not in the paper, whose pushes all have one length.)

use crate::fraction::best_partial;
use crate::planner::greedy::{Candidate, Push};
use crate::planner::search::Search;
use crate::primitive::Primitive;
use crate::tree::Action;

/// Candidate (object, primitive) pairs line-searched per landing push: those whose whole push
/// points most steeply down the objective.
const CANDIDATES: usize = 6;

/// The least gain (relative to the cost's scale) a landing push must bring.
const MIN_RELATIVE_GAIN: f64 = 1e-4;

impl Search<'_> {
    /// From node `from`, adds the fractional push that lowers the cost most — of the
    /// primitives pointing down the objective's gradient, each line-searched over its fraction
    /// in `[min_fraction, 1)` — until none gains or twice the objects have been landed; returns
    /// the last node reached.
    pub(crate) fn land(&mut self, from: usize) -> usize {
        let min = self.options.min_fraction;
        if !(min > 0.0 && min < 1.0) {
            return from;
        }
        let mut at = from;
        let mut scratch = Vec::new();
        for _ in 0..2 * self.problem.objects() {
            if self.should_stop() {
                break;
            }
            let steepest = self.steepest(at);
            let cost = self.tree.node(at).cost;
            let floor = MIN_RELATIVE_GAIN * cost.abs().max(1.0);
            let rate = |s: &Search, push: &Push| {
                if !steepest.contains(&(push.object, push.primitive)) {
                    return None;
                }
                scratch.clear();
                scratch.extend_from_slice(push.config);
                let whole = Action::whole(push.object, push.primitive);
                let (fraction, after) = best_partial(s.problem, &mut scratch, whole, min);
                let action = Action::partial(push.object, push.primitive, fraction);
                (fraction < 1.0 && cost - after > floor).then(|| Candidate {
                    gain: cost - after,
                    action,
                    to: s.problem.predict(push.config, action),
                })
            };
            // Only the steepest pairs' objects are rated: the others would all be passed over.
            let mut objects: Vec<usize> = steepest.iter().map(|&(i, _)| i).collect();
            objects.sort_unstable();
            objects.dedup();
            match self.greedy_step(at, objects, rate) {
                Some(next) => at = next,
                None => break,
            }
        }
        at
    }

    /// The [`CANDIDATES`] (object, primitive) pairs whose whole push from node `at` points
    /// most steeply down the objective's gradient.
    fn steepest(&self, at: usize) -> Vec<(usize, Primitive)> {
        let config = self.tree.config(at);
        let mut grad = vec![0.0; 3 * config.len()];
        self.problem.objective.gradient(config, &mut grad);
        let mut slopes: Vec<(f64, (usize, Primitive))> = Vec::new();
        for (i, pose) in config.iter().enumerate() {
            for &primitive in &Primitive::ALL {
                let to = self.problem.models[i].predict(pose, primitive);
                let slope = grad[3 * i] * (to.x - pose.x)
                    + grad[3 * i + 1] * (to.y - pose.y)
                    + grad[3 * i + 2] * (to.theta - pose.theta);
                if slope < 0.0 {
                    slopes.push((slope, (i, primitive)));
                }
            }
        }
        slopes.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        slopes
            .into_iter()
            .take(CANDIDATES)
            .map(|(_, p)| p)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::action_model::fixtures::model;
    use crate::objective::{Objective, Selector, TermKind, TermSpec};
    use crate::pose::Pose;
    use crate::problem::Problem;
    use crate::scene::{Configuration, Object, Scene};
    use crate::shape::Shape;
    use crate::table::Table;
    use crate::termination::Termination;
    use crate::{Options, Silent, plan};
    use rand::SeedableRng;

    /// One disk drawn to (0.5, 0.3) from 13 cm and 1 cm away: whole pushes of 4 cm (3.6 cm
    /// sideways) leave it a centimetre off in each axis.
    fn problem() -> Problem {
        let scene = Scene {
            table: Table {
                x_min: 0.0,
                x_max: 1.0,
                y_min: 0.0,
                y_max: 0.6,
            },
            objects: vec![Object {
                id: "a".into(),
                class: "disk".into(),
                shape: Shape::Disk { radius: 0.05 },
            }],
            obstacles: vec![],
        };
        let spec = TermSpec {
            kind: TermKind::Centroid,
            select: vec![Selector::parse("*").unwrap()],
            weight: 1.0,
            target: Some([0.5, 0.3]),
            period: None,
        };
        let objective = Objective::new(&scene, &[spec]).unwrap();
        let start = Configuration::new(vec![Pose::new(0.37, 0.31, 0.0)]);
        Problem::new(
            scene,
            start,
            objective,
            vec![model(0.04, 0.036, 0.0, 0.1)],
            0.01,
        )
        .unwrap()
    }

    fn cost_with(min_fraction: f64) -> crate::Plan {
        let options = Options {
            min_fraction,
            ..Options::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        plan(
            &problem(),
            &options,
            &Termination::MaxNodes(300),
            &mut rng,
            &Silent,
        )
        .plan
    }

    #[test]
    fn whole_pushes_stop_a_centimetre_short() {
        let plan = cost_with(1.0);
        assert!(plan.cost > 0.009, "cost {}", plan.cost);
        assert!(plan.steps.iter().all(|s| !s.action.is_partial()));
    }

    #[test]
    fn fractional_pushes_land_on_the_minimum() {
        let plan = cost_with(0.1);
        assert!(plan.cost < 1e-3, "cost {}", plan.cost);
        let partial: Vec<f64> = plan
            .steps
            .iter()
            .filter(|s| s.action.is_partial())
            .map(|s| s.action.fraction)
            .collect();
        assert!(!partial.is_empty(), "the last pushes are shorter");
        assert!(
            partial.iter().all(|&f| (0.1..1.0).contains(&f)),
            "{partial:?}"
        );
        assert!(plan.len() <= 6, "{} pushes", plan.len());
    }
}
