//! # taskspace-core
//!
//! The planner of *Combining Motion Planning and Optimization for Flexible Robot Manipulation*
//! (Scholz & Stilman, 2010), corrected where the paper is wrong and faster where it was slow:
//! an objective over object poses ([`objective`], Sect. III-A), constraints checked along the
//! motion of every push ([`constraints`], Eq. 4), learned action models as forward simulators
//! ([`action_model`], Sect. III-B), and TASK_SPACE_RRT guided by DIRECTGD and RRT-CONNECT
//! ([`planner`], Sect. III-C, Fig. 4).
//!
//! Pose, shape, table and primitive are the shared words of `taskspace-domain`, re-exported
//! here as [`pose`], [`primitive`] and [`table`] (and [`Shape`]); [`shape`] adds the parry2d
//! colliders.
//!
//! The crate is pure: no async runtime, no RPC, no global state. Termination, randomness and
//! the observer of anytime results are passed in.

pub mod action_model;
pub mod assignment;
pub mod constraints;
pub mod estimate;
pub mod fraction;
pub mod kept_target;
pub mod metric;
mod narrow;
pub mod nearest;
pub mod objective;
mod ordered;
pub mod plan;
pub mod planner;
pub mod problem;
pub mod reliability;
pub mod scene;
pub mod shape;
pub mod status;
pub mod termination;
pub mod tolerance;
pub mod track;
pub mod tree;
pub mod wavefront;

pub use taskspace_domain::{pose, primitive, table};

pub use action_model::{ActionModel, PrimitiveModel};
pub use constraints::{Constraints, Other, Violation};
pub use estimate::estimate;
pub use kept_target::KeptTarget;
pub use objective::{Objective, Selector, TermKind, TermSpec};
pub use plan::{Plan, Step};
pub use planner::{Observer, Options, Outcome, Silent, Stats, plan, plan_parallel};
pub use pose::{Displacement, Pose};
pub use primitive::Primitive;
pub use problem::{Problem, ProblemError};
pub use reliability::Reliability;
pub use scene::{Configuration, Object, Obstacle, Scene};
pub use shape::Shape;
pub use status::PlannerStatus;
pub use table::Table;
pub use termination::{Progress, Stall, StopFlag, StopReason, Termination};
pub use tree::{Action, Tree};
