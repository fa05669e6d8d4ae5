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

    /// Grows a child of `parent` by `action`, which moves its object to `to`; returns its id.
    pub fn add_child(&mut self, parent: usize, action: Action, to: Pose, cost: f64) -> usize {
        let mut config = self.config(parent).to_vec();
        config[action.object] = to;
        let depth = self.nodes[parent].depth + 1;
        self.push(
            &config,
            Node {
                parent: Some(parent),
                action: Some(action),
                cost,
                depth,
            },
        )
    }

    /// The node nearest to `q` under ρ, and its distance.
    pub fn nearest(&self, q: &[Pose]) -> (usize, f64) {
        self.index
            .nearest(q, &self.metric, |k| self.config(k))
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
        let id = self.nodes.len();
        self.poses.extend_from_slice(config);
        self.nodes.push(node);
        let (poses, objects) = (&self.poses, self.objects);
        self.index
            .insert(id, &self.metric, |k| &poses[k * objects..(k + 1) * objects]);
        id
    }
}
