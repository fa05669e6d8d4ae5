//! Optional transport security shared by both services: TLS (rustls with ring) and a bearer
//! token checked by an interceptor on the Planner and Bridge services. Both are off unless
//! configured; health stays open for probes (reflection is behind the token too). A listener
//! reachable beyond loopback without them is warned about ([`warn_exposure`]).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tonic::transport::{Identity, ServerTlsConfig};

/// Errors loading the security settings.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    /// A PEM or token file could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A token was given but is empty (or only whitespace).
    #[error("the bearer token from {0} is empty")]
    EmptyToken(String),
    /// Only one of the certificate and the key was given.
    #[error("--tls-cert and --tls-key go together")]
    HalfTls,
}

/// A server's certificate chain and private key, PEM.
#[derive(Clone)]
pub struct TlsPem {
    /// Certificate chain, PEM.
    pub cert: Vec<u8>,
    /// Private key, PEM.
    pub key: Vec<u8>,
}

impl std::fmt::Debug for TlsPem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TlsPem { .. }")
    }
}

/// How a server protects its Planner or Bridge service. `Default`: plaintext, no token.
#[derive(Clone, Default)]
pub struct Security {
    /// Serve TLS with this identity.
    pub tls: Option<TlsPem>,
    /// Require `authorization: Bearer TOKEN` on the Planner / Bridge methods.
    pub token: Option<String>,
}

impl std::fmt::Debug for Security {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Security")
            .field("tls", &self.tls.is_some())
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .finish()
    }
}

fn read(path: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(path).map_err(|source| SecurityError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// The TLS and bearer-token flags of both service binaries (both off by default), flattened
/// into each binary's clap definition.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SecurityArgs {
    /// Serve TLS with this certificate chain (PEM); needs --tls-key.
    #[arg(long)]
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM).
    #[arg(long)]
    pub tls_key: Option<PathBuf>,
    /// Require `authorization: Bearer TOKEN` on every call but grpc.health.v1 (server
    /// reflection needs it too).
    #[arg(long, env = "TASKSPACE_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Read the token from the first line of this file (wins over --token).
    #[arg(long)]
    pub token_file: Option<PathBuf>,
}

impl SecurityArgs {
    /// The security these flags ask for (see [`Security::from_flags`]).
    pub fn load(&self) -> Result<Security, SecurityError> {
        Security::from_flags(
            self.tls_cert.as_deref(),
            self.tls_key.as_deref(),
            self.token.as_deref(),
            self.token_file.as_deref(),
        )
    }
}

impl Security {
    /// From command-line flags: `--tls-cert`/`--tls-key` (both or neither), and a token given
    /// directly (`--token`, `TASKSPACE_TOKEN`) or in a file (`--token-file`, first line; wins).
    pub fn from_flags(
        tls_cert: Option<&Path>,
        tls_key: Option<&Path>,
        token: Option<&str>,
        token_file: Option<&Path>,
    ) -> Result<Self, SecurityError> {
        let tls = match (tls_cert, tls_key) {
            (Some(c), Some(k)) => Some(TlsPem {
                cert: read(c)?,
                key: read(k)?,
            }),
            (None, None) => None,
            _ => return Err(SecurityError::HalfTls),
        };
        let token = match (token_file, token) {
            (Some(path), _) => {
                let text = String::from_utf8_lossy(&read(path)?).into_owned();
                let t = text.lines().next().unwrap_or("").trim().to_string();
                if t.is_empty() {
                    return Err(SecurityError::EmptyToken(path.display().to_string()));
                }
                Some(t)
            }
            (None, Some(t)) => {
                let t = t.trim();
                if t.is_empty() {
                    return Err(SecurityError::EmptyToken("--token".into()));
                }
                Some(t.to_string())
            }
            (None, None) => None,
        };
        Ok(Security { tls, token })
    }

    /// The rustls configuration to serve with, if TLS is on.
    pub fn server_tls(&self) -> Option<ServerTlsConfig> {
        self.tls
            .as_ref()
            .map(|t| ServerTlsConfig::new().identity(Identity::from_pem(&t.cert, &t.key)))
    }

