//! The operators' metrics, shared by both services: the registry a service's figures live in
//! ([`Metrics`], every name under the prefix `taskspace_`), the per-call counter beside the
//! transport's guard ([`calls`], `taskspace_requests_total`), and the plain HTTP endpoint that
//! serves them in Prometheus' OpenMetrics text format on a port of its own ([`endpoint`],
//! `GET /metrics`, 404 elsewhere).
//!
//! The metrics port is opened only when the binary is given `--metrics-listen ADDR`
//! ([`MetricsArgs`]); it is plaintext and carries no token (it shows counts and timings, never
//! a request's content), so keep it on a network only the scraper reaches. The figures are
//! kept whether or not a port is open: each is an atomic add or a short lock, never a wait on
//! the scraper.

pub mod calls;
pub mod endpoint;

pub use calls::CallsLayer;

use prometheus_client::registry::Registry;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use tokio::net::TcpListener;

/// The prefix of every metric name.
pub const PREFIX: &str = "taskspace";

/// The `--metrics-listen` flag, flattened into both service binaries.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct MetricsArgs {
    /// Serve Prometheus metrics (OpenMetrics text, `GET /metrics`) on this address, e.g.
    /// 0.0.0.0:9464; plaintext and without the token. Unset: no metrics port is opened.
    #[arg(long, value_name = "ADDR")]
    pub metrics_listen: Option<SocketAddr>,
}

/// A metrics listener that could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// Binding `--metrics-listen`'s address failed (in use, not this host's, no permission);
    /// the reason is its source.
    #[error("--metrics-listen {addr}: cannot listen there")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// Why it could not be bound.
        source: std::io::Error,
    },
}

impl MetricsArgs {
    /// The metrics listener the flag asks for, bound now (so a taken port fails at startup,
    /// naming the flag); `None` without the flag.
    pub async fn bind(&self) -> Result<Option<TcpListener>, MetricsError> {
        let Some(addr) = self.metrics_listen else {
            return Ok(None);
        };
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| MetricsError::Bind { addr, source })?;
        if let Ok(at) = listener.local_addr() {
            tracing::info!(%at, "metrics at http://{at}{}", endpoint::PATH);
        }
        Ok(Some(listener))
    }
}

/// One service's metrics: the registry its figures are registered in, with the per-call
/// counter (`taskspace_requests_total`) already there.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    calls: CallsLayer,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// A registry under [`PREFIX`] holding the per-call counter.
    pub fn new() -> Self {
        let mut registry = Registry::with_prefix(PREFIX);
        let calls = CallsLayer::register(&mut registry);
        Metrics { registry, calls }
    }

    /// The registry, for a service to register its own figures in.
    pub fn registry_mut(&mut self) -> &mut Registry {
        &mut self.registry
    }

    /// The layer counting every finished call into this registry (give it to the transport's
    /// `Transport::server`).
    pub fn calls(&self) -> CallsLayer {
        self.calls.clone()
    }

    /// The OpenMetrics text of every figure now, as the endpoint serves it.
    pub fn encode(&self) -> String {
        endpoint::encode(&self.registry)
    }

    /// Runs `serve` — a server given the signal it shuts down on — and, with a `listener`,
    /// the metrics endpoint beside it on the same signal: the endpoint stops accepting when
    /// `shutdown` completes (or when `serve` returns first), and this returns what `serve`
    /// returned once both have ended. Without a listener no port is opened.
    pub async fn serve_beside<'a, F>(
        self,
        listener: Option<TcpListener>,
        shutdown: impl Future<Output = ()> + Send + 'a,
        serve: impl FnOnce(Pin<Box<dyn Future<Output = ()> + Send + 'a>>) -> F,
    ) -> F::Output
    where
        F: Future,
    {
        let Some(listener) = listener else {
            return serve(Box::pin(shutdown)).await;
        };
        // Dropped when the signal fires, or with `serve`'s future if that ends first: either
        // way the endpoint's receiver completes.
        let (fired, stop) = tokio::sync::oneshot::channel::<()>();
        let signal = Box::pin(async move {
            shutdown.await;
            drop(fired);
        });
        let registry = Arc::new(self.registry);
        let metrics = endpoint::serve(listener, registry, async {
            let _ = stop.await;
        });
        let (out, ()) = tokio::join!(serve(signal), metrics);
        out
    }
}
