//! The `taskspace.v1` wire protocol.
//!
//! This crate owns the `.proto` files and their generated code, validates every request at the
//! edge and converts it into the planner's core types (and back), and maps every error once
//! into a `tonic::Status`. Serving the services (TLS, token, limits, metrics, probe, shutdown)
//! is `taskspace-serving`'s.

/// Generated messages and services of package `taskspace.v1`.
pub mod v1 {
    #![allow(clippy::all, missing_docs)]
    tonic::include_proto!("taskspace.v1");
}

/// The encoded file descriptor set of every taskspace proto, for gRPC server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/taskspace_descriptor.bin"));

/// Validation and conversions for the sim / robot bridge service.
#[cfg(feature = "sim")]
pub mod sim;

pub mod deadline;
pub mod error;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures;
pub mod frame;
pub mod kept_target;
pub mod models;
pub mod objective;
pub mod plan;
pub mod request;
pub mod scene;

pub use error::{ApiError, FieldError};
pub use request::{EvaluateJob, PlanJob};
pub use scene::SceneParts;
