//! # taskspace-server
//!
//! The planner gRPC service (`taskspace.v1.Planner`) with grpc.health.v1 health and server
//! reflection. Handlers only validate and convert (through `taskspace-proto`), schedule the
//! pure core planner on a blocking thread, and stream its anytime plans; a drop guard on the
//! response stream stops the planner when the client goes away.
//!
//! With a metrics listener ([`serve_with_metrics`], the binary's `--metrics-listen ADDR`) it
//! also serves Prometheus metrics on that port: `taskspace_requests_total` for every call (see
//! `taskspace_serving::metrics`) and the planner's own figures ([`metrics`]).

pub mod cli;
pub mod deadline;
pub mod limits;
pub mod message_size;
pub mod metrics;
pub mod observer;
pub mod service;

pub use limits::Limits;
pub use service::PlannerService;

use std::future::Future;
use taskspace_proto::v1::planner_server::PlannerServer;
pub use taskspace_serving::ServeError;
pub use taskspace_serving::security::Security;
use taskspace_serving::serve::Serving;
use taskspace_serving::transport::Transport;
use tokio::net::TcpListener;
use tonic::codec::CompressionEncoding;

/// Serves the planner on `listener` until `shutdown` completes, then drains in-flight
/// streams. Plaintext, without a token, default transport limits; see [`serve_with`].
pub async fn serve(
    listener: TcpListener,
    limits: Limits,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    serve_with(
        listener,
        PlannerService::new(limits),
        Security::default(),
        Transport::default(),
        shutdown,
    )
    .await
}

/// Serves `service` (keep a clone to read its [`PlannerService::active_jobs`] gauge) with
/// optional TLS and bearer token on the Planner and reflection (health stays open for probes),
/// under `transport`'s HTTP/2 limits. When `shutdown` completes every running job is stopped
/// ([`PlannerService::shut_down`]: each stream ends with its best plan), and streams get
/// [`Transport::drain`] to finish before this returns. No metrics port; see
/// [`serve_with_metrics`].
pub async fn serve_with(
    listener: TcpListener,
    service: PlannerService,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    serve_with_metrics(listener, None, service, security, transport, shutdown).await
}

/// [`serve_with`], and with `metrics` (bound by the caller, so a test may bind port 0 and
/// read the address) Prometheus metrics served there until the same `shutdown`: every call
/// counted, and `service`'s own figures ([`PlannerService::metrics`]).
pub async fn serve_with_metrics(
    listener: TcpListener,
    metrics: Option<TcpListener>,
    service: PlannerService,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let mut serving = Serving::new(security, transport).metrics_at(metrics);
    service.metrics().register(serving.registry_mut());
    let planner = PlannerServer::new(service.clone())
        .max_decoding_message_size(service.limits().max_message_bytes)
        .accept_compressed(CompressionEncoding::Gzip)
        .send_compressed(CompressionEncoding::Gzip);
    serving
        .serve(listener, planner, shutdown, move || service.shut_down())
        .await
}
