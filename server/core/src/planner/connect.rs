//! RRT-CONNECT (Sect. III-C): extends the tree toward a target configuration — the state
//! DIRECTGD found. First object by object ([ARRANGE](super::arrange): dependency order,
//! settling, buffers); what that leaves short is then extended greedily: at each step the
//! valid push that brings the configuration closest to the target under ρ (Eq. 11).

use crate::planner::greedy::closer_to;
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::tolerance::GAIN_EPS;

impl Search<'_> {
    /// Extends from node `from` toward `target`, arranging objects one at a time and then
    /// greedily, until no push brings it closer or the search must stop; returns the last node
    /// reached.
    pub(crate) fn connect(&mut self, from: usize, target: &[Pose]) -> usize {
        let at = self.arrange(from, target);
        self.connect_greedy(at, target)
    }

    /// The greedy RRT-CONNECT of the paper: the valid push that brings the configuration
    /// closest to `target` under ρ, until none does.
    fn connect_greedy(&mut self, from: usize, target: &[Pose]) -> usize {
        let mut at = from;
        while !self.should_stop() {
            let objects = 0..self.problem.objects();
            match self.greedy_step(at, objects, closer_to(target, GAIN_EPS)) {
                Some(next) => at = next,
                None => break,
            }
        }
        at
    }
}

#[cfg(test)]
mod tests {
    use crate::metric::planar_distance;
    use crate::planner::route::tests::problem;
    use crate::planner::search::Search;
    use crate::pose::Pose;
    use crate::termination::Termination;
    use crate::{Options, Silent};
    use rand::SeedableRng;

    fn search_on(
        p: &crate::Problem,
        f: impl FnOnce(&mut Search) -> usize,
    ) -> (Vec<Pose>, Vec<crate::Action>) {
        let options = Options::default();
        let termination = Termination::MaxNodes(100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(p, &options, &termination, &mut rng, &Silent);
        let end = f(&mut search);
        (
            search.tree.config(end).to_vec(),
            search.tree.actions_to(end),
        )
    }

    #[test]
    fn connect_reaches_a_free_target_and_every_push_is_valid() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.7, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.1, 0.1, 0.0), Pose::new(0.9, 0.5, 0.0)];
        let (end, actions) = search_on(&p, |s| s.connect(0, &target));
        for (i, t) in target.iter().enumerate() {
            assert!(
                planar_distance(&end[i], t) < 2e-3,
                "object {i} at {:?}",
                end[i]
            );
        }
        let plan = crate::Plan::replay(&p, &actions).expect("every push valid along its motion");
        assert_eq!(plan.len(), actions.len());
    }

    #[test]
    fn the_greedy_tail_stops_where_no_push_comes_closer() {
        // b's target is where a sits, and a stays: b gets as near as it can, no nearer.
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.7, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.3, 0.3, 0.0), Pose::new(0.3, 0.3, 0.0)];
        let (end, _) = search_on(&p, |s| s.connect(0, &target));
        assert!(p.constraints.is_valid(&end));
        assert!(planar_distance(&end[0], &target[0]) < 1e-9, "a stays");
        let gap = planar_distance(&end[1], &end[0]);
        assert!((0.1..0.2).contains(&gap), "b stops beside a: {gap}");
    }
}
