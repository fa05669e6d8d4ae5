//! DESCEND: pushes that lower the objective, greedily — the last few pushes after
//! RRT-CONNECT lands within a push of the DIRECTGD minimum, where ρ no longer says which way
//! is better but the objective does. (Not in the paper; it makes plans end nearer the minimum.)

use crate::planner::greedy::{Candidate, Push, Rating};
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::tolerance::GAIN_EPS;
use crate::tree::Action;

impl Search<'_> {
    /// From node `from`, takes the valid push that lowers the cost most, until none does or the
    /// search must stop, then lands with fractional pushes (LAND); returns the last node
    /// reached. A push that undoes the one before it (the opposite primitive on the same
    /// object) is never taken: by the models' small drifts such a pair can lower the cost a
    /// hair at a time, and a descent would creep along a wall a hundred pushes long.
    pub(crate) fn descend_with_pushes(&mut self, from: usize) -> usize {
        let mut at = from;
        let mut scratch: Vec<Pose> = Vec::new();
        while !self.should_stop() {
            let last = self.tree.node(at).action;
            let cost = self.tree.node(at).cost;
            let objects = 0..self.problem.objects();
            match self.greedy_step(at, objects, lower_cost(cost, last, &mut scratch)) {
                Some(next) => at = next,
                None => return self.land(at),
            }
        }
        at
    }
}

/// Rates a whole push by how much it lowers the objective from `cost`, the others where they
/// are (`scratch` holds the trial configuration); the opposite of `last` on its object is not
/// rated. One object's pushes cost six evaluations of the objective (O(n²) for a spread over
/// n objects), so the clock is read per object: once out of time, nothing more is rated.
fn lower_cost<'s>(cost: f64, last: Option<Action>, scratch: &'s mut Vec<Pose>) -> impl Rating + 's {
    let mut stopped = false;
    move |s: &Search, push: &Push| -> Option<Candidate> {
        if push.primitive == Primitive::ALL[0] {
            stopped = stopped || s.out_of_time();
        }
        let undoes = last
            .is_some_and(|a| a.object == push.object && a.primitive == push.primitive.opposite());
        if stopped || undoes {
            return None;
        }
        scratch.clear();
        scratch.extend_from_slice(push.config);
        scratch[push.object] = push.whole;
        push.whole_gaining(cost - s.problem.objective.cost(scratch), GAIN_EPS)
    }
}

#[cfg(test)]
mod tests {
    use crate::planner::route::tests::problem;
    use crate::planner::search::Search;
    use crate::pose::Pose;
    use crate::termination::Termination;
    use crate::{Options, Silent};
    use rand::SeedableRng;

    #[test]
    fn each_push_lowers_the_cost_and_none_undoes_the_one_before() {
        // Two disks 2 cm apart, to be spread (Eq. 1).
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.57, 0.3, 0.0)],
            false,
        );
        let options = Options::default();
        let termination = Termination::MaxNodes(100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let end = search.descend_with_pushes(0);
        let actions = search.tree.actions_to(end);
        assert!(actions.len() >= 2, "{actions:?}");
        let plan = crate::Plan::replay(&p, &actions).expect("valid pushes");
        let start = p.objective.cost(&p.start.poses);
        assert!(plan.cost < start);
        let mut at = end;
        while let Some(parent) = search.tree.node(at).parent {
            assert!(search.tree.node(at).cost < search.tree.node(parent).cost);
            at = parent;
        }
        for w in actions.windows(2) {
            let undo = w[0].object == w[1].object && w[1].primitive == w[0].primitive.opposite();
            assert!(!undo, "{:?} undoes {:?}", w[1], w[0]);
        }
    }
}
