//! RRT-CONNECT (Sect. III-C): extends the tree toward a target configuration — the state
//! DIRECTGD found. Object by object, each moved by the fewest pushes the route search finds
//! while the others stay put; an object whose way or target is blocked waits for a later pass,
//! after the others have moved. What no pass can route is then extended greedily: at each step
//! the valid push that brings the configuration closest to the target under ρ (Eq. 11).

use crate::planner::order::routing_order;
use crate::planner::route::{Route, route};
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::primitive::Primitive;
use crate::tree::Action;

impl Search<'_> {
    /// Extends from node `from` toward `target`, routing objects one at a time and then
    /// greedily, until no push brings it closer or the search must stop; returns the last node
    /// reached.
    pub(crate) fn connect(&mut self, from: usize, target: &[Pose]) -> usize {
        let at = self.connect_by_objects(from, target);
        self.connect_greedy(at, target)
    }

    /// Passes over the objects in dependency order, routing each to its target — or nearer it when
    /// its way is blocked, which may free the way of others; stops when a pass moves nothing,
    /// after a few passes.
    fn connect_by_objects(&mut self, from: usize, target: &[Pose]) -> usize {
        let mut at = from;
        let mut done = vec![false; target.len()];
        for _ in 0..2 * target.len() {
            let mut moved = false;
            for i in self.routing_order(at, target, &done) {
                if self.should_stop() {
                    return at;
                }
                let counts_turn = self.tree.metric().counts_orientation(i);
                let path = match route(
                    self.problem,
                    self.tree.config(at),
                    i,
                    &target[i],
                    counts_turn,
                    &self.options.route,
                ) {
                    Route::Reached(path) => {
                        done[i] = true;
                        path
                    }
                    Route::Closer(path) if self.options.route.partial => path,
                    Route::Closer(_) => Vec::new(),
                };
                moved |= !path.is_empty();
                for (action, to) in path {
                    at = self.add_push(at, action, to);
                }
            }
            if !moved {
                break;
            }
        }
        at
    }

    /// The objects not yet routed, in dependency order ([`routing_order`]), farthest from
    /// their targets under ρ first among the free.
    fn routing_order(&self, at: usize, target: &[Pose], done: &[bool]) -> Vec<usize> {
        let metric = self.tree.metric();
        let config = self.tree.config(at);
        let far: Vec<f64> = (0..target.len())
            .map(|i| metric.object(i, &config[i], &target[i]))
            .collect();
        let pending: Vec<usize> = (0..target.len())
            .filter(|&i| !done[i] && far[i] > 1e-9)
            .collect();
        routing_order(self.problem, config, target, &pending, &far)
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
