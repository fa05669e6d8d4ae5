//! How the client reaches a service: the connection ([`Conn`]: balanced per call over the
//! replicas a target names, with the bearer token added), TLS and token ([`ClientSecurity`]),
//! and which failures are worth a retry ([`retryable`], [`Backoff`]).

pub mod balanced;
pub mod replicas;
pub mod target;

pub use balanced::{Balanced, Spread};
pub use replicas::{Replicas, Served};
pub use target::{Resolve, SystemResolver, Target};

use anyhow::Context as _;
use std::sync::{Arc, Weak};
use std::time::Duration;
use taskspace_proto::v1::bridge_client::BridgeClient;
use taskspace_proto::v1::planner_client::PlannerClient;
use tonic::Code;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, ClientTlsConfig, Endpoint};

/// A connection to a planner or bridge: calls balanced over its replicas ([`Balanced`]), each
/// with the bearer token, if any.
pub type Conn = InterceptedService<Balanced, BearerToken>;

/// How the client reaches a server: a token (`--token`, `TASKSPACE_TOKEN`) and the CA that
/// signed an `https://` server's certificate (`--tls-ca`).
#[derive(Clone, Default)]
pub struct ClientSecurity {
    /// Sent as `authorization: Bearer TOKEN`.
    pub token: Option<String>,
    /// PEM of the CA (or the self-signed certificate) to trust for `https://` URLs.
    pub tls_ca: Option<Vec<u8>>,
}

impl std::fmt::Debug for ClientSecurity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClientSecurity")
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .field("tls_ca", &self.tls_ca.is_some())
            .finish()
    }
}

/// Adds `authorization: Bearer TOKEN` to each request (nothing without a token).
#[derive(Clone, Default)]
pub struct BearerToken(Option<MetadataValue<Ascii>>);

impl BearerToken {
    /// The interceptor for `token`.
    pub fn new(token: Option<&str>) -> anyhow::Result<Self> {
        Ok(BearerToken(match token {
            Some(t) => Some(
                format!("Bearer {t}")
                    .parse()
                    .map_err(|_| anyhow::anyhow!("the token must be printable ASCII"))?,
            ),
            None => None,
        }))
    }
}

impl tonic::service::Interceptor for BearerToken {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(v) = &self.0 {
            request.metadata_mut().insert("authorization", v.clone());
        }
        Ok(request)
    }
}

/// A connection to `url`, one of:
/// - one URL (`http://` or `https://`, the latter verified against `--tls-ca`), connected now
///   so a wrong address or certificate fails here; it reconnects by itself after the server
///   restarts, and calls in between fail with `UNAVAILABLE` (see [`retryable`]);
/// - several URLs separated by commas (`http://a:50051,http://b:50051`), connected lazily;
/// - `dns:///HOST:PORT`: every address HOST resolves to (Swarm's `tasks.planner`, a headless
///   Kubernetes Service), resolved now (no address is an error) and again every
///   [`target::RESOLVE_EVERY`] while the connection lives, so replicas that come and go are
///   followed; `https` with `--tls-ca`, verified against HOST.
///
/// With several replicas every call goes to the less loaded of two (see [`Replicas`]).
pub async fn channel(url: &str, security: &ClientSecurity) -> anyhow::Result<Conn> {
    channel_resolving(url, security, Arc::new(SystemResolver)).await
}

/// [`channel`], resolving `dns:///` targets with `resolver`.
pub async fn channel_resolving(
    url: &str,
    security: &ClientSecurity,
    resolver: Arc<dyn Resolve>,
) -> anyhow::Result<Conn> {
    let replicas = replicas_resolving(url, security, resolver).await?;
    conn_over(replicas, security)
}

/// A connection balanced over `replicas`, with `security`'s token (keep the set to read what
/// each replica was sent, [`Replicas::served`]).
pub fn conn_over(replicas: Arc<Replicas>, security: &ClientSecurity) -> anyhow::Result<Conn> {
    let token = BearerToken::new(security.token.as_deref())?;
    Ok(InterceptedService::new(Balanced::new(replicas), token))
}

