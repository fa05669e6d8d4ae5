//! The search tree over joint configurations that TASK_SPACE_RRT grows (Fig. 4).

use crate::metric::Metric;
use crate::nearest::NearestIndex;
use crate::pose::Pose;
use crate::primitive::Primitive;

/// One push: a primitive applied to a movable object, for the whole of its length or a
/// fraction of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action {
    /// Index of the pushed object in the scene.
    pub object: usize,
    /// The primitive.
    pub primitive: Primitive,
    /// The share of the primitive's full push length, in (0, 1]: the predicted displacement is
    /// the model's mean × fraction, its covariance × fraction (see
    /// [`crate::action_model::PrimitiveModel::scaled`]). 1 for a whole push.
    pub fraction: f64,
}

impl Action {
    /// A whole push of `primitive` on object `object`.
    pub const fn whole(object: usize, primitive: Primitive) -> Action {
        Action {
            object,
            primitive,
            fraction: 1.0,
        }
    }

    /// A push of `fraction` of the primitive's full length.
    pub const fn partial(object: usize, primitive: Primitive, fraction: f64) -> Action {
        Action {
            object,
            primitive,
            fraction,
        }
    }

    /// True for a push of less than the primitive's full length.
    pub fn is_partial(&self) -> bool {
        self.fraction < 1.0
    }
}

/// A node of the tree: a configuration reached from its parent by one action.
#[derive(Clone, Copy, Debug)]
pub struct Node {
    /// The node it was grown from; `None` for the root (the start).
    pub parent: Option<usize>,
    /// The push that leads here from the parent.
    pub action: Option<Action>,
    /// The objective at this node's configuration.
    pub cost: f64,
    /// Pushes from the root.
    pub depth: u32,
}

/// The tree: nodes, their configurations (stored flat, one pose per object per node) and a
/// nearest-neighbour index under ρ.
pub struct Tree {
    objects: usize,
    poses: Vec<Pose>,
    nodes: Vec<Node>,
    index: NearestIndex,
    metric: Metric,
    focus: Option<Focus>,
}

/// A configuration the tree keeps its exact nearest node to as it grows — the DIRECTGD state
/// most RRT samples are (Fig. 4) — so the query asked most often costs one comparison per new
/// node, not a search.
struct Focus {
    config: Vec<Pose>,
    nearest: usize,
    distance: f64,
}

impl Tree {
    /// A tree holding only the start configuration.
    pub fn new(root: &[Pose], cost: f64, metric: Metric) -> Self {
        let mut tree = Tree {
            objects: root.len(),
            poses: Vec::with_capacity(root.len() * 1024),
            nodes: Vec::with_capacity(1024),
            index: NearestIndex::new(),
            metric,
            focus: None,
        };
        tree.push(
            root,
            Node {
                parent: None,
                action: None,
                cost,
                depth: 0,
            },
        );
        tree
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Never true: a tree has its root.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The metric ρ of the tree.
    pub fn metric(&self) -> &Metric {
        &self.metric
    }

    /// A node.
    pub fn node(&self, id: usize) -> &Node {
        &self.nodes[id]
    }

    /// The configuration of a node.
    pub fn config(&self, id: usize) -> &[Pose] {
        &self.poses[id * self.objects..(id + 1) * self.objects]
    }

    /// Grows a child of `parent` by `action`, which moves its object to `to`, its cost `cost`
    /// of its configuration; returns its id.
    pub fn add_child(
        &mut self,
        parent: usize,
        action: Action,
        to: Pose,
        cost: impl FnOnce(&[Pose]) -> f64,
    ) -> usize {
        let from = parent * self.objects;
        self.poses.extend_from_within(from..from + self.objects);
        let id = self.nodes.len();
        self.poses[id * self.objects + action.object] = to;
        let cost = cost(self.config(id));
        let depth = self.nodes[parent].depth + 1;
        self.file(Node {
            parent: Some(parent),
            action: Some(action),
            cost,
            depth,
        })
    }

    /// Keeps the exact nearest node to `q` from now on (replacing any earlier focus); found
    /// by one scan of the nodes now.
    pub fn focus(&mut self, q: &[Pose]) {
        let (nearest, distance) = (0..self.len())
            .map(|k| (k, self.metric.distance(self.config(k), q)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("a tree always holds its root");
        self.focus = Some(Focus {
            config: q.to_vec(),
            nearest,
            distance,
        });
    }

    /// The node nearest to `q` under ρ, and its distance: exact for the focus, else found
    /// within the index's work per query (see [`NearestIndex`]).
    pub fn nearest(&self, q: &[Pose]) -> (usize, f64) {
        if let Some(f) = self.focus.as_ref().filter(|f| f.config == q) {
            return (f.nearest, f.distance);
        }
        self.index
            .nearest(q, &self.metric)
            .expect("a tree always holds its root")
    }

    /// The actions from the root to `id`, in order.
    pub fn actions_to(&self, id: usize) -> Vec<Action> {
        let mut out = Vec::with_capacity(self.nodes[id].depth as usize);
        let mut at = id;
        while let (Some(parent), Some(action)) = (self.nodes[at].parent, self.nodes[at].action) {
            out.push(action);
            at = parent;
        }
        out.reverse();
        out
    }

    fn push(&mut self, config: &[Pose], node: Node) -> usize {
        self.poses.extend_from_slice(config);
        self.file(node)
    }

    /// Files `node`, whose configuration is the last in `poses`, in the nodes, the index and
    /// the focus.
    fn file(&mut self, node: Node) -> usize {
        let id = self.nodes.len();
        self.nodes.push(node);
        let (poses, objects) = (&self.poses, self.objects);
        self.index
            .insert(id, &self.metric, |k| &poses[k * objects..(k + 1) * objects]);
        if let Some(f) = &mut self.focus {
            let d = self.metric.distance(&poses[id * objects..], &f.config);
            if d < f.distance {
                (f.nearest, f.distance) = (id, d);
            }
        }
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use crate::shape::Shape;

    #[test]
    fn the_focus_is_the_exact_nearest_node_as_the_tree_grows() {
        let scene = Scene::on_unit_table(&[("d", Shape::Disk { radius: 0.05 })]);
        let metric = Metric::new(&scene, 1.0, 40.0);
        let mut tree = Tree::new(&[Pose::new(0.1, 0.1, 0.0)], 0.0, metric);
        let push = Action::whole(0, Primitive::PushPosX);
        let a = tree.add_child(0, push, Pose::new(0.3, 0.1, 0.0), |_| 0.0);
        let target = [Pose::new(0.9, 0.1, 0.0)];
        tree.focus(&target);
        assert_eq!(tree.nearest(&target).0, a, "found by the scan");
        let b = tree.add_child(a, push, Pose::new(0.5, 0.1, 0.0), |_| 0.0);
        let (near, d) = tree.nearest(&target);
        assert_eq!(near, b, "kept as the tree grows");
        assert!((d - 0.4).abs() < 1e-12);
        tree.add_child(0, push, Pose::new(0.1, 0.4, 0.0), |_| 0.0);
        assert_eq!(tree.nearest(&target).0, b, "a farther node leaves it");
        assert_eq!(
            tree.nearest(&[Pose::new(0.1, 0.5, 0.0)]).0,
            3,
            "other queries search"
        );
    }
}
