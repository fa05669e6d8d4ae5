//! # taskspace-sim
//!
//! The sim / robot bridge gRPC service (`taskspace.v1.Bridge`) over the rapier3d tabletop
//! physics of `taskspace-physics`, with grpc.health.v1 health and server reflection. Several
//! worlds live in one server, each with its own id.
//!
//! Run it in-process (tests, the client):
//!
//! ```no_run
//! # async fn run() -> Result<(), taskspace_sim::ServeError> {
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
//! let addr = listener.local_addr().unwrap();
//! tokio::spawn(taskspace_sim::serve(listener, taskspace_sim::DEFAULT_MAX_WORLDS, std::future::pending()));
//! // connect a taskspace_proto::v1::bridge_client::BridgeClient to format!("http://{addr}")
//! # Ok(()) }
//! ```
//!
//! With a metrics listener ([`serve_with_metrics`], the binary's `--metrics-listen ADDR`) it
//! also serves Prometheus metrics on that port: `taskspace_requests_total` for every call (see
//! `taskspace_serving::metrics`) and the bridge's own figures ([`metrics`]).

pub mod bench;
pub mod cli;
pub mod metrics;
pub mod perception_bench;
pub mod service;
pub mod worlds;

pub use service::{BridgeService, DEFAULT_MAX_WORLDS, SimLimits};
pub use taskspace_serving::ServeError;
pub use taskspace_serving::security::Security;
pub use taskspace_serving::transport::Transport;

use std::future::Future;
use std::sync::Arc;
use taskspace_proto::v1::bridge_server::BridgeServer;
use taskspace_serving::serve::Serving;
use tokio::net::TcpListener;
use tonic::codec::CompressionEncoding;

/// The name under which health reports the Bridge service.
pub const SERVICE_NAME: &str = "taskspace.v1.Bridge";

/// Serves the Bridge (holding at most `max_worlds` worlds), grpc.health.v1 and reflection on
/// `listener` until `shutdown` completes. Plaintext, no token, default limits otherwise; see
/// [`serve_with`].
pub async fn serve(
    listener: TcpListener,
    max_worlds: usize,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let limits = SimLimits {
        max_worlds,
        ..SimLimits::default()
    };
    serve_with(
        listener,
        limits,
        Security::default(),
        Transport::default(),
        shutdown,
    )
    .await
}

/// Serves the Bridge under `limits`, with optional TLS and bearer token on the Bridge and
/// reflection (health stays open for probes), under `transport`'s HTTP/2 limits; on shutdown,
/// running pushes stop at their next step and calls get the drain grace to finish
/// ([`Transport::serve_until`]). No metrics port; see [`serve_with_metrics`].
pub async fn serve_with(
    listener: TcpListener,
    limits: SimLimits,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    serve_with_metrics(listener, None, limits, security, transport, shutdown).await
}

/// [`serve_with`], and with `metrics` (bound by the caller, so a test may bind port 0 and
/// read the address) Prometheus metrics served there until the same `shutdown`: every call
/// counted, the pushes and the worlds ([`metrics`]).
pub async fn serve_with_metrics(
    listener: TcpListener,
    metrics: Option<TcpListener>,
    limits: SimLimits,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let service = Arc::new(BridgeService::with_limits(limits));
    serve_service(listener, metrics, service, security, transport, shutdown).await
}

/// [`serve_with_metrics`] of a service the caller made and keeps, to read its figures or wait
/// for a state of it ([`BridgeService::wait_until`]).
pub async fn serve_service(
    listener: TcpListener,
    metrics: Option<TcpListener>,
    service: Arc<BridgeService>,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let max_bytes = service.limits().max_message_bytes;
    let stop_pushes = service.shutdown_flag();
    let mut serving = Serving::new(security, transport).metrics_at(metrics);
    crate::metrics::register(&service, serving.registry_mut());
    // Idle worlds expire even when no call comes; the sweeper ends with the service.
    tokio::spawn(service::sweep_idle(Arc::downgrade(&service)));
    // A call past its deadline is DEADLINE_EXCEEDED: the handlers answer it with the state
    // the call left, the transport's guard for a call still arriving.
    let bridge = BridgeServer::from_arc(service)
        .max_decoding_message_size(max_bytes)
        .accept_compressed(CompressionEncoding::Gzip)
        .send_compressed(CompressionEncoding::Gzip);
    // On shutdown, stop running pushes first: draining then waits one physics step, not a
    // whole push.
    let stop = move || stop_pushes.store(true, std::sync::atomic::Ordering::Relaxed);
    serving.serve(listener, bridge, shutdown, stop).await
}
