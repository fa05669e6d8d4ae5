//! EXTEND, the RRT's own step in TASK_SPACE_RRT (Fig. 4): a sample, the nearest node under ρ,
//! and one greedy push toward the sample.

use crate::planner::greedy::closer_to;
use crate::planner::search::Search;
use crate::tolerance::COST_EPS;
use rand::Rng;

impl Search<'_> {
    /// One RRT extension: sample (a random configuration with probability ε, else the DIRECTGD
    /// state), find the nearest node under ρ, and add the first valid push, in order of ρ to
    /// the sample, that comes closer than its parent.
    pub(crate) fn extend(&mut self) {
        let sample = match &self.gd_target {
            Some(t) if self.rng.random::<f64>() >= self.options.epsilon => t.clone(),
            _ => self.random_configuration(),
        };
        let (near, _) = self.tree.nearest(&sample);
        self.greedy_step(
            near,
            0..self.problem.objects(),
            closer_to(&sample, COST_EPS),
        );
    }
}
