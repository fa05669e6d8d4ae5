//! `probe`, as both service binaries answer it: one grpc.health.v1 check of a server, said in
//! one line (health checks of containers and orchestrators run it).

use std::process::ExitCode;
use std::time::Duration;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};

/// The longest a `probe` waits for its answer, connecting included.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(5);

/// One grpc.health.v1 check of `service` at `addr`, at most [`PROBE_TIMEOUT`]. Prints
/// `ADDR: SERVICE SERVING` (stdout, exit 0) or `ADDR: SERVICE not serving (WHY)` (stderr,
/// exit 1).
pub async fn probe(addr: &str, service: &str) -> ExitCode {
    let why = match tokio::time::timeout(PROBE_TIMEOUT, check(addr, service)).await {
        Ok(Ok(s)) if s == ServingStatus::Serving as i32 => {
            println!("{addr}: {service} SERVING");
            return ExitCode::SUCCESS;
        }
        Ok(Ok(s)) => ServingStatus::try_from(s)
            .map_or_else(|_| format!("status {s}"), |s| s.as_str_name().to_string()),
        Ok(Err(e)) => causes(e.as_ref()),
        Err(_) => format!("no answer within {} s", PROBE_TIMEOUT.as_secs()),
    };
    eprintln!("{addr}: {service} not serving ({why})");
    ExitCode::from(1)
}

/// The serving status `addr` reports for `service`.
async fn check(addr: &str, service: &str) -> Result<i32, Box<dyn std::error::Error>> {
    let channel = tonic::transport::Endpoint::from_shared(addr.to_string())?
        .connect_timeout(Duration::from_secs(2))
        .timeout(Duration::from_secs(2))
        .connect()
        .await?;
    let reply = HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: service.into(),
        })
        .await?;
    Ok(reply.into_inner().status)
}

/// An error and its causes, each said once (tonic's errors repeat their source's message).
fn causes(e: &dyn std::error::Error) -> String {
    let mut out = String::new();
    let mut next = Some(e);
    while let Some(err) = next {
        let m = err.to_string();
        if !out.contains(&m) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&m);
        }
        next = err.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Outer(std::io::Error);
    impl std::fmt::Display for Outer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "transport error: {}", self.0)
        }
    }
    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn a_cause_repeated_by_its_error_is_said_once() {
        let e = Outer(std::io::Error::other("connection refused"));
        assert_eq!(causes(&e), "transport error: connection refused");
    }

    #[tokio::test]
    async fn a_probe_of_nothing_fails_with_the_reason() {
        assert_eq!(
            probe("http://127.0.0.1:1", "taskspace.v1.Planner").await,
            ExitCode::from(1)
        );
    }
}
