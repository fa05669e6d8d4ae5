//! The Bridge service's errors and their one mapping into gRPC statuses.

use crate::error::FieldError;
use taskspace_physics::PhysicsError;

/// Everything a Bridge request can fail with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimRequestError {
    /// A field is malformed or out of range: `INVALID_ARGUMENT`.
    #[error("{field}: {reason}")]
    Invalid {
        /// Path of the field, e.g. `scene.objects[2].shape.box.length`.
        field: String,
        /// What is wrong, with the value.
        reason: String,
    },
    /// No world has this id (never created, or closed): `NOT_FOUND`.
    #[error("world_id: no world {0:?} (never created, or closed)")]
    UnknownWorld(String),
    /// No object has this id in the world: `INVALID_ARGUMENT`.
    #[error("object_id: no object {0:?} in the world")]
    UnknownObject(String),
    /// The object is a fixed obstacle, which is never pushed: `INVALID_ARGUMENT`.
    #[error("object_id: {0:?} is a fixed obstacle and cannot be pushed")]
    FixedObstacle(String),
    /// The object has fallen off the table: `FAILED_PRECONDITION` (the world's state, not the
    /// request, forbids it; reset the world to push it again).
    #[error("object_id: {0:?} is off the table and cannot be pushed")]
    OffTable(String),
    /// The server holds as many worlds as it may: `RESOURCE_EXHAUSTED` (close some).
    #[error("the server already holds its limit of {0} worlds; close some")]
    TooManyWorlds(usize),
    /// The physics worker failed (a bug): `INTERNAL`.
    #[error("internal: {0}")]
    Internal(String),
}

impl From<FieldError> for SimRequestError {
    fn from(FieldError { field, reason }: FieldError) -> Self {
        Self::Invalid { field, reason }
    }
}

impl From<PhysicsError> for SimRequestError {
    fn from(e: PhysicsError) -> Self {
        match e {
            PhysicsError::InvalidInput { field, reason } => Self::Invalid { field, reason },
            PhysicsError::UnknownObject(id) => Self::UnknownObject(id),
            PhysicsError::FixedObstacle(id) => Self::FixedObstacle(id),
            PhysicsError::OffTable(id) => Self::OffTable(id),
            PhysicsError::Format { what, reason } => Self::Invalid {
                field: what,
                reason,
            },
        }
    }
}

impl From<SimRequestError> for tonic::Status {
    fn from(e: SimRequestError) -> Self {
        let message = e.to_string();
        match e {
            SimRequestError::Invalid { .. }
            | SimRequestError::UnknownObject(_)
            | SimRequestError::FixedObstacle(_) => tonic::Status::invalid_argument(message),
            SimRequestError::UnknownWorld(_) => tonic::Status::not_found(message),
            SimRequestError::OffTable(_) => tonic::Status::failed_precondition(message),
            SimRequestError::TooManyWorlds(_) => tonic::Status::resource_exhausted(message),
            SimRequestError::Internal(_) => tonic::Status::internal(message),
        }
    }
}
