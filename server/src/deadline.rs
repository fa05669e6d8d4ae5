//! The gRPC deadline a client sent (`grpc-timeout`), as a duration (shared with the bridge).

pub use taskspace_proto::deadline::{parse_grpc_timeout, request_timeout};
