//! What both services bound at the HTTP/2 level, written once: streams per connection,
//! keepalive, header size, how long a request's body may take to arrive and how many request
//! bytes may be held at once across all connections, and how long shutdown waits for streams
//! to drain. [`Transport::server`] is a tonic server builder with all of it applied, and
//! [`Guard`] the layer that enforces the two request-level bounds and the client's deadline.

use crate::metrics::CallsLayer;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::time::{Instant, Sleep};
use tonic::body::Body;
use tonic::transport::server::TcpIncoming;
use tower_layer::{Identity, Stack};

/// Default of [`Transport::max_streams`].
pub const MAX_STREAMS: u32 = 100;
/// Default of [`Transport::keepalive`], seconds.
pub const KEEPALIVE_S: u64 = 30;
/// Default of [`Transport::keepalive_timeout`], seconds.
pub const KEEPALIVE_TIMEOUT_S: u64 = 10;
/// Default of [`Transport::body_timeout`], seconds.
pub const BODY_TIMEOUT_S: u64 = 10;
/// Default of [`Transport::max_inflight_bytes`], MiB.
pub const MAX_INFLIGHT_MIB: usize = 256;
/// Default of [`Transport::max_header_bytes`], KiB.
pub const MAX_HEADER_KIB: u32 = 256;
/// Default of [`Transport::drain`], seconds.
pub const DRAIN_S: u64 = 2;

/// The HTTP/2 and request limits of one server.
#[derive(Clone, Debug)]
pub struct Transport {
    /// `SETTINGS_MAX_CONCURRENT_STREAMS`: streams one connection may have open at once; more
    /// are refused by the peer's own HTTP/2 stack (default [`MAX_STREAMS`]).
    pub max_streams: u32,
    /// Interval of HTTP/2 PINGs on every connection (default [`KEEPALIVE_S`]).
    pub keepalive: Duration,
    /// A connection whose peer does not answer a PING within this is closed, and its streams
    /// with it (default [`KEEPALIVE_TIMEOUT_S`]).
    pub keepalive_timeout: Duration,
    /// A request's body (its one message) must arrive within this of its headers, else the
    /// call ends `DEADLINE_EXCEEDED` and what it held is freed (default [`BODY_TIMEOUT_S`]).
    pub body_timeout: Duration,
    /// Request bytes held at once over all connections while bodies arrive; a body that would
    /// pass it ends `RESOURCE_EXHAUSTED` (default [`MAX_INFLIGHT_MIB`] MiB).
    pub max_inflight_bytes: usize,
    /// `SETTINGS_MAX_HEADER_LIST_SIZE`, bytes: metadata up to this reaches the service (a long
    /// token is refused by it, per stream); a larger header block ends the connection (default
    /// [`MAX_HEADER_KIB`] KiB).
    pub max_header_bytes: u32,
    /// On shutdown, how long in-flight streams may take to drain before the server exits
    /// anyway (default [`DRAIN_S`]).
    pub drain: Duration,
}

impl Default for Transport {
    fn default() -> Self {
        Transport {
            max_streams: MAX_STREAMS,
            keepalive: Duration::from_secs(KEEPALIVE_S),
            keepalive_timeout: Duration::from_secs(KEEPALIVE_TIMEOUT_S),
            body_timeout: Duration::from_secs(BODY_TIMEOUT_S),
            max_inflight_bytes: MAX_INFLIGHT_MIB << 20,
            max_header_bytes: MAX_HEADER_KIB << 10,
            drain: Duration::from_secs(DRAIN_S),
        }
    }
}

/// The flags of [`Transport`], flattened into both service binaries.
#[derive(clap::Args, Clone, Debug)]
pub struct TransportArgs {
    /// Streams one HTTP/2 connection may have open at once (SETTINGS_MAX_CONCURRENT_STREAMS).
    #[arg(long, default_value_t = MAX_STREAMS)]
    pub max_streams_per_connection: u32,
    /// Seconds between HTTP/2 keepalive PINGs.
    #[arg(long, default_value_t = KEEPALIVE_S)]
    pub keepalive_s: u64,
    /// A peer that does not answer a PING within this many seconds is disconnected.
    #[arg(long, default_value_t = KEEPALIVE_TIMEOUT_S)]
    pub keepalive_timeout_s: u64,
    /// Seconds a request's body may take to arrive (then DEADLINE_EXCEEDED).
    #[arg(long, default_value_t = BODY_TIMEOUT_S)]
    pub body_timeout_s: u64,
    /// MiB of request bodies held at once over all connections (then RESOURCE_EXHAUSTED).
    #[arg(long, default_value_t = MAX_INFLIGHT_MIB)]
    pub max_inflight_mib: usize,
    /// KiB of metadata (headers) one call may send.
    #[arg(long, default_value_t = MAX_HEADER_KIB)]
    pub max_header_kib: u32,
    /// Seconds shutdown waits for streams to drain before exiting anyway.
    #[arg(long, default_value_t = DRAIN_S)]
    pub drain_s: u64,
}

