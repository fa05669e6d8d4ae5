//! REPAIR: a replan toward a kept target (see [`crate::KeptTarget`]). The closed loop replans
//! from the observed state when execution drifts; starting over grows a new random tree toward
//! a new minimum, and the new plan often undoes the last one's work. A repair keeps the goal:
//! it first replays the earlier plan's remaining pushes from the new start as far as they stay
//! valid and connects their end to the target, then tries a fresh connect from the start, and
//! keeps the cheaper (the usual push toll applies). With no warm start (straight routes to a
//! target chosen by an earlier plan), the fresh connect is drawn several times and the
//! shortest of the near-cheapest kept. The search then goes on as TASK_SPACE_RRT
//! with the kept target as its DIRECTGD target, so it switches to another minimum only when
//! DIRECTGD finds one clearly cheaper. (Not in the paper, whose replans start from scratch.)

use crate::plan::Plan;
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::tolerance::GAIN_EPS;

/// ARRANGE runs from the root in a repair with no warm start ([`Search::straightest`]):
/// its buffers are drawn at random, so the shortest of a few draws is kept (why 4:
/// docs/design.md, "The kept target").
pub const STRAIGHT_TRIES: usize = 4;

/// How much costlier than the cheapest a straighter plan may end and still be preferred.
const NEAR_COST: f64 = 1e-3;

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
        let reached = self.descend_with_pushes(reached);
        if warm.is_empty() {
            self.straightest(reached, &kept.poses, STRAIGHT_TRIES);
        }
        self.refresh_kept();
        if self.should_stop() || warm.is_empty() {
            return;
        }
        let reached = self.connect(0, &kept.poses);
        self.descend_with_pushes(reached);
        self.refresh_kept();
    }

    /// A repair with no warm start (the closed loop's straighten): ARRANGE again from the
    /// root, `tries` times in all counting the connect that ended at `first` — its buffers are
    /// drawn at random, and on crowded starts the plans differ by tens of pushes — and of the
    /// ends within [`NEAR_COST`] of the cheapest, the one with the fewest pushes becomes the
    /// best node; returns it.
    pub(crate) fn straightest(&mut self, first: usize, target: &[Pose], tries: usize) -> usize {
        let mut ends = vec![first];
        for _ in 1..tries {
            if self.out_of_time() {
                break;
            }
            let reached = self.connect(0, target);
            ends.push(self.descend_with_pushes(reached));
        }
        let cheapest = ends
            .iter()
            .map(|&e| self.tree.node(e).cost)
            .fold(f64::INFINITY, f64::min);
        let shortest = ends
            .into_iter()
            .filter(|&e| self.tree.node(e).cost <= cheapest + NEAR_COST)
            .min_by_key(|&e| self.tree.node(e).depth)
            .unwrap_or(first);
        self.prefer(shortest, NEAR_COST);
        shortest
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

    #[test]
    fn straightening_keeps_the_shortest_of_its_arranges() {
        // A swap: each disk sits on the other's target, so ARRANGE needs a buffer, drawn at
        // random; more tries keep the fewest pushes at the same cost.
        use crate::planner::search::Search;
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.6, 0.3, 0.0), Pose::new(0.3, 0.3, 0.0)];
        let options = Options::default();
        let termination = Termination::MaxNodes(100_000);
        let end = |seed: u64, tries: usize| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
            let first = search.connect(0, &target);
            let first = search.descend_with_pushes(first);
            let end = search.straightest(first, &target, tries);
            let node = search.tree.node(end);
            (node.depth, node.cost)
        };
        let mut shorter = 0;
        for seed in 0..8 {
            let (one, one_cost) = end(seed, 1);
            let (four, four_cost) = end(seed, 4);
            assert!(
                four <= one || four_cost < one_cost - super::NEAR_COST,
                "seed {seed}: {four} pushes at {four_cost} against {one} at {one_cost}"
            );
            shorter += usize::from(four < one);
        }
        assert!(
            shorter > 0,
            "no seed gave a shorter plan: nothing was tested"
        );
    }
}
