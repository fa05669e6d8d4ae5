//! The client's connection as one tower service over a [`Replicas`] set: every call picks its
//! replica (per request, not per connection), holds it until its response body ends, and marks
//! it failed when its transport breaks or it answers that it is going away.

use super::replicas::{Lease, Replicas};
use bytes::Bytes;
use http_body::Frame;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use tonic::body::Body;
use tonic::codegen::{Service, StdError};

/// Puts a call on the `i`-th replica that is up (in URL order, modulo their number) instead of
/// the balancer's choice: set as a request extension, it spreads a portfolio's members over
/// distinct replicas.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spread(pub usize);

/// Every call on the replica [`Replicas::pick`] chooses.
#[derive(Clone, Debug)]
pub struct Balanced {
    replicas: Arc<Replicas>,
}

impl Balanced {
    /// Calls balanced over `replicas`.
    pub fn new(replicas: Arc<Replicas>) -> Self {
        Balanced { replicas }
    }

    /// The set calls are balanced over.
    pub fn replicas(&self) -> &Arc<Replicas> {
        &self.replicas
    }
}

/// `grpc-status` 14: the replica is shutting down or cannot serve.
fn unavailable(headers: &http::HeaderMap) -> bool {
    headers.get("grpc-status").is_some_and(|v| v == "14")
}

impl Service<http::Request<Body>> for Balanced {
    type Response = http::Response<Body>;
    type Error = StdError;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, StdError>> + Send>>;

    fn poll_ready(&mut self, _cx: &mut Context<'_>) -> Poll<Result<(), StdError>> {
        // Readiness is the chosen replica's, awaited in `call`.
        Poll::Ready(Ok(()))
    }

    fn call(&mut self, request: http::Request<Body>) -> Self::Future {
        let spread = request.extensions().get::<Spread>().map(|s| s.0);
        let lease = self.replicas.pick(spread);
        Box::pin(async move {
            let lease = lease.ok_or_else(|| {
                Box::new(tonic::Status::unavailable(
                    "no replica is known (DNS gave none)",
                )) as StdError
            })?;
            let mut channel = lease.channel();
            let sent = async {
                std::future::poll_fn(|cx| channel.poll_ready(cx)).await?;
                channel.call(request).await
            };
            match sent.await {
                Ok(response) => {
                    if unavailable(response.headers()) {
                        lease.fail();
                    }
                    Ok(response.map(|inner| {
                        Body::new(Leased {
                            inner,
                            lease: Some(lease),
                        })
                    }))
                }
                Err(e) => {
                    lease.fail();
                    Err(e.into())
                }
            }
        })
    }
}

/// A response body that holds its call's [`Lease`] until it ends.
struct Leased {
    inner: Body,
    lease: Option<Lease>,
}

impl http_body::Body for Leased {
    type Data = Bytes;
    type Error = tonic::Status;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, tonic::Status>>> {
        let polled = Pin::new(&mut self.inner).poll_frame(cx);
        match &polled {
            Poll::Ready(Some(Err(_))) => {
                if let Some(l) = self.lease.take() {
                    l.fail();
                }
            }
            Poll::Ready(Some(Ok(frame))) => {
                if frame.trailers_ref().is_some_and(unavailable)
                    && let Some(l) = &self.lease
                {
                    l.fail();
                }
            }
            Poll::Ready(None) => self.lease = None,
            Poll::Pending => {}
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}
