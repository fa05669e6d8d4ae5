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
use crate::tolerance::MIN_STEP;
use crate::tree::Action;
use crate::wavefront::Wavefront;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

/// Bounds of one route search.
#[derive(Clone, Copy, Debug)]
pub struct RouteSettings {
    /// Most nodes expanded (each costs one validity check).
    pub max_expansions: usize,
    /// Most nodes expanded when a fixed obstacle lies across the object's straight way: the
    /// way round it (Obst's hole punch) is many pushes deep, and no other object's move
    /// shortens it.
    pub detour_expansions: usize,
    /// Weight of the heuristic (1 is A*, larger is greedier).
    pub greed: f64,
    /// Weight of the heuristic when a [`Wavefront`] guides the search round a fixed obstacle.
    /// The wavefront knows the way but not the turns a box needs at each corner, so with A*'s
    /// weights the search fills every heading along the way before it gets round; greedier,
    /// as lattice planners start (ARA*'s first ε), it follows the way.
    pub detour_greed: f64,
    /// Goal tolerance in position, as a fraction of the object's largest push.
    pub position_tolerance: f64,
    /// Goal tolerance in orientation, as a fraction of the object's largest turn.
    pub turn_tolerance: f64,
    /// Whether the search is guided round the fixed obstacles by a [`Wavefront`] when one lies
    /// across the straight way (else by the straight-line distance).
    pub wavefront: bool,
    /// Whether RRT-CONNECT takes a blocked object part of the way (toward the reachable pose
    /// nearest its target) — which may free the way of others, but makes plans wander.
    pub partial: bool,
}

impl Default for RouteSettings {
    fn default() -> Self {
        RouteSettings {
            max_expansions: 400,
            detour_expansions: 1500,
            greed: 1.5,
            detour_greed: 4.0,
            position_tolerance: 0.7,
            turn_tolerance: 0.6,
            wavefront: true,
            partial: true,
        }
    }
}

/// What the route search needs to know about the goal of one object.
struct Goal {
    pose: Pose,
    /// The way round the fixed obstacles, when one lies across the straight way.
    way: Option<Wavefront>,
    /// The heuristic's weight: [`RouteSettings::detour_greed`] along a way round, else
    /// [`RouteSettings::greed`].
    greed: f64,
    step: f64,
    turn: f64,
    counts_turn: bool,
    position_tolerance: f64,
    turn_tolerance: f64,
}

impl Goal {
    /// The goal of object `i` at `pose`, its tolerances scaled by the object's model.
    fn new(
        problem: &Problem,
        i: usize,
        pose: &Pose,
        counts_turn: bool,
        settings: &RouteSettings,
        way: Option<Wavefront>,
    ) -> Goal {
        let model = &problem.models[i];
        Goal {
            pose: *pose,
            greed: if way.is_some() {
                settings.detour_greed
            } else {
                settings.greed
            },
            way,
            step: model.max_translation().max(MIN_STEP),
            turn: model.max_turn().max(MIN_STEP),
            counts_turn,
            position_tolerance: settings.position_tolerance * model.max_translation(),
            turn_tolerance: settings.turn_tolerance * model.max_turn(),
        }
    }

    /// Pushes still needed at least: the larger of distance over the longest push and turn
    /// over the largest turn, the distance measured round the fixed obstacles when they are in
    /// the way.
    fn heuristic(&self, p: &Pose) -> f64 {
        let straight = planar_distance(p, &self.pose);
        let distance = self
            .way
            .as_ref()
            .map_or(straight, |w| w.distance(p.x, p.y).max(straight));
        let moves = distance / self.step;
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

/// Where a route search ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Route {
    /// The pushes (with the poses they reach) that bring the object within tolerance of its
    /// goal.
    Reached(Vec<(Action, Pose)>),
    /// The goal is blocked or out of reach within the bounds: the pushes to the expanded pose
    /// nearest the goal, which may be none.
    Closer(Vec<(Action, Pose)>),
}

/// The pushes (with the poses they reach) that move object `i` from its pose in `config` to
/// within tolerance of `goal`, the other objects fixed, every push valid along its motion —
/// or, when the search finds none within its bounds, toward the valid pose nearest the goal
/// it found. `counts_turn` says whether the object's orientation matters (as in ρ).
pub fn route(
    problem: &Problem,
    config: &[Pose],
    i: usize,
    goal: &Pose,
    counts_turn: bool,
    settings: &RouteSettings,
) -> Route {
    let model = &problem.models[i];
    let detour = problem
        .constraints
        .obstacle_in_corridor(i, &config[i], goal);
    let way = (detour && settings.wavefront)
        .then(|| way_round(problem, i, &config[i], goal))
        .flatten();
    let goal = Goal::new(problem, i, goal, counts_turn, settings, way);
    let greed = goal.greed;
    let blocked = !problem.constraints.object_clear(i, &goal.pose, config);
    let max_expansions = expansions(blocked, detour, settings);
    let mut scratch = config.to_vec();
    let mut nodes = vec![Node {
        pose: config[i],
        parent: 0,
        primitive: None,
        pushes: 0,
    }];
    let mut open = BinaryHeap::from([Entry {
        f: 0.0,
        h: 0.0,
        node: 0,
    }]);
    let mut closed = HashSet::new();
    let mut expansions = 0;
    let mut nearest = (goal.heuristic(&config[i]), 0);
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
        if !blocked && goal.reached(&pose) {
            return Route::Reached(unwind(&nodes, node, i));
        }
        let h = goal.heuristic(&pose);
        if h < nearest.0 {
            nearest = (h, node);
        }
        expansions += 1;
        if expansions > max_expansions {
            break;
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
                f: (pushes + 1) as f64 + greed * h,
                h,
                node: nodes.len() - 1,
            });
        }
    }
    Route::Closer(unwind(&nodes, nearest.1, i))
}

