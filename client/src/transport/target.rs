//! Where a server is, as the command line names it: one URL, a comma-separated list of them, or
//! a DNS name whose every address is a replica (`dns:///tasks.planner:50051`, the gRPC name
//! syntax), re-resolved while the client runs so replicas that come and go are followed.

use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::time::Duration;

/// How often a `dns:///` target is resolved again.
pub const RESOLVE_EVERY: Duration = Duration::from_secs(2);

/// A server target as given by `--planner`/`--server`/`--sim`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Target {
    /// Fixed URLs (`http://` or `https://`), one or more.
    Urls(Vec<String>),
    /// Every address `host` resolves to, on `port`, re-resolved every [`RESOLVE_EVERY`].
    Dns {
        /// The name to resolve (`tasks.planner`: one A record per Swarm task; a headless
        /// Kubernetes Service's name: one per ready pod).
        host: String,
        /// The port every replica listens on.
        port: u16,
    },
}

/// A target that cannot be read.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TargetError {
    /// Nothing but separators.
    #[error("no server URL given")]
    Empty,
    /// A `dns:` target not of the form `dns:///HOST:PORT`.
    #[error("{0}: a DNS target is dns:///HOST:PORT (e.g. dns:///tasks.planner:50051)")]
    Dns(String),
    /// A `dns:` target mixed into a comma-separated list.
    #[error("{0}: a dns:/// target stands alone, not in a comma-separated list")]
    Mixed(String),
}

impl Target {
    /// Reads `text`: `dns:///HOST:PORT`, or URLs separated by commas.
    pub fn parse(text: &str) -> Result<Target, TargetError> {
        let text = text.trim();
        if let Some(rest) = text.strip_prefix("dns:") {
            return dns(text, rest);
        }
        let urls: Vec<String> = text
            .split(',')
            .map(str::trim)
            .filter(|u| !u.is_empty())
            .map(str::to_string)
            .collect();
        if let Some(u) = urls.iter().find(|u| u.starts_with("dns:")) {
            return Err(TargetError::Mixed(u.clone()));
        }
        if urls.is_empty() {
            return Err(TargetError::Empty);
        }
        Ok(Target::Urls(urls))
    }
}

/// `dns:///HOST:PORT` (an authority between the slashes, `dns://AUTH/HOST:PORT`, is not
/// supported: the system resolver is always used).
fn dns(text: &str, rest: &str) -> Result<Target, TargetError> {
    let bad = || TargetError::Dns(text.to_string());
    let name = rest.strip_prefix("///").ok_or_else(bad)?;
    let (host, port) = name.rsplit_once(':').ok_or_else(bad)?;
    let port: u16 = port.parse().map_err(|_| bad())?;
    let valid = |c: char| c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '_';
    if host.is_empty() || port == 0 || !host.chars().all(valid) {
        return Err(bad());
    }
    Ok(Target::Dns {
        host: host.to_string(),
        port,
    })
}

/// The addresses a name stands for now. The system resolver in use, a fixed table in tests.
pub trait Resolve: Send + Sync + 'static {
    /// Every address of `host` on `port`, in any order.
    fn resolve(
        &self,
        host: &str,
        port: u16,
    ) -> Pin<Box<dyn Future<Output = std::io::Result<Vec<SocketAddr>>> + Send + '_>>;
}

/// The system's resolver (`getaddrinfo`, as `tokio::net::lookup_host` calls it).
#[derive(Clone, Copy, Debug, Default)]
pub struct SystemResolver;

impl Resolve for SystemResolver {
    fn resolve(
        &self,
        host: &str,
        port: u16,
    ) -> Pin<Box<dyn Future<Output = std::io::Result<Vec<SocketAddr>>> + Send + '_>> {
        let name = format!("{host}:{port}");
        Box::pin(async move {
            let mut addrs: Vec<SocketAddr> = tokio::net::lookup_host(name).await?.collect();
            addrs.sort();
            addrs.dedup();
            Ok(addrs)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_and_lists_are_read_as_urls() {
        assert_eq!(
            Target::parse(" http://a:1 , http://b:2,").unwrap(),
            Target::Urls(vec!["http://a:1".into(), "http://b:2".into()])
        );
        assert_eq!(Target::parse(" , "), Err(TargetError::Empty));
    }

    #[test]
    fn a_dns_target_names_a_host_and_a_port() {
        assert_eq!(
            Target::parse("dns:///tasks.planner:50051").unwrap(),
            Target::Dns {
                host: "tasks.planner".into(),
                port: 50051
            }
        );
        for bad in [
            "dns:///tasks.planner",
            "dns://tasks.planner:50051",
            "dns:///:50051",
            "dns:///a:0",
            "dns:///a:99999",
            "dns:///a b:1",
            "dns://8.8.8.8/a:1",
        ] {
            assert!(
                matches!(Target::parse(bad), Err(TargetError::Dns(_))),
                "{bad}"
            );
        }
        assert!(matches!(
            Target::parse("http://a:1,dns:///b:2"),
            Err(TargetError::Mixed(_))
        ));
    }

    #[tokio::test]
    async fn the_system_resolver_finds_localhost() {
        let addrs = SystemResolver.resolve("localhost", 7).await.unwrap();
        assert!(!addrs.is_empty());
        assert!(addrs.iter().all(|a| a.port() == 7 && a.ip().is_loopback()));
    }
}
