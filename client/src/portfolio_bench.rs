//! `taskspace bench --portfolio K`: one replica against a portfolio of K at the same budget, over
//! gRPC, per scenario and seed — the median share of the gap to the best known optimum each
//! closes, and how often the portfolio did at least as well. Runs against `--planner` (e.g.
//! `dns:///tasks.planner:50051` on a stack) or, without it, K planners started in-process.

use crate::plan::{self, QuerySettings};
use crate::portfolio::stream_best;
use crate::scenario::{Reference, Scenario};
use crate::stream::Streamed;
use crate::transport::{ClientSecurity, Conn, connect_with};
use std::collections::BTreeMap;
use std::path::PathBuf;
use taskspace_proto::v1::planner_client::PlannerClient;

/// What the portfolio bench runs.
#[derive(Clone, Debug)]
pub struct PortfolioBench {
    /// Members of the portfolio.
    pub members: u32,
    /// Seeds per scenario (the single replica and the portfolio's first member share each).
    pub seeds: u64,
    /// Budget of every query, ms.
    pub budget_ms: u64,
}

/// One scenario's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PortfolioRow {
    /// The scenario.
    pub scenario: String,
    /// Median gap closed by one replica.
    pub single_gap: f64,
    /// Median gap closed by the portfolio.
    pub portfolio_gap: f64,
    /// Seeds where the portfolio closed at least the single replica's gap.
    pub at_least_as_good: usize,
    /// Seeds run.
    pub seeds: usize,
}

/// Runs the bench over `scenarios` on `client` and prints a table; returns its rows.
pub async fn bench_portfolio(
    client: &PlannerClient<Conn>,
    scenarios: &[PathBuf],
    refs: &BTreeMap<String, Reference>,
    bench: &PortfolioBench,
) -> anyhow::Result<Vec<PortfolioRow>> {
    println!(
        "{:<10} {:>6} {:>11} {:>14} {:>10}",
        "scenario", "seeds", "single.gap", "portfolio.gap", "p>=single"
    );
    let mut rows = Vec::new();
    for path in scenarios {
        let s = Scenario::load(path)?;
        let reference = refs
            .get(&s.name)
            .ok_or_else(|| anyhow::anyhow!("{}: no reference for it", s.name))?;
        let row = bench_one(client, &s, reference, bench).await?;
        println!(
            "{:<10} {:>6} {:>11.3} {:>14.3} {:>7}/{}",
            row.scenario,
            row.seeds,
            row.single_gap,
            row.portfolio_gap,
            row.at_least_as_good,
            row.seeds
        );
        rows.push(row);
    }
    Ok(rows)
}

async fn bench_one(
    client: &PlannerClient<Conn>,
    s: &Scenario,
    reference: &Reference,
    bench: &PortfolioBench,
) -> anyhow::Result<PortfolioRow> {
    let models = s.reference_models()?;
    let gap = |cost: f64| (reference.c_init - cost) / (reference.c_init - reference.c_opt);
    let (mut single, mut portfolio, mut better) = (Vec::new(), Vec::new(), 0);
    for seed in 1..=bench.seeds {
        let settings = QuerySettings {
            budget_ms: bench.budget_ms,
            seed: seed * 1000,
            workers: 1,
            ..Default::default()
        };
        let request = plan::request(s, models.clone(), None, &settings);
        let mut c = client.clone();
        let one = cost_of(stream_best(&mut c, request.clone(), 1, None).await?);
        let many = cost_of(stream_best(&mut c, request, bench.members, None).await?);
        better += usize::from(gap(many) >= gap(one) - 1e-9);
        single.push(gap(one));
        portfolio.push(gap(many));
    }
    Ok(PortfolioRow {
        scenario: s.name.clone(),
        single_gap: crate::bench::median(single).unwrap_or(f64::NAN),
        portfolio_gap: crate::bench::median(portfolio).unwrap_or(f64::NAN),
        at_least_as_good: better,
        seeds: bench.seeds as usize,
    })
}

/// The final plan's cost (the start's when the planner found none).
fn cost_of(s: Streamed) -> f64 {
    s.finished
        .plan
        .as_ref()
        .map_or(s.finished.initial_cost, |p| p.cost)
}

/// A client over `url`, or over `members` planners started in-process (kept in `started`).
pub async fn planners(
    url: Option<String>,
    members: u32,
    started: &mut Vec<crate::embedded::Embedded>,
) -> anyhow::Result<PlannerClient<Conn>> {
    let url = match url {
        Some(u) => u,
        None => {
            let mut urls = Vec::new();
            for _ in 0..members.max(1) {
                let e = crate::embedded::start_planner(taskspace_server::Limits::default()).await?;
                urls.push(e.url.clone());
                started.push(e);
            }
            urls.join(",")
        }
    };
    connect_with(&url, &ClientSecurity::default()).await
}
