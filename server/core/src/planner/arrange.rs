//! ARRANGE: RRT-CONNECT's object-by-object pass as a rearrangement solver — the target
//! arrangement is given (DIRECTGD's minimum), this decides the order and the detours, as the
//! tabletop-rearrangement literature does with a dependency graph and buffers (e.g. TRLB).
//!
//! Each round routes one object: the first, in dependency order ([`routing_order`]), whose
//! route search reaches its target. It is then *settled* on the target with pushes of a chosen
//! length, so that it does not sit a push's tolerance into a neighbour's target (packed minima
//! leave a centimetre between footprints). When no object can reach its target, an object
//! in the others' way — sitting on a pending object's target or straight way there, done or
//! not — goes to a *buffer*: a free pose off every pending target and way. Of every blocker's
//! candidate buffers (random, and beside its own straight way, where a buffer is progress
//! rather than a move out and back), the one it costs the least extra detour wins. Only when
//! no buffer helps does an object take a partial route (nearer its target, RRT-CONNECT's old
//! fallback).

use crate::fraction::best_fraction;
use crate::metric::planar_distance;
use crate::planner::greedy::{Candidate, Push};
use crate::planner::order::{routing_order, sits_in_the_way};
use crate::planner::restart::random_pose;
use crate::planner::route::{Route, route};
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::tolerance::LENGTH_EPS;
use crate::tree::Action;
use rand::Rng;

/// Random poses drawn when looking for a buffer for one object.
const BUFFER_SAMPLES: usize = 96;
/// Of those, poses drawn near the blocker's own straight way to its target ([`Search::on_the_way`]).
const BUFFER_WAY_SAMPLES: usize = 32;
/// How far sideways of its straight way an on-the-way buffer may lie (m).
const BUFFER_WAY_SPREAD: f64 = 0.12;
/// Buffer poses (the least detours) kept for each blocker and the object it blocks.
const BUFFER_ROUTES: usize = 3;
/// Buffer routes searched, over all blockers, before no buffer is taken.
const BUFFER_ROUTES_TRIED: usize = 8;
/// Room a buffer leaves beside the pending objects' ways (m): a buffer that only just clears
/// a way boxes the object in once it is there.
const BUFFER_MARGIN: f64 = 0.03;
/// Farthest a goal is moved off a target another object sits a little into (m).
const MAX_GOAL_SHIFT: f64 = 0.03;
/// Most pushes that settle an object on its target.
const SETTLE_PUSHES: usize = 3;
/// Distance under ρ below which an object counts as on its target.
const ON_TARGET: f64 = 1e-3;

