//! The Bridge service's errors and their one mapping into gRPC statuses.

use crate::error::{FieldError, clip};
use taskspace_physics::{Interruption, PhysicsError};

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
    #[error("world_id: no world {:?} (never created, or closed)", clip(.0))]
    UnknownWorld(String),
    /// No object has this id in the world: `INVALID_ARGUMENT`.
    #[error("object_id: no object {:?} in the world", clip(.0))]
    UnknownObject(String),
    /// The object is a fixed obstacle, which is never pushed: `INVALID_ARGUMENT`.
    #[error("object_id: {:?} is a fixed obstacle and cannot be pushed", clip(.0))]
    FixedObstacle(String),
    /// The object has fallen off the table: `FAILED_PRECONDITION` (the world's state, not the
    /// request, forbids it; reset the world to push it again).
    #[error("object_id: {:?} is off the table and cannot be pushed", clip(.0))]
    OffTable(String),
    /// The server holds as many worlds as it may: `RESOURCE_EXHAUSTED` (close some).
    #[error("the server already holds its limit of {0} worlds; close some")]
    TooManyWorlds(usize),
    /// The push was stopped before its end: `DEADLINE_EXCEEDED` (the client's deadline
    /// passed), `CANCELLED` (the client went away), `UNAVAILABLE` (the server is shutting
    /// down; retry elsewhere) or `OUT_OF_RANGE` (its bound of simulated time).
    #[error("{0}")]
    Interrupted(PhysicsError),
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
            e @ PhysicsError::Interrupted { .. } => Self::Interrupted(e),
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
            SimRequestError::Interrupted(PhysicsError::Interrupted { why, .. }) => match why {
                Interruption::Deadline => tonic::Status::deadline_exceeded(message),
                Interruption::Cancelled => tonic::Status::cancelled(message),
                Interruption::Shutdown => tonic::Status::unavailable(message),
                Interruption::SimTime => tonic::Status::out_of_range(message),
            },
            SimRequestError::Interrupted(_) | SimRequestError::Internal(_) => {
                tonic::Status::internal(message)
            }
        }
    }
}
