//! GREEDY: the one step every greedy part of the planner takes — rate each push of the
//! objects in play, try them best first, add the first that is valid along its motion.
//!
//! What differs between the parts is only the rating: the RRT's extension rates a push by how
//! much closer under ρ (Eq. 11) it brings the configuration to its sample, RRT-CONNECT to its
//! target, DESCEND by how much it lowers the objective, LAND the same for a push of a chosen
//! length, and ARRANGE's settling by how much closer it brings one object to its goal.

pub(crate) use crate::planner::candidate::Candidate;
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::tree::Action;

/// One push a greedy step rates: an object's primitive from a node's configuration.
pub(crate) struct Push<'c> {
    /// The node's configuration.
    pub(crate) config: &'c [Pose],
    /// The object pushed.
    pub(crate) object: usize,
    /// The primitive.
    pub(crate) primitive: Primitive,
    /// Where the model says the whole push leaves the object.
    pub(crate) whole: Pose,
}

impl Push<'_> {
    /// The whole push as a candidate with `gain`, if it gains more than `floor`.
    pub(crate) fn whole_gaining(&self, gain: f64, floor: f64) -> Option<Candidate> {
        (gain > floor).then(|| Candidate {
            gain,
            action: Action::whole(self.object, self.primitive),
            to: self.whole,
        })
    }
}

/// A greedy step's rating of one push, the search being read-only; `None` for a push not
/// worth taking.
pub(crate) trait Rating: FnMut(&Search, &Push) -> Option<Candidate> {}

impl<F: FnMut(&Search, &Push) -> Option<Candidate>> Rating for F {}

/// Rates a whole push by how much closer under ρ (Eq. 11) it brings its object to its pose in
/// `target`: the RRT's extension toward a sample, RRT-CONNECT toward DIRECTGD's minimum. A push
/// must gain more than `floor`.
pub(crate) fn closer_to(target: &[Pose], floor: f64) -> impl Rating + '_ {
    move |s: &Search, push: &Push| {
        let metric = s.tree.metric();
        let i = push.object;
        let now = metric.object(i, &push.config[i], &target[i]);
        push.whole_gaining(now - metric.object(i, &push.whole, &target[i]), floor)
    }
}

impl Search<'_> {
    /// One greedy step from node `at`: every primitive of every object in `objects`, rated by
    /// `rate`, tried best first; adds the first valid push and returns its node, or `None`
    /// when no rated push is valid.
    pub(crate) fn greedy_step(
        &mut self,
        at: usize,
        objects: impl IntoIterator<Item = usize>,
        mut rate: impl Rating,
    ) -> Option<usize> {
        let mut candidates = std::mem::take(&mut self.candidates);
        candidates.clear();
        let config = self.tree.config(at);
        for object in objects {
            let ends = self.problem.models[object].predict_all(&config[object]);
            for (primitive, whole) in Primitive::ALL.into_iter().zip(ends) {
                let push = Push {
                    config,
                    object,
                    primitive,
                    whole,
                };
                candidates.extend(rate(self, &push));
            }
        }
        candidates.sort_unstable_by(|a, b| b.gain.total_cmp(&a.gain));
        let next = self.first_valid(at, &candidates);
        self.candidates = candidates;
        next
    }

    /// Adds the first of `candidates` from node `at` that is valid along its motion; returns
    /// the new node.
    pub(crate) fn first_valid(&mut self, at: usize, candidates: &[Candidate]) -> Option<usize> {
        let config = self.tree.config(at);
        let c = candidates
            .iter()
            .find(|c| self.problem.push_valid(config, c.action, &c.to))?;
        Some(self.add_push(at, c.action, c.to))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;
    use crate::termination::Termination;
    use crate::{Options, Silent};
    use rand::SeedableRng;

    #[test]
    fn the_best_rated_valid_push_is_added_and_none_when_none_is() {
        // Two disks 1 cm apart: a pushed +x runs into b; b pushed +y slides clear.
        let p = problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.56, 0.3, 0.0)],
            false,
        );
        let options = Options::default();
        let termination = Termination::MaxNodes(100);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let only = |want: (usize, Primitive), gain: f64| {
            move |_: &Search, push: &Push| {
                let ok = (push.object, push.primitive) == want;
                push.whole_gaining(gain, 0.0).filter(|_| ok)
            }
        };
        let into = only((0, Primitive::PushPosX), 2.0);
        assert_eq!(search.greedy_step(0, 0..2, into), None, "into b: invalid");
        assert_eq!(search.nodes(), 1);
        let mut rated = 0;
        let both = |s: &Search, push: &Push| {
            rated += 1;
            into(s, push).or_else(|| only((1, Primitive::PushPosY), 1.0)(s, push))
        };
        let added = search
            .greedy_step(0, 0..2, both)
            .expect("b's push is valid");
        assert_eq!(rated, 12, "six primitives of each object rated");
        assert_eq!(
            search.tree.actions_to(added),
            vec![Action::whole(1, Primitive::PushPosY)]
        );
        assert_eq!(
            search.greedy_step(0, [1], only((0, Primitive::PushPosX), 2.0)),
            None,
            "object 0 not in play"
        );
    }
}