/// The replica set `url` names, as [`channel`] reads it, resolving `dns:///` targets with
/// `resolver`.
pub async fn replicas_resolving(
    url: &str,
    security: &ClientSecurity,
    resolver: Arc<dyn Resolve>,
) -> anyhow::Result<Arc<Replicas>> {
    Ok(match Target::parse(url)? {
        Target::Urls(urls) if urls.len() == 1 => {
            let channel = endpoint(&urls[0], security)?.connect().await?;
            Replicas::of(vec![(urls[0].clone(), channel)])
        }
        Target::Urls(urls) => {
            let set = Arc::new(Replicas::default());
            let endpoints = urls
                .iter()
                .map(|u| Ok((u.clone(), endpoint(u, security)?)))
                .collect::<anyhow::Result<Vec<_>>>()?;
            set.update(endpoints);
            set
        }
        Target::Dns { host, port } => follow_dns(&host, port, security, resolver)
            .await
            .with_context(|| url.to_string())?,
    })
}

/// The replicas `host` resolves to on `port`, kept up to date by a task that re-resolves every
/// [`target::RESOLVE_EVERY`] until the set is dropped (a failed or empty answer keeps the set).
async fn follow_dns(
    host: &str,
    port: u16,
    security: &ClientSecurity,
    resolver: Arc<dyn Resolve>,
) -> anyhow::Result<Arc<Replicas>> {
    let set = Arc::new(Replicas::default());
    let first = resolve_members(&*resolver, host, port, security).await?;
    anyhow::ensure!(!first.is_empty(), "{host} resolves to no address");
    set.update(first);
    let (weak, host, security) = (Arc::downgrade(&set), host.to_string(), security.clone());
    tokio::spawn(async move { refresh(weak, &host, port, &security, &*resolver).await });
    Ok(set)
}

async fn refresh(
    set: Weak<Replicas>,
    host: &str,
    port: u16,
    security: &ClientSecurity,
    resolver: &dyn Resolve,
) {
    loop {
        tokio::time::sleep(target::RESOLVE_EVERY).await;
        let Some(set) = set.upgrade() else { return };
        match resolve_members(resolver, host, port, security).await {
            Ok(members) if !members.is_empty() => {
                if set.update(members) {
                    tracing::info!(replicas = ?set.keys(), "{host}: replicas changed");
                }
            }
            Ok(_) => tracing::warn!("{host} resolves to no address; keeping the last replicas"),
            Err(e) => tracing::warn!("{host}: {e:#}; keeping the last replicas"),
        }
    }
}

/// Every address of `host` as a replica URL and endpoint (`https` verified against `host`
/// when a CA is given).
async fn resolve_members(
    resolver: &dyn Resolve,
    host: &str,
    port: u16,
    security: &ClientSecurity,
) -> anyhow::Result<Vec<(String, Endpoint)>> {
    let addrs = resolver.resolve(host, port).await?;
    let scheme = if security.tls_ca.is_some() {
        "https"
    } else {
        "http"
    };
    addrs
        .into_iter()
        .map(|a| {
            let url = replicas::url_of(scheme, a);
            let mut e = endpoint(&url, security)?;
            if let Some(ca) = &security.tls_ca {
                e = e.tls_config(
                    ClientTlsConfig::new()
                        .ca_certificate(Certificate::from_pem(ca))
                        .domain_name(host),
                )?;
            }
            Ok((url, e))
        })
        .collect()
}

/// The endpoint of one server URL, with TLS for `https://`.
fn endpoint(url: &str, security: &ClientSecurity) -> anyhow::Result<Endpoint> {
    let mut endpoint = Endpoint::from_shared(url.to_string())?
        .connect_timeout(Duration::from_secs(5))
        .tcp_nodelay(true);
    if url.starts_with("https://") {
        let ca = security.tls_ca.as_ref().ok_or_else(|| {
            anyhow::anyhow!("{url}: an https:// server needs --tls-ca PEM (the CA or self-signed certificate to trust)")
        })?;
        endpoint = endpoint
            .tls_config(ClientTlsConfig::new().ca_certificate(Certificate::from_pem(ca)))?;
    }
    Ok(endpoint)
}

/// Whether a failed call may succeed if retried after a pause: the server is down or
/// restarting (`UNAVAILABLE`, a broken connection as `UNKNOWN`/`CANCELLED`) or busy
/// (`RESOURCE_EXHAUSTED`), or the connection itself failed under the call — a server shutting
/// down gracefully sends HTTP/2 `GOAWAY`, which tonic reports as `INTERNAL "h2 protocol
/// error"` with the transport error as its source. Everything else is the request's fault and
/// is not retried.
pub fn retryable(status: &tonic::Status) -> bool {
    matches!(
        status.code(),
        Code::Unavailable | Code::Unknown | Code::Cancelled | Code::ResourceExhausted
    ) || broke_in_transport(status)
}

