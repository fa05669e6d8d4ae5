//! The `taskspace` subcommands, one file each, each with an `exec` that the binary's
//! dispatcher calls with the parsed arguments: `plan`, `learn`, `run`, `bench`, `generate`
//! and `load`. What they share — the client's security from the global flags, and a service
//! URL or one started in-process — is here.

pub mod bench;
pub mod generate;
pub mod learn;
pub mod load;
pub mod plan;
pub mod run;

use crate::cli::Cli;
use crate::embedded::{self, Embedded};
use crate::transport::{self, ClientSecurity, Conn};
use anyhow::Context;
use std::future::Future;
use taskspace_proto::v1::bridge_client::BridgeClient;
use taskspace_proto::v1::planner_client::PlannerClient;

/// How the client reaches its servers, from the global `--token` and `--tls-ca` (the CA's
/// file read now, so a wrong path fails before any work).
pub fn security(cli: &Cli) -> anyhow::Result<ClientSecurity> {
    Ok(ClientSecurity {
        token: cli.token.clone(),
        tls_ca: match &cli.tls_ca {
            Some(p) => Some(std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
            None => None,
        },
    })
}

/// A service's URL: `url` when given, else that of one `start` runs in-process on a loopback
/// port, kept alive in `started` for as long as the caller holds it.
async fn url_or_start(
    url: Option<String>,
    start: impl Future<Output = anyhow::Result<Embedded>>,
    started: &mut Vec<Embedded>,
) -> anyhow::Result<String> {
    if let Some(url) = url {
        return Ok(url);
    }
    let service = start.await?;
    let url = service.url.clone();
    started.push(service);
    Ok(url)
}

/// The embedded planner with the server's default limits.
async fn start_planner() -> anyhow::Result<Embedded> {
    embedded::start_planner(taskspace_server::Limits::default()).await
}

/// Connects to a planner at `url`, the error naming it.
async fn connect_planner(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<PlannerClient<Conn>> {
    transport::connect_with(url, security)
        .await
        .with_context(|| format!("connecting to the planner at {url}"))
}

/// Connects to a bridge at `url`, the error naming it.
async fn connect_bridge(
    url: &str,
    security: &ClientSecurity,
) -> anyhow::Result<BridgeClient<Conn>> {
    transport::connect_bridge(url, security)
        .await
        .with_context(|| format!("connecting to the bridge at {url}"))
}
