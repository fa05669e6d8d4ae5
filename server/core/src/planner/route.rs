//! ROUTE: the fewest pushes that bring one object near its DIRECTGD target while the others
//! stay put — a small weighted A* over that object's push sequences. RRT-CONNECT (Sect. III-C)
//! calls it object by object: greedy steps under ρ make Manhattan-like, wandering paths in the
//! object's frame and deadlock at the first obstacle, where a search goes around.
//!
//! Edges are validated lazily (when a node is expanded), so a search costs about one validity
//! check per expansion.

use crate::metric::planar_distance;
use crate::pose::{Pose, wrap_angle};
use crate::primitive::Primitive;
use crate::problem::Problem;
use crate::tree::Action;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

/// Bounds of one route search.
#[derive(Clone, Copy, Debug)]
pub struct RouteSettings {
    /// Most nodes expanded (each costs one validity check).
    pub max_expansions: usize,
    /// Weight of the heuristic (1 is A*, larger is greedier).
    pub greed: f64,
    /// Goal tolerance in position, as a fraction of the object's largest push.
    pub position_tolerance: f64,
    /// Goal tolerance in orientation, as a fraction of the object's largest turn.
    pub turn_tolerance: f64,
}

impl Default for RouteSettings {
    fn default() -> Self {
        RouteSettings {
            max_expansions: 600,
            greed: 1.5,
            position_tolerance: 0.5,
            turn_tolerance: 0.6,
        }
    }
}

/// What the route search needs to know about the goal of one object.
struct Goal {
    pose: Pose,
    step: f64,
    turn: f64,
    counts_turn: bool,
    position_tolerance: f64,
    turn_tolerance: f64,
}

impl Goal {
    /// Pushes still needed at least: the larger of distance over the longest push and turn
    /// over the largest turn.
    fn heuristic(&self, p: &Pose) -> f64 {
        let moves = planar_distance(p, &self.pose) / self.step;
        if self.counts_turn {
            moves.max(wrap_angle(p.theta - self.pose.theta).abs() / self.turn)
        } else {
            moves
        }
    }

    fn reached(&self, p: &Pose) -> bool {
        planar_distance(p, &self.pose) <= self.position_tolerance
            && (!self.counts_turn
                || wrap_angle(p.theta - self.pose.theta).abs() <= self.turn_tolerance)
    }
}

struct Entry {
    f: f64,
    h: f64,
    node: usize,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    /// Reversed, for a min-heap on f, ties to the smaller h, then the older node.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then(other.h.total_cmp(&self.h))
            .then(other.node.cmp(&self.node))
    }
}

struct Node {
    pose: Pose,
    parent: usize,
    primitive: Option<Primitive>,
    pushes: u32,
}

/// The pushes (with the poses they reach) that move object `i` from its pose in `config` to
/// within tolerance of `goal`, the other objects fixed, every push valid along its motion;
/// `None` when the search finds none within its bounds. `counts_turn` says whether the
/// object's orientation matters (as in ρ).
pub fn route(
    problem: &Problem,
    config: &[Pose],
    i: usize,
    goal: &Pose,
    counts_turn: bool,
    settings: &RouteSettings,
) -> Option<Vec<(Action, Pose)>> {
    let model = &problem.models[i];
    let goal = Goal {
        pose: *goal,
        step: model.max_translation().max(1e-9),
        turn: model.max_turn().max(1e-9),
        counts_turn,
        position_tolerance: settings.position_tolerance * model.max_translation(),
        turn_tolerance: settings.turn_tolerance * model.max_turn(),
    };
    if !problem.constraints.object_clear(i, &goal.pose, config) {
        return None;
    }
    let mut scratch = config.to_vec();
    let mut nodes = vec![Node {
        pose: config[i],
        parent: 0,
        primitive: None,
        pushes: 0,
    }];
    let mut open = BinaryHeap::new();
    open.push(Entry {
        f: 0.0,
        h: 0.0,
        node: 0,
    });
    let mut closed = HashSet::new();
    let mut expansions = 0;
    while let Some(Entry { node, .. }) = open.pop() {
        let (pose, pushes) = (nodes[node].pose, nodes[node].pushes);
        if !closed.insert(cell(&pose)) {
            continue;
        }
        if let Some(p) = nodes[node].primitive {
            scratch[i] = nodes[nodes[node].parent].pose;
            if !problem.constraints.push_valid(&scratch, i, p, &pose) {
                closed.remove(&cell(&pose));
                continue;
            }
        }
        if goal.reached(&pose) {
            return Some(unwind(&nodes, node, i));
        }
        expansions += 1;
        if expansions > settings.max_expansions {
            return None;
        }
        for p in Primitive::ALL {
            let to = model.predict(&pose, p);
            if closed.contains(&cell(&to)) || !problem.constraints.on_table(i, &to) {
                continue;
            }
            let h = goal.heuristic(&to);
            nodes.push(Node {
                pose: to,
                parent: node,
                primitive: Some(p),
                pushes: pushes + 1,
            });
            open.push(Entry {
                f: (pushes + 1) as f64 + settings.greed * h,
                h,
                node: nodes.len() - 1,
            });
        }
    }
    None
}

/// The grid cell of a pose, for duplicate detection (5 mm, 0.02 rad).
fn cell(p: &Pose) -> (i64, i64, i64) {
    (
        (p.x / 0.005).round() as i64,
        (p.y / 0.005).round() as i64,
        (wrap_angle(p.theta) / 0.02).round() as i64,
    )
}

fn unwind(nodes: &[Node], mut at: usize, object: usize) -> Vec<(Action, Pose)> {
    let mut out = Vec::new();
    while let Some(primitive) = nodes[at].primitive {
        out.push((Action { object, primitive }, nodes[at].pose));
        at = nodes[at].parent;
    }
    out.reverse();
    out
}
