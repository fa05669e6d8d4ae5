//! The first plan's latency as a client sees it: from sending a `PlanRequest` over loopback
//! gRPC to receiving the first `PlanImproved`, on the embedded planner. Printed by
//! `taskspace bench` (a benchmark, not a test).

use crate::scenario::Scenario;
use crate::transport::{ClientSecurity, connect_with};
use std::time::{Duration, Instant};
use taskspace_proto::v1;

/// Requests timed per scenario.
pub const REQUESTS: usize = 50;

/// Client-side times to the first improved plan, sorted.
pub struct Latency {
    /// The scenario probed.
    pub scenario: String,
    /// Client-side time to the first streamed plan, one per request.
    pub first_plan: Vec<Duration>,
}

impl Latency {
    fn quantile(&self, q: f64) -> Duration {
        let n = self.first_plan.len();
        self.first_plan
            .get(((n.max(1) - 1) as f64 * q).round() as usize)
            .copied()
            .unwrap_or_default()
    }

    /// One line: p50 and p90 in ms.
    pub fn format(&self) -> String {
        format!(
            "first plan over loopback gRPC, {}: p50 {:.1} ms, p90 {:.1} ms ({} requests, client-side)",
            self.scenario,
            self.quantile(0.5).as_secs_f64() * 1e3,
            self.quantile(0.9).as_secs_f64() * 1e3,
            self.first_plan.len()
        )
    }
}

/// Times [`REQUESTS`] requests for `s` (20 ms budget each, seeds 1…) against the planner at
/// `url`, one at a time, each read to its end; a request whose stream ends without an improved
/// plan is left out.
pub async fn first_plan_latency(url: &str, s: &Scenario) -> anyhow::Result<Latency> {
    let mut client = connect_with(url, &ClientSecurity::default()).await?;
    let mut request = crate::bench::request_of(s)?;
    let mut first_plan = Vec::with_capacity(REQUESTS);
    for seed in 1..=REQUESTS as u64 {
        request.options = Some(v1::PlannerOptions {
            budget_ms: 20,
            seed,
            ..Default::default()
        });
        let sent = Instant::now();
        let mut stream = client.plan(request.clone()).await?.into_inner();
        let mut first = None;
        // Read to the end: a stream dropped after its first plan leaves its job running out
        // its budget, and back-to-back requests would then find every planning slot busy.
        while let Some(u) = stream.message().await? {
            if let Some(v1::plan_update::Update::Improved(_)) = u.update {
                first.get_or_insert_with(|| sent.elapsed());
            }
        }
        first_plan.extend(first);
    }
    first_plan.sort();
    Ok(Latency {
        scenario: s.name.clone(),
        first_plan,
    })
}