/// The wavefront that guides object `i` from `from` round the fixed obstacles to `goal`, on
/// cells of half a push (at most its inner radius); `None` when it knows no way from `from`.
fn way_round(problem: &Problem, i: usize, from: &Pose, goal: &Pose) -> Option<Wavefront> {
    let step = problem.models[i].max_translation().max(MIN_STEP);
    let resolution = (step / 2.0).min(problem.constraints.inner_radius(i));
    let way = Wavefront::new(&problem.constraints, i, [goal.x, goal.y], resolution);
    way.distance(from.x, from.y).is_finite().then_some(way)
}

/// How many nodes a route may expand: a quarter of the budget when the goal is `blocked` (the
/// search only gets it closer), the detour budget when a fixed obstacle lies across its
/// straight way (a `detour`).
fn expansions(blocked: bool, detour: bool, settings: &RouteSettings) -> usize {
    if blocked {
        settings.max_expansions / 4
    } else if detour {
        settings.detour_expansions.max(settings.max_expansions)
    } else {
        settings.max_expansions
    }
}

/// The grid cell of a pose, for duplicate detection. Turning pushes break the lattice the
/// straight pushes make, so without coarse cells the search would be a tree of 6^depth nodes.
fn cell(p: &Pose) -> (i64, i64, i64) {
    (
        (p.x / CELL).round() as i64,
        (p.y / CELL).round() as i64,
        (wrap_angle(p.theta) / CELL_TURN).round() as i64,
    )
}

/// Cell size in position (m).
const CELL: f64 = 0.012;
/// Cell size in orientation (rad).
const CELL_TURN: f64 = 0.08;

