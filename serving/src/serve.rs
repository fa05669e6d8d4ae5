//! Serving one taskspace gRPC service, written once for both: the service and server reflection
//! behind the bearer token, grpc.health.v1 open for probes and reporting the service serving,
//! optional TLS, the transport's HTTP/2 limits and guard, every call counted, the metrics port
//! beside it on the same shutdown, and the drain grace after it.

use crate::metrics::Metrics;
use crate::security::{RequireToken, Security};
use crate::transport::Transport;
use prometheus_client::registry::Registry;
use std::convert::Infallible;
use std::future::Future;
use tokio::net::TcpListener;
use tonic::body::Body;
use tonic::server::NamedService;
use tonic::service::interceptor::InterceptedService;

/// Errors starting or running a server.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The reflection service could not load the descriptors.
    #[error("reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    /// The transport failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
}

/// Server reflection (v1) over the taskspace and health descriptors, behind `security`'s token
/// like every call but health.
pub fn reflection(
    security: &Security,
) -> Result<
    InterceptedService<
        tonic_reflection::server::v1::ServerReflectionServer<
            impl tonic_reflection::server::v1::ServerReflection,
        >,
        RequireToken,
    >,
    tonic_reflection::server::Error,
> {
    let service = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(taskspace_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    Ok(InterceptedService::new(service, security.interceptor()))
}

/// How a service is served — everything but the service itself: its security, its transport
/// limits, the metrics registry its figures go in and where (if anywhere) they are served.
#[derive(Debug)]
pub struct Serving {
    security: Security,
    transport: Transport,
    figures: Metrics,
    metrics: Option<TcpListener>,
}

impl Serving {
    /// Serving with `security` under `transport`'s limits, a registry holding only the per-call
    /// counter, and no metrics port.
    pub fn new(security: Security, transport: Transport) -> Self {
        Serving {
            security,
            transport,
            figures: Metrics::new(),
            metrics: None,
        }
    }

    /// Also serves the metrics on `listener` (bound by the caller, so a taken port fails at
    /// startup and a test may bind port 0 and read the address); `None`: no metrics port.
    pub fn metrics_at(mut self, listener: Option<TcpListener>) -> Self {
        self.metrics = listener;
        self
    }

    /// The registry, for the service to register its own figures in.
    pub fn registry_mut(&mut self) -> &mut Registry {
        self.figures.registry_mut()
    }

    /// Serves `service` (its message size and compression already set) behind the token, with
    /// health and reflection, on `listener` until `shutdown` completes; then `on_shutdown` runs
    /// (stop every job, every push), the server stops accepting, and in-flight streams get the
    /// transport's drain grace to finish before this returns ([`Transport::serve_until`]).
    pub async fn serve<S>(
        self,
        listener: TcpListener,
        service: S,
        shutdown: impl Future<Output = ()> + Send,
        on_shutdown: impl FnOnce() + Send,
    ) -> Result<(), ServeError>
    where
        S: tower_service::Service<
                http::Request<Body>,
                Response = http::Response<Body>,
                Error = Infallible,
            > + NamedService
            + Clone
            + Send
            + Sync
            + 'static,
        S::Future: Send + 'static,
    {
        let Serving {
            security,
            transport,
            figures,
            metrics,
        } = self;
        let (reporter, health) = tonic_health::server::health_reporter();
        reporter.set_serving::<S>().await;
        let reflection = reflection(&security)?;
        let guarded = InterceptedService::new(service, security.interceptor());
        let mut builder = transport.server(figures.calls());
        if let Some(tls) = security.server_tls() {
            builder = builder.tls_config(tls)?;
        }
        let router = builder
            .add_service(health)
            .add_service(reflection)
            .add_service(guarded);
        figures
            .serve_beside(metrics, shutdown, |shutdown| {
                transport.serve_until(shutdown, on_shutdown, |signal| {
                    router.serve_with_incoming_shutdown(transport.incoming(listener), signal)
                })
            })
            .await?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::pin::Pin;
    use std::process::ExitCode;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use taskspace_proto::v1;
    use taskspace_proto::v1::planner_client::PlannerClient;
    use taskspace_proto::v1::planner_server::{Planner, PlannerServer};
    use tokio_stream::Stream;

    /// A planner that answers every evaluation with an empty response.
    struct Stub;

    #[tonic::async_trait]
    impl Planner for Stub {
        type PlanStream = Pin<Box<dyn Stream<Item = Result<v1::PlanUpdate, tonic::Status>> + Send>>;

        async fn plan(
            &self,
            _: tonic::Request<v1::PlanRequest>,
        ) -> Result<tonic::Response<Self::PlanStream>, tonic::Status> {
            Err(tonic::Status::unimplemented("a stub"))
        }

        async fn evaluate(
            &self,
            _: tonic::Request<v1::EvaluateRequest>,
        ) -> Result<tonic::Response<v1::EvaluateResponse>, tonic::Status> {
            Ok(tonic::Response::new(v1::EvaluateResponse::default()))
        }
    }

    #[tokio::test]
    async fn health_is_open_the_service_is_behind_the_token_and_shutdown_runs_its_hook() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let security = Security {
            token: Some("s3cret".into()),
            ..Default::default()
        };
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let hook_ran = Arc::new(AtomicBool::new(false));
        let hook = hook_ran.clone();
        let server = tokio::spawn(Serving::new(security, Transport::default()).serve(
            listener,
            PlannerServer::new(Stub),
            async {
                let _ = stopped.await;
            },
            move || hook.store(true, Ordering::SeqCst),
        ));
        let serving = crate::probe(&url, "taskspace.v1.Planner").await;
        assert_eq!(serving, ExitCode::SUCCESS, "health reports the service");
        let mut client = PlannerClient::connect(url.clone()).await.unwrap();
        let refused = client.evaluate(v1::EvaluateRequest::default()).await;
        assert_eq!(refused.unwrap_err().code(), tonic::Code::Unauthenticated);
        let mut call = tonic::Request::new(v1::EvaluateRequest::default());
        let bearer = "Bearer s3cret".parse().unwrap();
        call.metadata_mut().insert("authorization", bearer);
        assert!(client.evaluate(call).await.is_ok(), "the token lets it in");
        drop(client);
        stop.send(()).unwrap();
        server.await.unwrap().unwrap();
        assert!(hook_ran.load(Ordering::SeqCst), "on_shutdown ran");
    }
}
