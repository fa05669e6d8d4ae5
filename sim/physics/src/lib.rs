//! Tabletop pushing on rapier3d: a [`World`] of objects on a table, the six push primitives of
//! Scholz & Stilman 2010 (Fig. 5), general tip-path pushes for replaying recorded pushes, an
//! overhead camera (seeded Gaussian noise on poses, or a rendered picture: [`render`]), and a replay of the MIT push data set.
//!
//! Pure and synchronous: no async runtime, no RPC. Deterministic for a given seed.

pub mod calibration;
pub mod error;
pub mod geometry;
pub mod mit;
mod noise;
pub mod observe;
pub mod primitive;
pub mod render;
pub mod scene;
pub mod tip_path;
pub mod world;

pub use error::{Interruption, PhysicsError, Result};
pub use observe::{Displacement, Observation, ObservedObject};
pub use primitive::Primitive;
pub use scene::{ObjectSpec, Pose2, SceneSpec, Shape, Table, WorldSettings};
pub use tip_path::{TipPath, TipWaypoint};
pub use world::{PushOutcome, StepBound, World};
