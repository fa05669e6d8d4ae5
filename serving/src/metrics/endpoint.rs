//! The metrics port: plain HTTP/1.1 on hyper, `GET /metrics` (or `HEAD`) answers the
//! registry in OpenMetrics text ([`OPENMETRICS`]), any other path 404 and any other method
//! 405. One request per connection, at most [`MAX_SCRAPERS`] connections at once (more are
//! closed unanswered) and each at most [`SCRAPE_TIMEOUT`], so the port cannot hold the
//! process's memory or tasks; it runs beside the gRPC server and never takes its locks for
//! longer than copying the figures out.

use bytes::Bytes;
use http_body_util::Full;
use hyper::{Method, Request, Response, StatusCode};
use prometheus_client::registry::Registry;
use std::convert::Infallible;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio::task::JoinSet;

/// The content type of the answer: OpenMetrics text 1.0.0, which Prometheus reads.
pub const OPENMETRICS: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";
/// The path the metrics are served at.
pub const PATH: &str = "/metrics";
/// Scrapes served at once; a connection beyond is closed at once.
pub const MAX_SCRAPERS: usize = 8;
/// The longest one connection may take, from accept to the last byte of the answer.
pub const SCRAPE_TIMEOUT: Duration = Duration::from_secs(10);

/// The OpenMetrics text of `registry` (with its closing `# EOF`).
pub fn encode(registry: &Registry) -> String {
    let mut out = String::new();
    if let Err(e) = prometheus_client::encoding::text::encode(&mut out, registry) {
        tracing::warn!(error = %e, "encoding the metrics failed");
    }
    out
}

/// The answer to one request.
fn answer<B>(request: &Request<B>, registry: &Registry) -> Response<Full<Bytes>> {
    let plain = |status: StatusCode, text: &'static str| {
        let mut r = Response::new(Full::new(Bytes::from_static(text.as_bytes())));
        *r.status_mut() = status;
        r.headers_mut().insert(
            hyper::header::CONTENT_TYPE,
            hyper::header::HeaderValue::from_static("text/plain; charset=utf-8"),
        );
        r
    };
    if request.uri().path() != PATH {
        return plain(
            StatusCode::NOT_FOUND,
            "not found: the metrics are at /metrics\n",
        );
    }
    if request.method() != Method::GET && request.method() != Method::HEAD {
        let mut r = plain(StatusCode::METHOD_NOT_ALLOWED, "GET or HEAD /metrics\n");
        r.headers_mut().insert(
            hyper::header::ALLOW,
            hyper::header::HeaderValue::from_static("GET, HEAD"),
        );
        return r;
    }
    let mut r = Response::new(Full::new(Bytes::from(encode(registry))));
    r.headers_mut().insert(
        hyper::header::CONTENT_TYPE,
        hyper::header::HeaderValue::from_static(OPENMETRICS),
    );
    r
}

/// Serves one connection: one request, then closed.
async fn connection(stream: tokio::net::TcpStream, registry: Arc<Registry>) {
    let service = hyper::service::service_fn(move |request| {
        let r = answer(&request, &registry);
        async move { Ok::<_, Infallible>(r) }
    });
    let served = hyper::server::conn::http1::Builder::new()
        .keep_alive(false)
        .serve_connection(hyper_util::rt::TokioIo::new(stream), service);
    match tokio::time::timeout(SCRAPE_TIMEOUT, served).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::debug!(error = %e, "a metrics connection failed"),
        Err(_) => tracing::debug!("a metrics connection took too long; closed"),
    }
}

/// Serves `registry` on `listener` until `shutdown` completes; connections still open then are
/// closed.
pub async fn serve(
    listener: TcpListener,
    registry: Arc<Registry>,
    shutdown: impl Future<Output = ()>,
) {
    let slots = Arc::new(Semaphore::new(MAX_SCRAPERS));
    let mut open = JoinSet::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            Some(_) = open.join_next(), if !open.is_empty() => {}
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => {
                    let Ok(slot) = slots.clone().try_acquire_owned() else {
                        tracing::debug!("too many metrics connections at once; one closed");
                        continue;
                    };
                    let registry = registry.clone();
                    open.spawn(async move {
                        connection(stream, registry).await;
                        drop(slot);
                    });
                }
                Err(e) => {
                    // Out of descriptors or the like: wait a little rather than spin.
                    tracing::warn!(error = %e, "accepting a metrics connection failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
        }
    }
    open.abort_all();
}
