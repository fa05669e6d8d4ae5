//! # taskspace-server
//!
//! The planner gRPC service (`taskspace.v1.Planner`) with grpc.health.v1 health and server
//! reflection. Handlers only validate and convert (through `taskspace-proto`), schedule the
//! pure core planner on a blocking thread, and stream its anytime plans; a drop guard on the
//! response stream stops the planner when the client goes away.

pub mod cli;
pub mod deadline;
pub mod limits;
pub mod message_size;
pub mod observer;
pub mod service;

pub use limits::Limits;
pub use service::PlannerService;

use std::future::Future;
pub use taskspace_proto::security::Security;
use taskspace_proto::transport::Transport;
use taskspace_proto::v1::planner_server::PlannerServer;
use tokio::net::TcpListener;
use tonic::codec::CompressionEncoding;
use tonic::service::interceptor::InterceptedService;

/// Errors starting or running the server.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The reflection service could not load the descriptors.
    #[error("reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
}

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
/// [`Transport::drain`] to finish before this returns.
pub async fn serve_with(
    listener: TcpListener,
    service: PlannerService,
    security: Security,
    transport: Transport,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), ServeError> {
    let max_bytes = service.limits().max_message_bytes;
    let (reporter, health) = tonic_health::server::health_reporter();
    reporter
        .set_serving::<PlannerServer<PlannerService>>()
        .await;
    let reflection = taskspace_proto::serving::reflection(&security)?;
    let stopper = service.clone();
    let planner = InterceptedService::new(
        PlannerServer::new(service)
            .max_decoding_message_size(max_bytes)
            .accept_compressed(CompressionEncoding::Gzip)
            .send_compressed(CompressionEncoding::Gzip),
        security.interceptor(),
    );
    let mut builder = transport.server();
    if let Some(tls) = security.server_tls() {
        builder = builder.tls_config(tls)?;
    }
    let router = builder
        .add_service(health)
        .add_service(reflection)
        .add_service(planner);
    transport
        .serve_until(
            shutdown,
            move || stopper.shut_down(),
            |signal| router.serve_with_incoming_shutdown(transport.incoming(listener), signal),
        )
        .await?;
    Ok(())
}
