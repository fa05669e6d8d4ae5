//! `taskspace_requests_total{service,method,code}`: every finished gRPC call, counted by a
//! tower layer outside the transport's `Guard`, so it sees what the client sees (the guard's
//! own `DEADLINE_EXCEEDED` included).
//!
//! A call is counted once, when it ends: a unary call or a refused stream when its response
//! headers carry `grpc-status`, a stream when its trailers do, as `CANCELLED` when the client
//! goes away before either (its response or body dropped unfinished). Health
//! (`grpc.health.v1.Health`) and reflection (`grpc.reflection.v1.ServerReflection`) calls are
//! counted under their own service and method names; a path that names no method of the
//! taskspace, health or reflection protos counts as `service="unknown",method="unknown"`, so
//! no client can grow the label set.

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::registry::Registry;
use prost::Message;
use std::collections::HashMap;
use std::future::Future;
use std::pin::Pin;
use std::sync::LazyLock;
use std::task::{Context, Poll};
use tonic::body::Body;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The labels of one series of `taskspace_requests_total`.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct CallLabels {
    /// The gRPC service's full name, e.g. `taskspace.v1.Planner`.
    service: &'static str,
    /// The method, e.g. `Plan`.
    method: &'static str,
    /// The status code's name, e.g. `OK`, `INVALID_ARGUMENT`.
    code: &'static str,
}

/// The gRPC status codes' names, by number (as the gRPC spec spells them).
const CODE_NAMES: [&str; 17] = [
    "OK",
    "CANCELLED",
    "UNKNOWN",
    "INVALID_ARGUMENT",
    "DEADLINE_EXCEEDED",
    "NOT_FOUND",
    "ALREADY_EXISTS",
    "PERMISSION_DENIED",
    "RESOURCE_EXHAUSTED",
    "FAILED_PRECONDITION",
    "ABORTED",
    "OUT_OF_RANGE",
    "UNIMPLEMENTED",
    "INTERNAL",
    "UNAVAILABLE",
    "DATA_LOSS",
    "UNAUTHENTICATED",
];

/// The name of status code `code` (`UNKNOWN` for a number gRPC does not define).
pub fn code_name(code: tonic::Code) -> &'static str {
    CODE_NAMES.get(code as usize).copied().unwrap_or("UNKNOWN")
}

/// The code a `grpc-status` header or trailer says, if it is there.
fn status_in(headers: &http::HeaderMap) -> Option<&'static str> {
    let v = headers.get("grpc-status")?;
    let n: usize = v.to_str().ok()?.trim().parse().ok()?;
    Some(CODE_NAMES.get(n).copied().unwrap_or("UNKNOWN"))
}

/// Every method these servers can be called on, by request path (`/package.Service/Method`):
/// read once from the taskspace, health and reflection descriptor sets.
static METHODS: LazyLock<HashMap<String, (String, String)>> = LazyLock::new(|| {
    let sets = [
        taskspace_proto::FILE_DESCRIPTOR_SET,
        tonic_health::pb::FILE_DESCRIPTOR_SET,
        tonic_reflection::pb::v1::FILE_DESCRIPTOR_SET,
    ];
    let mut out = HashMap::new();
    for bytes in sets {
        let Ok(set) = prost_types::FileDescriptorSet::decode(bytes) else {
            continue;
        };
        for file in &set.file {
            for service in &file.service {
                let full = match file.package() {
                    "" => service.name().to_string(),
                    p => format!("{p}.{}", service.name()),
                };
                for m in &service.method {
                    let path = format!("/{full}/{}", m.name());
                    out.insert(path, (full.clone(), m.name().to_string()));
                }
            }
        }
    }
    out
});

/// The service and method a request path names, or `unknown` for both.
pub fn method_of(path: &str) -> (&'static str, &'static str) {
    METHODS
        .get(path)
        .map_or(("unknown", "unknown"), |(s, m)| (s.as_str(), m.as_str()))
}

/// The tower layer of [`Calls`], holding the counter it adds to.
#[derive(Clone, Debug)]
pub struct CallsLayer {
    calls: Family<CallLabels, Counter>,
}

impl CallsLayer {
    /// Registers `taskspace_requests_total` in `registry` and counts into it.
    pub fn register(registry: &mut Registry) -> CallsLayer {
        let calls = Family::<CallLabels, Counter>::default();
        registry.register(
            "requests",
            "Finished gRPC calls by service, method and status code name (streams when they end; CANCELLED when the client left first)",
            calls.clone(),
        );
        CallsLayer { calls }
    }
}

impl<S> tower_layer::Layer<S> for CallsLayer {
    type Service = Calls<S>;

