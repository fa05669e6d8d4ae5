//! The one error type of the physics crate.

use thiserror::Error;

/// Everything that can go wrong when building a world, pushing in it or replaying recorded pushes.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// A parameter or scene field is out of range; `field` names it (e.g. `objects[2].mass`).
    #[error("{field}: {reason}")]
    InvalidInput {
        /// Path of the offending field, e.g. `objects[2].shape.box.length`.
        field: String,
        /// What is wrong with it, including the value.
        reason: String,
    },
    /// No object with this id is in the world.
    #[error("no object with id {0:?} in the world")]
    UnknownObject(String),
    /// The object is a fixed obstacle: primitives cannot be applied to it.
    #[error("object {0:?} is a fixed obstacle and cannot be pushed")]
    FixedObstacle(String),
    /// The object has fallen off the table: primitives cannot be applied to it.
    #[error("object {0:?} is off the table and cannot be pushed")]
    OffTable(String),
    /// A push was stopped before its end (see [`Interruption`]); the objects stay where the
    /// cut-short push left them, the tip is lifted away.
    #[error("the push was stopped after {sim_s:.3} s simulated: {why}")]
    Interrupted {
        /// Why it stopped.
        why: Interruption,
        /// Simulated seconds it had run.
        sim_s: f64,
    },
    /// A file of recorded pushes (or a scenario) could not be read.
    #[error("reading {what}: {reason}")]
    Format {
        /// What was being read.
        what: String,
        /// Why it failed.
        reason: String,
    },
}

/// Why a push stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interruption {
    /// Its wall-clock deadline passed.
    Deadline,
    /// Its caller went away.
    Cancelled,
    /// The server is shutting down.
    Shutdown,
    /// It reached its bound of simulated time.
    SimTime,
}

impl std::fmt::Display for Interruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Interruption::Deadline => "its deadline passed",
            Interruption::Cancelled => "the caller went away",
            Interruption::Shutdown => "the server is shutting down",
            Interruption::SimTime => "it reached its bound of simulated time",
        })
    }
}

impl PhysicsError {
    /// Shorthand for [`PhysicsError::InvalidInput`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidInput {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = PhysicsError> = std::result::Result<T, E>;