/// Whether the status's cause chain holds a transport (connection) error rather than an
/// answer from the server.
fn broke_in_transport(status: &tonic::Status) -> bool {
    let mut cause = std::error::Error::source(status);
    while let Some(e) = cause {
        if e.is::<tonic::transport::Error>() {
            return true;
        }
        cause = e.source();
    }
    false
}

/// Exponential backoff with a bounded number of attempts.
#[derive(Clone, Debug)]
pub struct Backoff {
    next: Duration,
    max: Duration,
    left: u32,
}

impl Backoff {
    /// `attempts` retries, the first after `first`, doubling up to `max`.
    pub fn new(first: Duration, max: Duration, attempts: u32) -> Self {
        Backoff {
            next: first,
            max,
            left: attempts,
        }
    }

    /// Sleeps before the next retry; `false` when no retry is left.
    pub async fn wait(&mut self) -> bool {
        if self.left == 0 {
            return false;
        }
        self.left -= 1;
        tokio::time::sleep(self.next).await;
        self.next = (self.next * 2).min(self.max);
        true
    }
}

impl Default for Backoff {
    /// 8 retries from 100 ms, doubling to 3 s: about 12 s in all.
    fn default() -> Self {
        Backoff::new(Duration::from_millis(100), Duration::from_secs(3), 8)
    }
}

/// Connects to a planner at `url`, without a token or CA (see [`connect_with`]).
pub async fn connect(url: &str) -> anyhow::Result<PlannerClient<Conn>> {
    connect_with(url, &ClientSecurity::default()).await
}

/// Connects to a planner at `url` with a token and/or TLS.
pub async fn connect_with(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<PlannerClient<Conn>> {
    let conn = channel(url, security).await?;
    Ok(PlannerClient::new(conn).max_decoding_message_size(64 * 1024 * 1024))
}

/// Connects to a bridge at `url` with a token and/or TLS.
pub async fn connect_bridge(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<BridgeClient<Conn>> {
    let conn = channel(url, security).await?;
    Ok(BridgeClient::new(conn).max_decoding_message_size(64 * 1024 * 1024))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn backoff_doubles_to_its_cap_and_runs_out() {
        let mut b = Backoff::new(Duration::from_millis(1), Duration::from_millis(4), 4);
        let mut waits = Vec::new();
        while {
            waits.push(b.next);
            b.wait().await
        } {}
        // Slept 1, 2, 4, 4 ms; the fifth call finds no retry left.
        let ms: Vec<u128> = waits.iter().map(Duration::as_millis).collect();
        assert_eq!(ms, vec![1, 2, 4, 4, 4]);
        assert!(!b.wait().await, "still none left");
    }

    #[test]
    fn only_transient_failures_are_retried() {
        for code in [
            tonic::Code::Unavailable,
            tonic::Code::Unknown,
            tonic::Code::Cancelled,
            tonic::Code::ResourceExhausted,
        ] {
            assert!(retryable(&tonic::Status::new(code, "")), "{code:?}");
        }
        for code in [
            tonic::Code::InvalidArgument,
            tonic::Code::FailedPrecondition,
            tonic::Code::Unauthenticated,
            tonic::Code::Internal,
            tonic::Code::DeadlineExceeded,
        ] {
            assert!(!retryable(&tonic::Status::new(code, "")), "{code:?}");
        }
    }

    #[tokio::test]
    async fn a_connection_that_broke_under_the_call_is_retried_whatever_its_code() {
        // What a server's graceful shutdown looks like to a call in flight: INTERNAL "h2
        // protocol error" caused by a transport error.
        let refused = Endpoint::from_static("http://127.0.0.1:1")
            .connect()
            .await
            .expect_err("nothing listens on port 1");
        let mut status = tonic::Status::internal("h2 protocol error: http2 error");
        status.set_source(std::sync::Arc::new(refused));
        assert!(retryable(&status));
        assert!(!retryable(&tonic::Status::internal("h2 protocol error")));
    }
}
