//! The words the planner, the sim and the clients share — one definition each, so the two
//! sides cannot drift apart: a planar [`Pose`] (Eq. 7–8), a footprint [`Shape`], the
//! [`Table`] (Eq. 4), the six push [`Primitive`]s of Fig. 5 with their contact geometry, and
//! the scene part of a scenario file ([`scenario`]), and the overhead camera's [`Frame`].
//!
//! A leaf crate: no async runtime, no RPC, no collision or physics engine. The planner
//! (`taskspace-core`) adds parry2d colliders to these shapes; the sim (`taskspace-physics`)
//! builds rapier bodies from them. The sim stands in for a robot and must not depend on the
//! planner; both depend on this.

pub mod frame;
pub mod pose;
pub mod primitive;
pub mod scenario;
pub mod shape;
pub mod table;

pub use frame::Frame;
pub use pose::{Displacement, Pose, wrap_angle};
pub use primitive::Primitive;
pub use shape::Shape;
pub use table::Table;