    /// The interceptor that checks the token (lets everything through without one).
    pub fn interceptor(&self) -> RequireToken {
        RequireToken {
            expected: self
                .token
                .as_ref()
                .map(|t| Arc::from(format!("Bearer {t}").into_bytes().into_boxed_slice())),
        }
    }
}

/// Warns when `addr` is reachable beyond loopback without a token (anyone who reaches the port
/// can `what`), or when a token would travel without TLS.
pub fn warn_exposure(addr: SocketAddr, security: &Security, what: &str) {
    let exposed = !addr.ip().is_loopback();
    if exposed && security.token.is_none() {
        tracing::warn!(%addr, "listening beyond loopback without --token: anyone who reaches this port can {what}");
    }
    if exposed && security.token.is_some() && security.tls.is_none() {
        tracing::warn!(%addr, "the bearer token travels in plaintext: add --tls-cert/--tls-key");
    }
}

/// Why a request was refused by [`RequireToken`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// No `authorization` metadata.
    #[error("authorization: this server requires a bearer token (authorization: Bearer TOKEN)")]
    Missing,
    /// A token that is not the server's.
    #[error("authorization: wrong bearer token")]
    Wrong,
}

impl From<AuthError> for tonic::Status {
    fn from(e: AuthError) -> Self {
        match e {
            AuthError::Missing | AuthError::Wrong => tonic::Status::unauthenticated(e.to_string()),
        }
    }
}

/// Checks `authorization: Bearer TOKEN` in constant time; `UNAUTHENTICATED` otherwise.
#[derive(Clone)]
pub struct RequireToken {
    expected: Option<Arc<[u8]>>,
}

impl RequireToken {
    /// Checks one request's metadata.
    pub fn check(&self, metadata: &tonic::metadata::MetadataMap) -> Result<(), AuthError> {
        let Some(expected) = &self.expected else {
            return Ok(());
        };
        let given = metadata
            .get("authorization")
            .ok_or(AuthError::Missing)?
            .as_bytes();
        if constant_time_eq(given, expected) {
            Ok(())
        } else {
            Err(AuthError::Wrong)
        }
    }
}

impl tonic::service::Interceptor for RequireToken {
    fn call(&mut self, request: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        self.check(request.metadata())?;
        Ok(request)
    }
}

/// Compares without an early exit on the first differing byte (the length is not secret).
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::metadata::MetadataMap;

    fn with(auth: Option<&str>) -> MetadataMap {
        let mut m = MetadataMap::new();
        if let Some(a) = auth {
            m.insert("authorization", a.parse().unwrap());
        }
        m
    }

    #[test]
    fn the_token_is_checked_only_when_configured() {
        let open = Security::default().interceptor();
        assert_eq!(open.check(&with(None)), Ok(()));
        let s = Security {
            token: Some("s3cret".into()),
            ..Default::default()
        };
        let guard = s.interceptor();
        assert_eq!(guard.check(&with(None)), Err(AuthError::Missing));
        assert_eq!(
            guard.check(&with(Some("Bearer nope"))),
            Err(AuthError::Wrong)
        );
        assert_eq!(guard.check(&with(Some("s3cret"))), Err(AuthError::Wrong));
        assert_eq!(guard.check(&with(Some("Bearer s3cret"))), Ok(()));
        assert!(
            !format!("{s:?}").contains("s3cret"),
            "Debug hides the token"
        );
    }

    #[test]
    fn flags_need_both_tls_files_and_a_non_empty_token() {
        assert!(matches!(
            Security::from_flags(Some(Path::new("c.pem")), None, None, None),
            Err(SecurityError::HalfTls)
        ));
        assert!(matches!(
            Security::from_flags(None, None, Some("  "), None),
            Err(SecurityError::EmptyToken(_))
        ));
        let s = Security::from_flags(None, None, Some(" t "), None).unwrap();
        assert_eq!(s.token.as_deref(), Some("t"));
    }
}
