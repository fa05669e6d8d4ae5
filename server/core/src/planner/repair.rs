//! REPAIR: a replan toward a kept target (see [`crate::KeptTarget`]). The closed loop replans
//! from the observed state when execution drifts; starting over grows a new random tree toward
//! a new minimum, and the new plan often undoes the last one's work. A repair keeps the goal:
//! it first replays the earlier plan's remaining pushes from the new start as far as they stay
//! valid and connects their end to the target, then tries a fresh connect from the start, and
//! keeps the cheaper (the usual push toll applies). The search then goes on as TASK_SPACE_RRT
//! with the kept target as its DIRECTGD target, so it switches to another minimum only when
//! DIRECTGD finds one clearly cheaper. (Not in the paper, whose replans start from scratch.)

use crate::plan::Plan;
use crate::planner::search::Search;
use crate::tolerance::GAIN_EPS;

/// How much cheaper than the kept target a new DIRECTGD minimum must be to replace it, as a
/// fraction of the gain from the start to the target.
pub const SWITCH_MARGIN: f64 = 0.05;

impl Search<'_> {
    /// Grows the repair branches from the root; a no-op without a kept target.
    pub(crate) fn repair(&mut self) {
        let Some(kept) = &self.problem.kept_target else {
            return;
        };
        let warm = Plan::replay_prefix(self.problem, &kept.warm_start);
        let mut at = 0;
        for step in &warm.steps {
            at = self.add_push(at, step.action, step.predicted);
        }
        let reached = self.connect(at, &kept.poses);
        self.descend_with_pushes(reached);
        self.refresh_kept();
        if self.should_stop() || warm.is_empty() {
            return;
        }
        let reached = self.connect(0, &kept.poses);
        self.descend_with_pushes(reached);
        self.refresh_kept();
    }

    /// How much cheaper a new DIRECTGD minimum must be to replace the current target: a
    /// kept target is left only for a clearly cheaper one.
    pub(crate) fn switch_margin(&self) -> f64 {
        match &self.problem.kept_target {
            Some(_) => {
                let gain = self.tree.node(0).cost - self.gd_target_cost;
                (SWITCH_MARGIN * gain.abs()).max(GAIN_EPS)
            }
            None => GAIN_EPS,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::kept_target::KeptTarget;
    use crate::planner::route::tests::problem;
    use crate::pose::Pose;
    use crate::termination::{StopReason, Termination};
    use crate::{Options, Silent, plan};
    use rand::SeedableRng;

    fn first_plan() -> (crate::Plan, f64) {
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let out = plan(
            &p,
            &Options::default(),
            &Termination::MaxNodes(3000),
            &mut rng,
            &Silent,
        );
        assert!(out.plan.len() > 4, "the disks spread apart");
        (out.plan, out.initial_cost)
    }

    #[test]
    fn a_repair_from_a_drifted_start_reaches_the_kept_target_at_once() {
        let (first, _) = first_plan();
        // Two pushes executed, and the first object landed 1 cm off its prediction.
        let mut at = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        )
        .start
        .poses;
        for s in &first.steps[..2] {
            at[s.action.object] = s.predicted;
        }
        at[first.steps[0].action.object].y += 0.01;
        let mut p = problem(at, false);
        p.set_kept_target(KeptTarget {
            poses: first.end.clone(),
            warm_start: first.actions()[2..].to_vec(),
        })
        .unwrap();
        let tolerance = 0.005 * first.cost.abs();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let out = plan(
            &p,
            &Options::default(),
            &Termination::MaxNodes(100_000).or(Termination::TargetCost(first.cost + tolerance)),
            &mut rng,
            &Silent,
        );
        assert_eq!(out.reason, StopReason::TargetCost);
        assert!(
            out.nodes < 200,
            "the repair branch, not a search: {} nodes",
            out.nodes
        );
        assert!(out.plan.cost <= first.cost + tolerance);
        for (end, kept) in out.plan.end.iter().zip(&first.end) {
            assert!(
                end.distance(kept) < 0.03,
                "the same arrangement: {end:?} vs {kept:?}"
            );
        }
        let rest = &first.actions()[2..];
        assert_eq!(
            out.plan.actions()[..3],
            rest[..3],
            "the rest of the first plan, still valid, is the repair's start"
        );
    }

    #[test]
    fn a_bad_target_size_is_refused() {
        let mut p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let err = p.set_kept_target(KeptTarget {
            poses: vec![Pose::new(0.1, 0.1, 0.0)],
            warm_start: vec![],
        });
        assert!(err.is_err());
    }
}
