//! The serving runtime both taskspace services share: TLS and the bearer token
//! ([`security`]), the HTTP/2 limits and the guard every call passes ([`transport`]), the
//! operators' metrics and their port ([`metrics`]), the health `probe` ([`mod@probe`]) and the
//! SIGINT/SIGTERM future ([`signal`]), with the command line flags of each (clap), flattened
//! into both binaries; and [`Serving`], which serves one gRPC service with all of it, health
//! and reflection beside it ([`serve`]); and [`Activity`], the signal a service raises when
//! its live figures move, for whoever waits on them.
//!
//! The wire protocol itself — the `.proto` files, validation and conversions — is
//! `taskspace-proto`'s; this crate knows only that there are gRPC services to serve.

pub mod activity;
pub mod metrics;
pub mod probe;
pub mod security;
pub mod serve;
pub mod signal;
pub mod transport;

pub use activity::Activity;
pub use metrics::{Metrics, MetricsArgs};
pub use probe::probe;
pub use security::{Security, SecurityArgs, warn_exposure};
pub use serve::{ServeError, Serving, reflection};
pub use signal::shutdown_signal;
pub use transport::{Transport, TransportArgs};