fn unwind(nodes: &[Node], mut at: usize, object: usize) -> Vec<(Action, Pose)> {
    let mut out = Vec::new();
    while let Some(primitive) = nodes[at].primitive {
        out.push((Action::whole(object, primitive), nodes[at].pose));
        at = nodes[at].parent;
    }
    out.reverse();
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::action_model::ActionModel;
    use crate::objective::{Objective, Selector, TermKind, TermSpec};
    use crate::scene::{Configuration, Object, Obstacle, Scene};
    use crate::shape::Shape;
    use crate::table::Table;

    fn model() -> ActionModel {
        crate::action_model::fixtures::model(0.04, 0.036, 0.02, 0.12)
    }

    /// Two disks (r = 5 cm) on a 1 × 0.6 table, with a wall across the middle when `wall`,
    /// spread apart (Eq. 1).
    pub(crate) fn problem(poses: Vec<Pose>, wall: bool) -> Problem {
        let table = Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 0.6,
        };
        let obstacles = if wall {
            vec![Obstacle {
                id: "wall".into(),
                shape: Shape::Box {
                    length: 0.02,
                    width: 0.36,
                },
                pose: Pose::new(0.5, 0.2, 0.0),
            }]
        } else {
            vec![]
        };
        disks(table, poses, obstacles, TermKind::Spread)
    }

    /// Disks (r = 5 cm, named a, b, …) at `poses` on `table` among `obstacles`, under one term
    /// of `kind` over all of them, each with the test model.
    pub(crate) fn disks(
        table: Table,
        poses: Vec<Pose>,
        obstacles: Vec<Obstacle>,
        kind: TermKind,
    ) -> Problem {
        let disk = |k: usize| Object {
            id: char::from(b'a' + k as u8).to_string(),
            class: "disk".into(),
            shape: Shape::Disk { radius: 0.05 },
        };
        let scene = Scene {
            table,
            objects: (0..poses.len()).map(disk).collect(),
            obstacles,
        };
        let spec = TermSpec {
            kind,
            select: vec![Selector::parse("*").unwrap()],
            weight: 1.0,
            target: None,
            period: None,
        };
        let objective = Objective::new(&scene, &[spec]).unwrap();
        let models = vec![model(); poses.len()];
        Problem::new(scene, Configuration::new(poses), objective, models, 0.01).unwrap()
    }

    fn end_of(p: &Problem, path: &[(Action, Pose)]) -> Vec<Pose> {
        let mut poses = p.start.poses.clone();
        for &(a, to) in path {
            assert!(p.push_valid(&poses, a, &to), "every push is valid");
            assert_eq!(p.predict(&poses, a), to, "poses follow the model");
            poses[a.object] = to;
        }
        poses
    }

    #[test]
    fn straight_runs_take_the_fewest_pushes() {
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.9, 0.5, 0.0)],
            false,
        );
        let goal = Pose::new(0.36, 0.3, 0.0);
        let Route::Reached(path) = route(&p, &p.start.poses, 0, &goal, false, &Default::default())
        else {
            panic!("an open table is routable");
        };
        assert_eq!(path.len(), 4);
        assert!(path.iter().all(|(a, _)| a.primitive == Primitive::PushPosX));
    }

    #[test]
    fn routes_go_around_obstacles() {
        let p = problem(
            vec![Pose::new(0.3, 0.2, 0.0), Pose::new(0.9, 0.5, 0.0)],
            true,
        );
        let goal = Pose::new(0.7, 0.2, 0.0);
        let settings = RouteSettings {
            max_expansions: 5000,
            ..Default::default()
        };
        let Route::Reached(path) = route(&p, &p.start.poses, 0, &goal, false, &settings) else {
            panic!("the way round the wall's open end is free");
        };
        let end = end_of(&p, &path);
        assert!(planar_distance(&end[0], &goal) <= 0.7 * 0.04 + 1e-9);
        assert!(
            path.len() > 10,
            "around, not through: {} pushes",
            path.len()
        );
    }

    #[test]
    fn a_wall_across_the_way_gets_the_detour_budget() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.9, 0.5, 0.0)],
            true,
        );
        let goal = Pose::new(0.7, 0.3, 0.0);
        let c = &p.constraints;
        assert!(c.obstacle_in_corridor(0, &p.start.poses[0], &goal));
        assert!(!c.obstacle_in_corridor(0, &p.start.poses[0], &Pose::new(0.3, 0.1, 0.0)));
        let reached = |settings: &RouteSettings| {
            matches!(
                route(&p, &p.start.poses, 0, &goal, false, settings),
                Route::Reached(_)
            )
        };
        assert!(
            reached(&RouteSettings::default()),
            "the default finds the way round"
        );
        let stingy = RouteSettings {
            detour_expansions: RouteSettings::default().max_expansions,
            wavefront: false,
            ..Default::default()
        };
        assert!(
            !reached(&stingy),
            "the ordinary budget does not, by the straight line"
        );
    }

    #[test]
    fn the_wavefront_finds_the_way_round_in_a_fraction_of_the_expansions() {
        let p = problem(
            vec![Pose::new(0.3, 0.3, 0.0), Pose::new(0.9, 0.5, 0.0)],
            true,
        );
        let goal = Pose::new(0.7, 0.3, 0.0);
        let budget = |expansions: usize, wavefront: bool| RouteSettings {
            max_expansions: expansions,
            detour_expansions: expansions,
            wavefront,
            ..Default::default()
        };
        let reached = |settings: RouteSettings| {
            matches!(
                route(&p, &p.start.poses, 0, &goal, false, &settings),
                Route::Reached(_)
            )
        };
        assert!(reached(budget(60, true)), "round the wall's end in 60");
        assert!(
            !reached(budget(400, false)),
            "straight-line guidance fills the near side"
        );
        assert!(reached(budget(1500, false)));
    }

    #[test]
    fn a_blocked_goal_gets_only_closer() {
        // The goal is where the other disk sits.
        let p = problem(
            vec![Pose::new(0.2, 0.3, 0.0), Pose::new(0.6, 0.3, 0.0)],
            false,
        );
        let goal = Pose::new(0.6, 0.3, 0.0);
        let Route::Closer(path) = route(&p, &p.start.poses, 0, &goal, false, &Default::default())
        else {
            panic!("the goal is occupied");
        };
        let end = end_of(&p, &path);
        assert!(planar_distance(&end[0], &goal) < planar_distance(&p.start.poses[0], &goal));
        assert!(p.constraints.is_valid(&end));
    }
}
