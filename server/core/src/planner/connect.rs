//! RRT-CONNECT (Sect. III-C): extends the tree toward a target configuration — the state
//! DIRECTGD found. First object by object ([ARRANGE](super::arrange): dependency order,
//! settling, buffers); what that leaves short is then extended greedily: at each step the
//! valid push that brings the configuration closest to the target under ρ (Eq. 11).

use crate::planner::search::Search;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::tree::Action;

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
        let mut candidates: Vec<(f64, Action, Pose)> = Vec::new();
        loop {
            if self.should_stop() {
                return at;
            }
            candidates.clear();
            let metric = self.tree.metric();
            let config = self.tree.config(at);
            for i in 0..config.len() {
                let now = metric.object(i, &config[i], &target[i]);
                if now <= 1e-9 {
                    continue;
                }
                for &primitive in &Primitive::ALL {
                    let action = Action::whole(i, primitive);
                    let to = self.problem.predict(config, action);
                    let gain = now - metric.object(i, &to, &target[i]);
                    if gain > 1e-9 {
                        candidates.push((gain, action, to));
                    }
                }
            }
            candidates.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
            let Some(next) = self.first_valid(at, &candidates) else {
                return at;
            };
            at = next;
        }
    }
}
