//! Every Bridge call answers `DEADLINE_EXCEEDED` by its client's deadline.
//!
//! tonic's server runs its own timer on `grpc-timeout`, outside every service, and when it
//! fires first answers `CANCELLED` "Timeout expired" — for a deadline of 1 µs, while the
//! request's body is still being read, before any handler runs. [`ByDeadline`] wraps the
//! Bridge service inside that timer: it stamps the call's [`Arrival`], and answers
//! `DEADLINE_EXCEEDED` itself [`MARGIN`] before the deadline. tonic's timer polls the service
//! first and ticks in whole milliseconds, so it never fires before this one has answered.

use std::pin::Pin;
use std::time::{Duration, Instant};

use taskspace_proto::deadline::parse_grpc_timeout;
use tonic::body::Body;
use tonic::codegen::{Service, http};
use tonic::server::NamedService;

/// When a Bridge call arrived, stamped by [`ByDeadline`] before
/// the body is decoded: the client's deadline counts from here, as tonic's own timer does.
#[derive(Clone, Copy, Debug)]
pub struct Arrival(pub Instant);

/// What a push stopped by its deadline leaves (the proto's contract on ApplyPrimitive).
pub(crate) const PART_PUSHED: &str = "the push may have started, so the world may be part-pushed: Observe before retrying (Observe waits for the stopped push and shows where it left the objects)";

/// How much earlier than the client's deadline (from the call's arrival) [`ByDeadline`]
/// answers: one tick of tokio's millisecond timer wheel.
pub const MARGIN: Duration = Duration::from_millis(1);

/// The Bridge service `S`, answering `DEADLINE_EXCEEDED` by each call's deadline (the call's
/// future is then dropped, which stops its push at the next step).
#[derive(Clone, Debug)]
pub struct ByDeadline<S>(pub S);

impl<S: NamedService> NamedService for ByDeadline<S> {
    const NAME: &'static str = S::NAME;
}

/// A finished call, or the deadline's answer.
type Answer<E> = Pin<Box<dyn Future<Output = Result<http::Response<Body>, E>> + Send>>;

impl<S> Service<http::Request<Body>> for ByDeadline<S>
where
    S: Service<http::Request<Body>, Response = http::Response<Body>>,
    S::Future: Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = S::Error;
    type Future = Answer<S::Error>;

    fn poll_ready(
        &mut self,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Result<(), Self::Error>> {
        self.0.poll_ready(cx)
    }

    fn call(&mut self, mut request: http::Request<Body>) -> Self::Future {
        let arrived = Instant::now();
        request.extensions_mut().insert(Arrival(arrived));
        let timeout = request
            .headers()
            .get("grpc-timeout")
            .and_then(|v| v.to_str().ok())
            .and_then(parse_grpc_timeout);
        let push = request.uri().path().contains("/Apply");
        let call = self.0.call(request);
        let Some(timeout) = timeout else {
            return Box::pin(call);
        };
        let at = (arrived + timeout)
            .checked_sub(MARGIN)
            .map_or(arrived, |d| d.max(arrived));
        Box::pin(async move {
            tokio::select! {
                biased;
                answer = call => answer,
                () = tokio::time::sleep_until(at.into()) => Ok(expired(push)),
            }
        })
    }
}

/// The `DEADLINE_EXCEEDED` answer of a call cut by its deadline.
fn expired(push: bool) -> http::Response<Body> {
    let after = if push {
        PART_PUSHED
    } else {
        "the call may not have finished"
    };
    tonic::Status::deadline_exceeded(format!(
        "the client's deadline (grpc-timeout) passed before the call finished; {after}"
    ))
    .into_http()
}
