//! DESCEND: pushes that lower the objective, greedily — the last few pushes after
//! RRT-CONNECT lands within a push of the DIRECTGD minimum, where ρ no longer says which way
//! is better but the objective does. (Not in the paper; it makes plans end nearer the minimum.)

use crate::planner::search::Search;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::tolerance::GAIN_EPS;
use crate::tree::Action;

impl Search<'_> {
    /// From node `from`, takes the valid push that lowers the cost most, until none does or the
    /// search must stop, then lands with fractional pushes (LAND); returns the last node
    /// reached.
    pub(crate) fn descend_with_pushes(&mut self, from: usize) -> usize {
        let mut at = from;
        let mut candidates: Vec<(f64, Action, Pose)> = Vec::new();
        let mut scratch = self.tree.config(at).to_vec();
        loop {
            if self.should_stop() {
                return at;
            }
            candidates.clear();
            let cost = self.tree.node(at).cost;
            scratch.copy_from_slice(self.tree.config(at));
            for i in 0..scratch.len() {
                // One object's pushes cost six evaluations of the objective (O(n²) for a
                // spread over n objects): on a large scene the scan is checked per object.
                if self.out_of_time() {
                    return at;
                }
                let keep = scratch[i];
                for &primitive in &Primitive::ALL {
                    let action = Action::whole(i, primitive);
                    let to = self.problem.models[i].predict(&keep, primitive);
                    scratch[i] = to;
                    let gain = cost - self.problem.objective.cost(&scratch);
                    if gain > GAIN_EPS {
                        candidates.push((gain, action, to));
                    }
                }
                scratch[i] = keep;
            }
            candidates.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
            let Some(next) = self.first_valid(at, &candidates) else {
                return self.land(at);
            };
            at = next;
        }
    }
}