    fn layer(&self, inner: S) -> Calls<S> {
        Calls {
            inner,
            calls: self.calls.clone(),
        }
    }
}

/// Counts every call `inner` answers once it ends (see the module's doc).
#[derive(Clone, Debug)]
pub struct Calls<S> {
    inner: S,
    calls: Family<CallLabels, Counter>,
}

impl<S, B> tower_service::Service<http::Request<B>> for Calls<S>
where
    S: tower_service::Service<http::Request<B>, Response = http::Response<Body>>,
    S::Future: Send + 'static,
    S::Error: Into<BoxError>,
{
    type Response = http::Response<Body>;
    type Error = BoxError;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, BoxError>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), BoxError>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, request: http::Request<B>) -> Self::Future {
        let (service, method) = method_of(request.uri().path());
        let tally = Tally {
            calls: Some(self.calls.clone()),
            service,
            method,
        };
        let call = self.inner.call(request);
        Box::pin(async move {
            match call.await {
                Ok(response) => Ok(tally.watch(response)),
                Err(e) => {
                    let e: BoxError = e.into();
                    let code = e
                        .downcast_ref::<tonic::Status>()
                        .map_or("UNKNOWN", |s| code_name(s.code()));
                    tally.record(code);
                    Err(e)
                }
            }
        })
    }
}

/// One call not yet counted; counted `CANCELLED` if dropped so.
struct Tally {
    calls: Option<Family<CallLabels, Counter>>,
    service: &'static str,
    method: &'static str,
}

impl Tally {
    /// Counts the call as ended with `code`.
    fn record(mut self, code: &'static str) {
        self.add(code);
    }

    fn add(&mut self, code: &'static str) {
        if let Some(calls) = self.calls.take() {
            calls
                .get_or_create(&CallLabels {
                    service: self.service,
                    method: self.method,
                    code,
                })
                .inc();
        }
    }

    /// Counts a response whose headers carry its status now; else counts it when its body's
    /// trailers arrive.
    fn watch(self, response: http::Response<Body>) -> http::Response<Body> {
        if let Some(code) = status_in(response.headers()) {
            self.record(code);
            return response;
        }
        response.map(|inner| {
            Body::new(Watched {
                inner,
                tally: Some(self),
            })
        })
    }
}

impl Drop for Tally {
    fn drop(&mut self) {
        self.add("CANCELLED");
    }
}

/// A response body whose trailers say how its call ended.
struct Watched {
    inner: Body,
    tally: Option<Tally>,
}

impl http_body::Body for Watched {
    type Data = bytes::Bytes;
    type Error = tonic::Status;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<bytes::Bytes>, tonic::Status>>> {
        let this = &mut *self;
        let frame = std::task::ready!(Pin::new(&mut this.inner).poll_frame(cx));
        let code = match &frame {
            Some(Ok(f)) => f.trailers_ref().and_then(status_in),
            Some(Err(s)) => Some(code_name(s.code())),
            // Ended without a status: not a gRPC answer.
            None => Some("UNKNOWN"),
        };
        if let Some(code) = code
            && let Some(t) = this.tally.take()
        {
            t.record(code);
        }
        Poll::Ready(frame)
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
    fn codes_are_named_as_grpc_spells_them() {
        assert_eq!(code_name(tonic::Code::Ok), "OK");
        assert_eq!(code_name(tonic::Code::InvalidArgument), "INVALID_ARGUMENT");
        assert_eq!(code_name(tonic::Code::Unauthenticated), "UNAUTHENTICATED");
        let mut h = http::HeaderMap::new();
        h.insert("grpc-status", "8".parse().unwrap());
        assert_eq!(status_in(&h), Some("RESOURCE_EXHAUSTED"));
        h.insert("grpc-status", "99".parse().unwrap());
        assert_eq!(status_in(&h), Some("UNKNOWN"));
    }

    #[test]
    fn paths_name_the_methods_of_the_protos_and_nothing_else() {
        assert_eq!(
            method_of("/taskspace.v1.Planner/Plan"),
            ("taskspace.v1.Planner", "Plan")
        );
        assert_eq!(
            method_of("/taskspace.v1.Bridge/ApplyPrimitive"),
            ("taskspace.v1.Bridge", "ApplyPrimitive")
        );
        assert_eq!(
            method_of("/grpc.health.v1.Health/Check"),
            ("grpc.health.v1.Health", "Check")
        );
        assert_eq!(
            method_of("/grpc.reflection.v1.ServerReflection/ServerReflectionInfo").1,
            "ServerReflectionInfo"
        );
        assert_eq!(
            method_of("/taskspace.v1.Planner/Nope"),
            ("unknown", "unknown")
        );
    }
}