impl Search<'_> {
    /// Extends from node `from` toward `target` one object at a time — routed, settled,
    /// buffered or (last) taken nearer — until every object is on its target, no round moves
    /// anything, or the search must stop; returns the last node reached.
    pub(crate) fn arrange(&mut self, from: usize, target: &[Pose]) -> usize {
        let n = target.len();
        let mut at = from;
        let mut done = vec![false; n];
        let mut buffered = vec![false; n];
        for _ in 0..3 * n {
            if self.should_stop() {
                break;
            }
            let order = self.routing_order(at, target, &done);
            if order.is_empty() {
                break;
            }
            let objects: Vec<usize> = order.iter().map(|&(i, _)| i).collect();
            let (free, waiting): (Vec<_>, Vec<_>) = order.iter().partition(|&&(_, free)| free);
            let free: Vec<usize> = free.into_iter().map(|&(i, _)| i).collect();
            let waiting: Vec<usize> = waiting.into_iter().map(|&(i, _)| i).collect();
            if let Some((next, i)) = self.route_first(at, target, &free) {
                at = self.settle(next, i, &self.free_goal(next, i, &target[i]));
                done[i] = true;
                continue;
            }
            if let Some((next, j)) = self.buffer_blocker(at, target, &objects, &mut buffered) {
                done[j] = false;
                at = next;
                continue;
            }
            // A waiting object whose target walls off another pending object goes last: once
            // there, the other cannot pass.
            let config = self.tree.config(at);
            let (open, walling): (Vec<usize>, Vec<usize>) = waiting.iter().partition(|&&i| {
                !objects
                    .iter()
                    .any(|&k| k != i && self.walls_off(config, target, i, k))
            });
            let waiting: Vec<usize> = open.into_iter().chain(walling).collect();
            if let Some((next, i)) = self.route_first(at, target, &waiting) {
                at = self.settle(next, i, &self.free_goal(next, i, &target[i]));
                done[i] = true;
                continue;
            }
            let next = self.take_nearer(at, target, &objects);
            match next {
                Some(next) => at = next,
                None => break,
            }
        }
        at
    }

    /// The objects not yet routed, in dependency order ([`routing_order`]), farthest from
    /// their targets under ρ first among the free.
    fn routing_order(&self, at: usize, target: &[Pose], done: &[bool]) -> Vec<(usize, bool)> {
        let metric = self.tree.metric();
        let config = self.tree.config(at);
        let far: Vec<f64> = (0..target.len())
            .map(|i| metric.object(i, &config[i], &target[i]))
            .collect();
        let pending: Vec<usize> = (0..target.len())
            .filter(|&i| !done[i] && far[i] > LENGTH_EPS)
            .collect();
        routing_order(self.problem, config, target, &pending, &far)
    }

    /// Routes the first object of `order` whose route reaches its target; returns the node
    /// reached and the object.
    fn route_first(
        &mut self,
        at: usize,
        target: &[Pose],
        order: &[usize],
    ) -> Option<(usize, usize)> {
        for &i in order {
            if self.should_stop() {
                return None;
            }
            let goal = self.free_goal(at, i, &target[i]);
            if let Route::Reached(path) = self.route_object(at, i, &goal) {
                return Some((self.add_path(at, path), i));
            }
        }
        None
    }

    /// Object `i`'s goal: `target` — or, when another object sits a little into it (an object
    /// placed a few millimetres off its own target, as execution leaves them), the nearest pose
    /// clear of them, found by backing out of each overlap along its contact normal, if that is
    /// within [`MAX_GOAL_SHIFT`].
    fn free_goal(&self, at: usize, i: usize, target: &Pose) -> Pose {
        let constraints = &self.problem.constraints;
        let config = self.tree.config(at);
        let margin = self.options.descent.margin;
        let mut goal = *target;
        for _ in 0..4 {
            let overlaps = constraints.penetrations(i, &goal, config, 0.0);
            if overlaps.is_empty() {
                let ok = constraints.on_table(i, &goal)
                    && planar_distance(&goal, target) <= MAX_GOAL_SHIFT;
                return if ok { goal } else { *target };
            }
            for (_, normal, depth) in overlaps {
                goal.x -= normal[0] * (depth + margin);
                goal.y -= normal[1] * (depth + margin);
            }
        }
        *target
    }

    /// Moves one object that sits in the way of a pending one — on its target or its straight
    /// way there — to a buffer, at most once per object and arrangement: over every such
    /// blocker, the candidate buffers ([`Search::buffer_spots`]) that sit in the fewest other
    /// ways, then cost the least detour beyond the blocker's straight way to its target, are
    /// routed to in turn (at most [`BUFFER_ROUTES_TRIED`]); returns the node reached and the
    /// object moved.
    fn buffer_blocker(
        &mut self,
        at: usize,
        target: &[Pose],
        order: &[usize],
        buffered: &mut [bool],
    ) -> Option<(usize, usize)> {
        let config = self.tree.config(at).to_vec();
        let mut candidates: Vec<(usize, f64, usize, Pose)> = Vec::new();
        for &i in order {
            let blockers: Vec<usize> = (0..config.len())
                .filter(|&j| {
                    j != i
                        && !buffered[j]
                        && sits_in_the_way(self.problem, i, &config, target, &config[j], j, 0.0)
                        && !self.walls_off(&config, target, i, j)
                })
                .collect();
            for j in blockers {
                let direct = planar_distance(&config[j], &target[j]);
                for (blocks, detour, spot) in self.buffer_spots(&config, target, order, i, j) {
                    candidates.push((blocks, detour - direct, j, spot));
                }
            }
        }
        candidates.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        for (_, _, j, spot) in candidates.into_iter().take(BUFFER_ROUTES_TRIED) {
            if self.should_stop() {
                return None;
            }
            if let Route::Reached(path) = self.route_object(at, j, &spot) {
                buffered[j] = true;
                return Some((self.add_path(at, path), j));
            }
        }
        None
    }

    /// True when object `i`, on its target, would lie across object `j`'s way to its own
    /// target beyond where `j` is now: then `j` must arrive first, and moving `j` aside for
    /// `i` only delays `j` behind a wall. (A target `j` sits on now is what a buffer is for.)
    fn walls_off(&self, config: &[Pose], target: &[Pose], i: usize, j: usize) -> bool {
        sits_in_the_way(self.problem, j, config, target, &target[i], i, 0.0)
            && !self
                .problem
                .constraints
                .objects_overlap(i, &target[i], j, &config[j])
    }

    /// Up to [`BUFFER_ROUTES`] free poses for object `j`, which blocks object `i`, each with
    /// the number of other pending objects' targets and ways it sits in and its detour (from
    /// where `j` is, to the buffer, on to its target): drawn at random and beside `j`'s own
    /// way ([`Search::on_the_way`]), clear of every object and off `i`'s target and way; the
    /// fewest ways sat in first (a crowded table may leave no spot off all of them), then the
    /// least detour. `j` keeps its orientation (turning costs pushes).
    fn buffer_spots(
        &mut self,
        config: &[Pose],
        target: &[Pose],
        pending: &[usize],
        i: usize,
        j: usize,
    ) -> Vec<(usize, f64, Pose)> {
        let mut spots: Vec<(usize, f64, Pose)> = Vec::new();
        for k in 0..BUFFER_SAMPLES + BUFFER_WAY_SAMPLES {
            let mut p = if k < BUFFER_SAMPLES {
                random_pose(self.problem, j, self.rng)
            } else {
                self.on_the_way(&config[j], &target[j])
            };
            p.theta = config[j].theta;
            let constraints = &self.problem.constraints;
            let in_the_way =
                |k: usize| sits_in_the_way(self.problem, k, config, target, &p, j, BUFFER_MARGIN);
            if !constraints.on_table(j, &p)
                || !constraints.object_clear(j, &p, config)
                || in_the_way(i)
            {
                continue;
            }
            let blocks = pending
                .iter()
                .filter(|&&k| k != j && k != i && in_the_way(k))
                .count();
            let detour = planar_distance(&config[j], &p) + planar_distance(&p, &target[j]);
            spots.push((blocks, detour, p));
        }
        spots.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        spots.truncate(BUFFER_ROUTES);
        spots
    }

    /// A pose near the straight way from `from` to `to`: a point a random share of the way
    /// along it, moved sideways by up to [`BUFFER_WAY_SPREAD`]. A buffer there costs the
    /// object no detour — it is progress, not a move out and back.
    fn on_the_way(&mut self, from: &Pose, to: &Pose) -> Pose {
        let u = self.rng.random_range(0.0..1.0);
        let side = self
            .rng
            .random_range(-BUFFER_WAY_SPREAD..=BUFFER_WAY_SPREAD);
        let (dx, dy) = (to.x - from.x, to.y - from.y);
        let len = dx.hypot(dy).max(LENGTH_EPS);
        Pose::new(
            from.x + u * dx - side * dy / len,
            from.y + u * dy + side * dx / len,
            from.theta,
        )
    }

    /// RRT-CONNECT's fallback: the first object of `order` whose route gets it nearer its
    /// target takes that route (when the options allow partial routes).
    fn take_nearer(&mut self, at: usize, target: &[Pose], order: &[usize]) -> Option<usize> {
        if !self.options.route.partial {
            return None;
        }
        for &i in order {
            if self.should_stop() {
                return None;
            }
            match self.route_object(at, i, &target[i]) {
                Route::Closer(path) | Route::Reached(path) if !path.is_empty() => {
                    return Some(self.add_path(at, path));
                }
                _ => {}
            }
        }
        None
    }

    /// Pushes object `i` from node `at` onto `goal` with up to [`SETTLE_PUSHES`] pushes, each
    /// the primitive and fraction (at least `min_fraction`) that bring it nearest under ρ;
    /// returns the last node reached.
    pub(crate) fn settle(&mut self, from: usize, i: usize, goal: &Pose) -> usize {
        let mut at = from;
        let min_fraction = self.options.min_fraction;
        for _ in 0..SETTLE_PUSHES {
            let now = self.tree.metric().object(i, &self.tree.config(at)[i], goal);
            if now < ON_TARGET {
                break;
            }
            let rate = |s: &Search, push: &Push| {
                let (metric, model) = (s.tree.metric(), &s.problem.models[i]);
                let pose = &push.config[i];
                let (f, d) = best_fraction(min_fraction, |f| {
                    metric.object(i, &model.predict_fraction(pose, push.primitive, f), goal)
                });
                let action = if f < 1.0 {
                    Action::partial(i, push.primitive, f)
                } else {
                    Action::whole(i, push.primitive)
                };
                let to = model.predict_fraction(pose, push.primitive, f);
                (now - d > ON_TARGET / 10.0).then_some(Candidate {
                    gain: now - d,
                    action,
                    to,
                })
            };
            match self.greedy_step(at, [i], rate) {
                Some(next) => at = next,
                None => break,
            }
        }
        at
    }

    /// The route search for object `i` from node `at` to `goal`, with the search's settings.
    pub(crate) fn route_object(&self, at: usize, i: usize, goal: &Pose) -> Route {
        let counts_turn = self.tree.metric().counts_orientation(i);
        route(
            self.problem,
            self.tree.config(at),
            i,
            goal,
            counts_turn,
            &self.options.route,
        )
    }

    /// Adds a route's pushes from node `at`; returns the last node.
    pub(crate) fn add_path(&mut self, mut at: usize, path: Vec<(Action, Pose)>) -> usize {
        for (action, to) in path {
            at = self.add_push(at, action, to);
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

    #[test]
    fn a_swap_goes_through_a_buffer() {
        // Each disk sits on the other's target: neither can go first without a buffer.
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let target = [Pose::new(0.6, 0.3, 0.0), Pose::new(0.3, 0.3, 0.0)];
        // No partial routes: only a buffer lets one disk go first.
        let mut options = Options::default();
        options.route.partial = false;
        let termination = Termination::MaxNodes(100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let end = search.arrange(0, &target);
        let config = search.tree.config(end);
        for (i, goal) in target.iter().enumerate() {
            let off = planar_distance(&config[i], goal);
            assert!(off < 2e-3, "disk {i} ends {off:.4} m off its target");
        }
        // Every push of the plan is valid along its motion.
        let actions = search.tree.actions_to(end);
        let plan = crate::Plan::replay(&p, &actions).expect("valid pushes");
        assert!(
            plan.len() >= 2 * 6,
            "both disks crossed: {} pushes",
            plan.len()
        );
    }

    #[test]
    fn on_the_way_buffers_lie_beside_the_straight_way() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)],
            false,
        );
        let options = Options::default();
        let termination = Termination::MaxNodes(1000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let (from, to) = (Pose::new(0.2, 0.1, 0.4), Pose::new(0.6, 0.4, 0.0));
        // The way runs along (0.8, 0.6): `along` is the share of it, `side` the offset.
        for _ in 0..200 {
            let q = search.on_the_way(&from, &to);
            let (dx, dy) = (q.x - from.x, q.y - from.y);
            let along = (dx * 0.8 + dy * 0.6) / 0.5;
            let side = -dx * 0.6 + dy * 0.8;
            assert!((0.0..=1.0).contains(&along), "{q:?} is {along} of the way");
            assert!(
                side.abs() <= super::BUFFER_WAY_SPREAD + 1e-12,
                "{q:?} is {side} aside"
            );
            assert_eq!(q.theta, from.theta);
        }
    }

    #[test]
    fn settling_lands_within_a_millimetre() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.8, 0.3, 0.0)],
            false,
        );
        let goal = Pose::new(0.327, 0.314, 0.0);
        let options = Options::default();
        let termination = Termination::MaxNodes(1000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let end = search.settle(0, 0, &goal);
        let off = planar_distance(&search.tree.config(end)[0], &goal);
        assert!(off < 1e-3, "{off:.4} m off");
        assert!(search.tree.node(end).depth <= 3);
    }
}