impl TransportArgs {
    /// The limits these flags ask for (a zero count or size is raised to one).
    pub fn load(&self) -> Transport {
        Transport {
            max_streams: self.max_streams_per_connection.max(1),
            keepalive: Duration::from_secs(self.keepalive_s.max(1)),
            keepalive_timeout: Duration::from_secs(self.keepalive_timeout_s.max(1)),
            body_timeout: Duration::from_secs(self.body_timeout_s.max(1)),
            max_inflight_bytes: self.max_inflight_mib.max(1) << 20,
            max_header_bytes: self.max_header_kib.max(1) << 10,
            drain: Duration::from_secs(self.drain_s),
        }
    }
}

impl Transport {
    /// A tonic server builder with these limits (serve it on [`Transport::incoming`]), its
    /// calls counted by `calls` (outside the [`Guard`], so the guard's own answers count too).
    pub fn server(
        &self,
        calls: CallsLayer,
    ) -> tonic::transport::Server<Stack<GuardLayer, Stack<CallsLayer, Identity>>> {
        tonic::transport::Server::builder()
            .max_concurrent_streams(self.max_streams)
            .http2_keepalive_interval(Some(self.keepalive))
            .http2_keepalive_timeout(Some(self.keepalive_timeout))
            .http2_max_header_list_size(self.max_header_bytes)
            .layer(calls)
            .layer(GuardLayer {
                body_timeout: self.body_timeout,
                budget: Arc::new(Budget {
                    held: AtomicUsize::new(0),
                    max: self.max_inflight_bytes,
                }),
            })
    }

    /// The connections `listener` accepts, with TCP_NODELAY (a streamed plan or a push's
    /// outcome leaves at once instead of waiting out Nagle and the peer's delayed ACK, ≈ 40 ms
    /// a message).
    pub fn incoming(&self, listener: tokio::net::TcpListener) -> TcpIncoming {
        TcpIncoming::from(listener).with_nodelay(Some(true))
    }

    /// Runs `serve` — a server given the signal it drains on — until `shutdown` completes;
    /// then `on_shutdown` runs (stop every job, every push), the signal fires, and in-flight
    /// streams get [`Transport::drain`] to finish before this returns anyway: a stream whose
    /// reader has stopped reading cannot hold the process up.
    pub async fn serve_until<'a, E, F>(
        &self,
        shutdown: impl Future<Output = ()> + Send + 'a,
        on_shutdown: impl FnOnce() + Send + 'a,
        serve: impl FnOnce(Pin<Box<dyn Future<Output = ()> + Send + 'a>>) -> F,
    ) -> Result<(), E>
    where
        F: Future<Output = Result<(), E>>,
    {
        let (fired_tx, fired) = tokio::sync::oneshot::channel::<()>();
        let signal = Box::pin(async move {
            shutdown.await;
            on_shutdown();
            let _ = fired_tx.send(());
        });
        let grace = self.drain;
        let late = async move {
            let _ = fired.await;
            tokio::time::sleep(grace).await;
        };
        tokio::select! {
            r = serve(signal) => r,
            () = late => {
                tracing::warn!(grace_s = grace.as_secs_f64(), "streams still open after the drain grace; exiting");
                Ok(())
            }
        }
    }
}

/// Request bytes held by bodies still arriving, over all connections.
#[derive(Debug)]
struct Budget {
    held: AtomicUsize,
    max: usize,
}

impl Budget {
    /// Takes `n` bytes, or none if that would pass the budget.
    fn take(&self, n: usize) -> bool {
        self.held
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |h| {
                h.checked_add(n).filter(|&t| t <= self.max)
            })
            .is_ok()
    }

    fn give(&self, n: usize) {
        self.held.fetch_sub(n, Ordering::SeqCst);
    }
}

/// When a call arrived, stamped into its request's extensions by [`Guard`] before the body is
/// read: the client's `grpc-timeout` counts from here (as tonic's own timer does), so a handler
/// that answers by its deadline reads it from [`Arrival`], not from when it started.
#[derive(Clone, Copy, Debug)]
pub struct Arrival(pub std::time::Instant);

/// The tower layer of [`Guard`].
#[derive(Clone, Debug)]
pub struct GuardLayer {
    body_timeout: Duration,
    budget: Arc<Budget>,
}

