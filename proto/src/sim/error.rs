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
    /// No world has this id (never created, closed, or expired long ago): `NOT_FOUND`.
    #[error("world_id: no world {:?} (never created, closed, or expired)", clip(.0))]
    UnknownWorld(String),
    /// The world was removed after `ttl_s` seconds without a call: `NOT_FOUND` (create a new
    /// one; the server's `--world-ttl-s`).
    #[error(
        "world_id: world {:?} expired after {ttl_s} s without a call (--world-ttl-s); create a new one",
        clip(id)
    )]
    ExpiredWorld {
        /// The world's id.
        id: String,
        /// The idle time after which worlds are removed, seconds.
        ttl_s: f64,
    },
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
    /// This client (by its IP address) holds as many worlds as one client may:
    /// `RESOURCE_EXHAUSTED` (close some, or let idle ones expire).
    #[error(
        "client {client} already holds its limit of {cap} worlds (--max-worlds-per-client); close some, or idle ones expire after {ttl_s} s (--world-ttl-s)"
    )]
    TooManyClientWorlds {
        /// The client's key: its IP address.
        client: String,
        /// Worlds one client may hold at once.
        cap: usize,
        /// The idle time after which worlds are removed, seconds (0: never).
        ttl_s: f64,
    },
    /// The new world's objects would take the live worlds' objects beyond the server's
    /// budget: `RESOURCE_EXHAUSTED` (close some worlds; admission is by size, since a world's
    /// memory grows with its objects).
    #[error(
        "the server's budget of {budget} objects over all live worlds (--max-world-objects) has {used} in use; this world asks {asked}; close some worlds"
    )]
    ObjectBudget {
        /// Objects all live worlds may hold together.
        budget: usize,
        /// Objects the live (and being created) worlds hold.
        used: usize,
        /// Objects of the refused scene.
        asked: usize,
    },
    /// The client's deadline (`grpc-timeout`) passed before the call finished:
    /// `DEADLINE_EXCEEDED`. A push may have started: the world may be part-pushed.
    #[error("{0}")]
    DeadlineExceeded(String),
    /// The push was stopped before its end: `DEADLINE_EXCEEDED` (the client's deadline
    /// passed), `CANCELLED` (the client went away), `UNAVAILABLE` (the server is shutting
    /// down; retry elsewhere) or `OUT_OF_RANGE` (its bound of simulated time). The message
    /// says how far it got and whether anything moved.
    #[error("{}", interrupted(.0))]
    Interrupted(PhysicsError),
    /// The physics worker failed (a bug): `INTERNAL`.
    #[error("internal: {0}")]
    Internal(String),
}

/// What a client must know after a push was cut short: how far it got, and whether the world
/// is part-pushed (then `Observe` before retrying, or the retry pushes twice).
fn interrupted(e: &PhysicsError) -> String {
    match e {
        PhysicsError::Interrupted { sim_s, .. } if *sim_s > 0.0 => format!(
            "{e}; the world is part-pushed (objects where the cut-short push left them): Observe before retrying"
        ),
        PhysicsError::Interrupted { .. } => format!("{e}; nothing moved"),
        e => e.to_string(),
    }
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
            SimRequestError::UnknownWorld(_) | SimRequestError::ExpiredWorld { .. } => {
                tonic::Status::not_found(message)
            }
            SimRequestError::OffTable(_) => tonic::Status::failed_precondition(message),
            SimRequestError::TooManyWorlds(_)
            | SimRequestError::TooManyClientWorlds { .. }
            | SimRequestError::ObjectBudget { .. } => tonic::Status::resource_exhausted(message),
            SimRequestError::DeadlineExceeded(_) => tonic::Status::deadline_exceeded(message),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn status_of(e: SimRequestError) -> tonic::Status {
        e.into()
    }

    #[test]
    fn statuses_by_kind() {
        let nf = status_of(SimRequestError::UnknownWorld("w".into()));
        assert_eq!(nf.code(), tonic::Code::NotFound);
        let obj: SimRequestError = PhysicsError::UnknownObject("x".into()).into();
        assert_eq!(status_of(obj).code(), tonic::Code::InvalidArgument);
        let fixed: SimRequestError = PhysicsError::FixedObstacle("x".into()).into();
        let st = status_of(fixed);
        assert_eq!(st.code(), tonic::Code::InvalidArgument);
        assert!(st.message().starts_with("object_id"), "{}", st.message());
        let off: SimRequestError = PhysicsError::OffTable("x".into()).into();
        assert_eq!(status_of(off).code(), tonic::Code::FailedPrecondition);
    }

    #[test]
    fn unknown_worlds_are_echoed_clipped() {
        let e = SimRequestError::UnknownWorld("q".repeat(255));
        assert!(e.to_string().len() < 200, "{e}");
    }

    #[test]
    fn interrupted_pushes_get_their_codes() {
        let code = |why| {
            status_of(SimRequestError::from(PhysicsError::Interrupted {
                why,
                sim_s: 1.0,
            }))
            .code()
        };
        assert_eq!(code(Interruption::Deadline), tonic::Code::DeadlineExceeded);
        assert_eq!(code(Interruption::Cancelled), tonic::Code::Cancelled);
        assert_eq!(code(Interruption::Shutdown), tonic::Code::Unavailable);
    }
}
