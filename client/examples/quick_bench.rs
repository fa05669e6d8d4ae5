//! The bench's table for a few scenarios with GD on, without the CLI: for tuning the planner.
//! `cargo run --release -p taskspace-client --example quick_bench -- SEEDS BUDGET_MS NAME...`
use std::path::Path;
use std::time::Duration;
use taskspace_client::{bench, scenario};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(3);
    let budget: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let refs = scenario::load_references(Path::new("scenarios/reference.json"))?;
    let mut rows = Vec::new();
    for name in &args[2.min(args.len())..] {
        let s = scenario::Scenario::load(Path::new(&format!("scenarios/{name}.json")))?;
        rows.push(bench::bench_scenario(
            &s,
            &refs[&s.name],
            true,
            seeds,
            Duration::from_millis(budget),
        )?);
    }
    print!("{}", bench::format_rows(&rows));
    Ok(())
}