impl<S> tower_layer::Layer<S> for GuardLayer {
    type Service = Guard<S>;

    fn layer(&self, inner: S) -> Guard<S> {
        Guard {
            inner,
            layer: self.clone(),
        }
    }
}

/// Bounds every call: its body must arrive within the body timeout and within the in-flight
/// byte budget, and a call past the client's `grpc-timeout` ends `DEADLINE_EXCEEDED` (tonic's
/// own timer, which fires no earlier, would say `CANCELLED`). Stamps the call's [`Arrival`].
#[derive(Clone, Debug)]
pub struct Guard<S> {
    inner: S,
    layer: GuardLayer,
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

impl<S> tower_service::Service<http::Request<Body>> for Guard<S>
where
    S: tower_service::Service<http::Request<Body>, Response = http::Response<Body>>,
    S::Future: Send + 'static,
    S::Error: Into<BoxError>,
{
    type Response = http::Response<Body>;
    type Error = BoxError;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, BoxError>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), BoxError>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, mut request: http::Request<Body>) -> Self::Future {
        // Read now, before tonic starts its own timer for the same header, so this one is due
        // no later than tonic's.
        let now = Instant::now();
        request.extensions_mut().insert(Arrival(now.into_std()));
        let deadline = request
            .headers()
            .get("grpc-timeout")
            .and_then(|v| v.to_str().ok())
            .and_then(taskspace_proto::deadline::parse_grpc_timeout)
            .map(|d| (now + d, d));
        let (parts, body) = request.into_parts();
        let body = Body::new(Metered {
            inner: body,
            due: Box::pin(tokio::time::sleep_until(now + self.layer.body_timeout)),
            timeout: self.layer.body_timeout,
            held: 0,
            budget: self.layer.budget.clone(),
        });
        let call = self.inner.call(http::Request::from_parts(parts, body));
        Box::pin(async move {
            let Some((at, d)) = deadline else {
                return call.await.map_err(Into::into);
            };
            match tokio::time::timeout_at(at, call).await {
                Ok(r) => r.map_err(Into::into),
                Err(_) => Ok(tonic::Status::deadline_exceeded(format!(
                    "the call's deadline ({} ms) passed",
                    d.as_secs_f64() * 1e3
                ))
                .into_http()),
            }
        })
    }
}

/// A request body under the body timeout and the in-flight budget; gives its bytes back when
/// dropped (once its message is decoded, or the call ends).
struct Metered {
    inner: Body,
    due: Pin<Box<Sleep>>,
    timeout: Duration,
    held: usize,
    budget: Arc<Budget>,
}

impl Drop for Metered {
    fn drop(&mut self) {
        self.budget.give(self.held);
    }
}

impl http_body::Body for Metered {
    type Data = bytes::Bytes;
    type Error = BoxError;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<bytes::Bytes>, BoxError>>> {
        let this = &mut *self;
        match Pin::new(&mut this.inner).poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                let n = frame.data_ref().map_or(0, |d| d.len());
                if !this.budget.take(n) {
                    return Poll::Ready(Some(Err(Box::new(tonic::Status::resource_exhausted(
                        format!(
                            "request bodies in flight would pass this server's {} MiB; retry later",
                            this.budget.max >> 20
                        ),
                    )))));
                }
                this.held += n;
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Ready(other) => Poll::Ready(other.map(|r| r.map_err(Into::into))),
            Poll::Pending => match this.due.as_mut().poll(cx) {
                Poll::Ready(()) => Poll::Ready(Some(Err(Box::new(
                    tonic::Status::deadline_exceeded(format!(
                        "the request's body did not arrive within {} s",
                        this.timeout.as_secs_f64()
                    )),
                )))),
                Poll::Pending => Poll::Pending,
            },
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_refuses_what_would_pass_it_and_takes_back_what_is_given() {
        let b = Budget {
            held: AtomicUsize::new(0),
            max: 10,
        };
        assert!(b.take(6));
        assert!(!b.take(5));
        assert!(b.take(4));
        b.give(6);
        assert!(b.take(5));
        assert_eq!(b.held.load(Ordering::SeqCst), 9);
    }

    #[test]
    fn flags_default_to_the_constants() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            t: TransportArgs,
        }
        let t = Cli::parse_from(["x"]).t.load();
        let d = Transport::default();
        assert_eq!(t.max_streams, d.max_streams);
        assert_eq!(t.keepalive, d.keepalive);
        assert_eq!(t.body_timeout, d.body_timeout);
        assert_eq!(t.max_inflight_bytes, d.max_inflight_bytes);
        assert_eq!(t.max_header_bytes, d.max_header_bytes);
        assert_eq!(t.drain, d.drain);
    }
}
