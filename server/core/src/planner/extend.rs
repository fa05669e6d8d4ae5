//! EXTEND, the RRT's own step in TASK_SPACE_RRT (Fig. 4): a sample, the nearest node under ρ,
//! and one greedy push toward the sample — a whole push, or where no whole push comes closer,
//! the part of one that does.

use crate::planner::candidate::Candidate;
use crate::planner::greedy::{Push, Rating, closer_to};
use crate::planner::search::Search;
use crate::pose::{Pose, wrap_angle};
use crate::tolerance::{COST_EPS, FRACTION_EPS, MIN_STEP};
use crate::tree::Action;
use rand::Rng;

impl Search<'_> {
    /// One RRT extension: sample (a random configuration with probability ε, else the DIRECTGD
    /// state), find the nearest node under ρ, and add the first valid push, in order of ρ to
    /// the sample, that comes closer than its parent. When no whole push does — the sample lies
    /// within a push of the node, or the whole pushes toward it run into something — the
    /// first valid part of a push that does ([`partly_toward`]): an RRT's extension stops at
    /// its sample rather than overshooting it, so a tree dense at one push's resolution, or
    /// pressed against a wall, still grows.
    pub(crate) fn extend(&mut self) {
        let mut sample = std::mem::take(&mut self.sample);
        match &self.gd_target {
            Some(t) if self.rng.random::<f64>() >= self.options.epsilon => sample.clone_from(t),
            _ => self.draw_configuration(&mut sample),
        }
        let (near, _) = self.tree.nearest(&sample);
        let objects = self.problem.objects();
        if self
            .greedy_step(near, 0..objects, closer_to(&sample, COST_EPS))
            .is_none()
        {
            let min = self.options.min_fraction;
            self.greedy_step(near, 0..objects, partly_toward(&sample, min));
        }
        self.sample = sample;
    }
}

/// Rates the part of a push, at least `min` of it and short of the whole, that ends nearest
/// the sample's pose for its object, by how much closer under ρ it comes: the RRT's steering
/// when the sample is nearer than a whole push. A part of a push moves the object along a line
/// and turns it at a constant rate (Eq. 7 with μ scaled), so its ρ to the sample is convex in
/// the fraction, least between the fraction nearest in position (the offset's projection onto
/// the push's translation) and the one nearest in heading; the better of those two is taken.
fn partly_toward(sample: &[Pose], min: f64) -> impl Rating + '_ {
    move |s: &Search, push: &Push| {
        let i = push.object;
        let (from, to) = (&push.config[i], &sample[i]);
        let (dx, dy) = (push.whole.x - from.x, push.whole.y - from.y);
        let turn = push.whole.theta - from.theta;
        let length2 = dx * dx + dy * dy;
        let along =
            (length2 > MIN_STEP).then(|| ((to.x - from.x) * dx + (to.y - from.y) * dy) / length2);
        let round = (turn.abs() > MIN_STEP).then(|| wrap_angle(to.theta - from.theta) / turn);
        let metric = s.tree.metric();
        let now = metric.object(i, from, to);
        let model = &s.problem.models[i];
        [along, round]
            .into_iter()
            .flatten()
            .filter(|f| (min..1.0 - FRACTION_EPS).contains(f))
            .map(|f| {
                let at = model.predict_fraction(from, push.primitive, f);
                Candidate {
                    gain: now - metric.object(i, &at, to),
                    action: Action::partial(i, push.primitive, f),
                    to: at,
                }
            })
            .max_by(|a, b| a.gain.total_cmp(&b.gain))
            .filter(|c| c.gain > COST_EPS)
    }
}

#[cfg(test)]
mod tests {
    use crate::planner::route::tests::problem;
    use crate::planner::search::Search;
    use crate::pose::Pose;
    use crate::primitive::Primitive;
    use crate::termination::Termination;
    use crate::tree::Action;
    use crate::{Options, Silent};
    use rand::SeedableRng;

    /// One extension, every sample the target, toward `sample` for a disk at (0.45, 0.3); a
    /// second disk, far off, is sampled where it is. The actions to the node it added, if any.
    fn extend_toward(sample: Pose, min_fraction: f64) -> Option<Vec<Action>> {
        let other = Pose::new(0.85, 0.3, 0.0);
        let p = problem(vec![Pose::new(0.45, 0.3, 0.0), other], false);
        let options = Options {
            epsilon: 0.0,
            min_fraction,
            ..Options::default()
        };
        let termination = Termination::MaxNodes(10);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        search.gd_target = Some(vec![sample, other]);
        search.extend();
        (search.nodes() == 2).then(|| search.tree.actions_to(1))
    }

    #[test]
    fn a_sample_beyond_a_push_is_reached_by_whole_pushes() {
        // The test model pushes 4 cm along +x.
        let actions = extend_toward(Pose::new(0.55, 0.3, 0.0), 0.1);
        assert_eq!(actions, Some(vec![Action::whole(0, Primitive::PushPosX)]));
    }

    #[test]
    fn a_sample_within_a_push_is_reached_by_part_of_one_not_overshot() {
        let actions = extend_toward(Pose::new(0.465, 0.3, 0.0), 0.1).expect("a node");
        let [a] = actions[..] else {
            panic!("one push: {actions:?}")
        };
        assert_eq!((a.object, a.primitive), (0, Primitive::PushPosX));
        assert!(
            (a.fraction - 0.375).abs() < 1e-9,
            "1.5 cm of a 4 cm push: {}",
            a.fraction
        );
    }

    #[test]
    fn with_whole_pushes_only_a_sample_within_a_push_adds_nothing() {
        assert_eq!(extend_toward(Pose::new(0.465, 0.3, 0.0), 1.0), None);
    }
}
