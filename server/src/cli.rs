//! The `taskspace-planner` command line, as clap reads it: the binary parses it, and the
//! container tests check command lines against it (`Cli::try_parse_from`).

use crate::limits;
use clap::Parser;

/// `taskspace-planner`: serve, or probe a server.
#[derive(Parser)]
#[command(
    name = "taskspace-planner",
    version,
    about = "The taskspace planner gRPC service (taskspace.v1.Planner)"
)]
pub struct Cli {
    /// A subcommand (none: serve).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub listen: String,
    /// Budget of a request that gives none, ms.
    #[arg(long, default_value_t = limits::DEFAULT_BUDGET_MS)]
    pub default_budget_ms: u64,
    /// Largest budget a request may have, ms.
    #[arg(long, default_value_t = limits::MAX_BUDGET_MS)]
    pub max_budget_ms: u64,
    /// Largest node cap a request may have.
    #[arg(long, default_value_t = limits::MAX_NODES)]
    pub max_nodes: usize,
    /// Most objects in a scene.
    #[arg(long, default_value_t = limits::MAX_OBJECTS)]
    pub max_objects: usize,
    /// Planning jobs at once (default: twice the cores); more are refused with RESOURCE_EXHAUSTED.
    #[arg(long)]
    pub max_jobs: Option<usize>,
    /// Largest request, bytes.
    #[arg(long, default_value_t = limits::MAX_MESSAGE_BYTES)]
    pub max_message_bytes: usize,
    /// Most parallel workers one request may ask for (default: the cores).
    #[arg(long)]
    pub max_workers: Option<usize>,
    /// TLS and token.
    #[command(flatten)]
    pub security: taskspace_serving::security::SecurityArgs,
    /// HTTP/2 limits: streams per connection, keepalive, body timeout, bytes in flight.
    #[command(flatten)]
    pub transport: taskspace_serving::transport::TransportArgs,
    /// Prometheus metrics on a port of their own (`--metrics-listen`).
    #[command(flatten)]
    pub metrics: taskspace_serving::metrics::MetricsArgs,
}

/// The subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Check a server's grpc.health.v1 status for the Planner: print `ADDR:
    /// taskspace.v1.Planner SERVING` and exit 0, or say why not and exit 1 (health checks).
    Probe {
        /// The planner's URL.
        #[arg(long, default_value = "http://127.0.0.1:50051")]
        addr: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_listen_parses_and_a_bad_one_names_the_flag() {
        let cli = Cli::try_parse_from(["taskspace-planner", "--metrics-listen", "0.0.0.0:9464"]);
        let want: std::net::SocketAddr = "0.0.0.0:9464".parse().unwrap();
        assert_eq!(cli.unwrap().metrics.metrics_listen, Some(want));
        let none = Cli::try_parse_from(["taskspace-planner"]).unwrap();
        assert_eq!(
            none.metrics.metrics_listen, None,
            "no metrics port by default"
        );
        let bad = Cli::try_parse_from(["taskspace-planner", "--metrics-listen", "localhost"]);
        let e = bad.err().expect("refused").to_string();
        assert!(e.contains("--metrics-listen"), "{e}");
    }
}
