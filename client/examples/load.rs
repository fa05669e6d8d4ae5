//! Load: N concurrent streaming plans against one planner on loopback, bounded in count and
//! time. Prints completed / rejected (RESOURCE_EXHAUSTED) / failed, p50 and p99 time to first
//! plan (first improvement, or the final message if none), and, given `--server-pid`, the
//! server's peak resident memory (VmHWM). Run by `scripts/load.sh`.

use anyhow::Context;
use clap::Parser;
use std::time::{Duration, Instant};
use taskspace_client::plan::{self, ClientSecurity, PlanSettings};
use taskspace_client::scenario::Scenario;
use taskspace_proto::v1;
use tonic::Code;

#[derive(Parser)]
struct Args {
    /// Planner URL (loopback).
    #[arg(long, default_value = "http://127.0.0.1:50561")]
    url: String,
    /// Streams open at once.
    #[arg(long, default_value_t = 64)]
    concurrency: usize,
    /// Requests in all.
    #[arg(long, default_value_t = 128)]
    requests: usize,
    /// Budget of each plan, ms.
    #[arg(long, default_value_t = 500)]
    budget_ms: u64,
    /// Give up on the whole run after this many seconds.
    #[arg(long, default_value_t = 120)]
    timeout_s: u64,
    /// The scenario.
    #[arg(long, default_value = "scenarios/tset3.json")]
    scenario: String,
    /// The server's process id, to read its peak memory.
    #[arg(long)]
    server_pid: Option<u32>,
    /// Bearer token, if the server wants one.
    #[arg(long, env = "TASKSPACE_TOKEN")]
    token: Option<String>,
}

enum Outcome {
    Completed(Duration),
    Rejected,
    Failed(String),
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn vm_hwm_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(
        args.url.contains("127.0.0.1")
            || args.url.contains("localhost")
            || args.url.contains("[::1]"),
        "the load test runs on loopback only"
    );
    let s = Scenario::load(std::path::Path::new(&args.scenario))?;
    let settings = PlanSettings {
        budget_ms: args.budget_ms,
        ..Default::default()
    };
    let request = plan::request(&s, s.reference_models()?, None, &settings);
    let security = ClientSecurity {
        token: args.token.clone(),
        tls_ca: None,
    };
    let client = plan::connect_with(&args.url, &security)
        .await
        .with_context(|| format!("connecting to {}", args.url))?;
    let gate = std::sync::Arc::new(tokio::sync::Semaphore::new(args.concurrency));
    let started = Instant::now();
    let mut tasks = tokio::task::JoinSet::new();
    for i in 0..args.requests {
        let permit = gate.clone().acquire_owned().await?;
        let mut client = client.clone();
        let mut request = request.clone();
        if let Some(o) = request.options.as_mut() {
            o.seed = i as u64;
        }
        tasks.spawn(async move {
            let _permit = permit;
            let t = Instant::now();
            let mut stream = match client.plan(request).await {
                Ok(s) => s.into_inner(),
                Err(s) if s.code() == Code::ResourceExhausted => return Outcome::Rejected,
                Err(s) => return Outcome::Failed(s.to_string()),
            };
            let mut first = None;
            loop {
                match stream.message().await {
                    Ok(Some(u)) => match u.update {
                        Some(v1::plan_update::Update::Improved(_)) => {
                            first.get_or_insert(t.elapsed());
                        }
                        Some(v1::plan_update::Update::Finished(_)) => {
                            return Outcome::Completed(*first.get_or_insert(t.elapsed()));
                        }
                        _ => {}
                    },
                    Ok(None) => {
                        return Outcome::Failed("stream ended without a final message".into());
                    }
                    Err(s) => return Outcome::Failed(s.to_string()),
                }
            }
        });
    }
    let deadline = tokio::time::Instant::now() + Duration::from_secs(args.timeout_s);
    let (mut ttfp, mut rejected, mut failed) = (Vec::new(), 0usize, Vec::new());
    loop {
        match tokio::time::timeout_at(deadline, tasks.join_next()).await {
            Ok(Some(Ok(Outcome::Completed(d)))) => ttfp.push(d),
            Ok(Some(Ok(Outcome::Rejected))) => rejected += 1,
            Ok(Some(Ok(Outcome::Failed(e)))) => failed.push(e),
            Ok(Some(Err(e))) => failed.push(e.to_string()),
            Ok(None) => break,
            Err(_) => {
                failed.push(format!(
                    "{} still running at the {} s bound",
                    tasks.len(),
                    args.timeout_s
                ));
                tasks.abort_all();
                break;
            }
        }
    }
    ttfp.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "{} requests, {} at once, {} ms budget on {}: {} completed, {} rejected (RESOURCE_EXHAUSTED), {} failed in {:.1} s",
        args.requests,
        args.concurrency,
        args.budget_ms,
        s.name,
        ttfp.len(),
        rejected,
        failed.len(),
        started.elapsed().as_secs_f64()
    );
    println!(
        "time to first plan: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        ms(percentile(&ttfp, 0.5)),
        ms(percentile(&ttfp, 0.99)),
        ms(ttfp.last().copied().unwrap_or_default())
    );
    if let Some(pid) = args.server_pid {
        match vm_hwm_kib(pid) {
            Some(k) => println!("server peak memory (VmHWM): {:.1} MiB", k as f64 / 1024.0),
            None => println!("server peak memory: /proc/{pid}/status unreadable"),
        }
    }
    for e in failed.iter().take(5) {
        println!("failed: {e}");
    }
    anyhow::ensure!(failed.is_empty(), "{} requests failed", failed.len());
    Ok(())
}
