//! `taskspace load`: N streaming plans against a planner deployment, C at a time, bounded in
//! count and time, balanced over its replicas. Prints completed / refused / failed, time to
//! first plan (first improvement, or the final message if none), each replica's share of the
//! plans, and with `--server-pid` a local server's peak memory.

use crate::cli::LoadCommand;
use crate::plan::{self, QuerySettings};
use crate::scenario::Scenario;
use crate::stream::stream_finished;
use crate::transport::{self, ClientSecurity, Replicas, SystemResolver};
use anyhow::Context;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;
use tokio::task::JoinSet;
use tonic::Code;

/// How one plan of the load ended.
enum Outcome {
    /// Its time to first plan.
    Completed(Duration),
    /// Refused (`RESOURCE_EXHAUSTED`) with `--no-retry`.
    Refused,
    /// Failed, and why.
    Failed(String),
}

/// Runs the load and prints its figures; exit status 1 if any plan failed.
pub async fn exec(args: LoadCommand, security: &ClientSecurity) -> anyhow::Result<ExitCode> {
    let s = Scenario::load(&args.scenario)?;
    let settings = QuerySettings {
        budget_ms: args.budget_ms,
        ..Default::default()
    };
    let request = plan::request(&s, s.reference_models()?, None, &settings);
    let replicas = transport::replicas_resolving(&args.url, security, Arc::new(SystemResolver))
        .await
        .with_context(|| format!("connecting to {}", args.url))?;
    let client = PlannerClient::new(transport::conn_over(replicas.clone(), security)?)
        .max_decoding_message_size(64 * 1024 * 1024);
    let started = Instant::now();
    let mut tasks = spawn_all(&args, client, request).await?;
    let outcomes = gather(&mut tasks, Duration::from_secs(args.timeout_s)).await;
    let failed = report(&args, &s.name, &outcomes, &replicas, started);
    if let Some(pid) = args.server_pid {
        match vm_hwm_kib(pid) {
            Some(k) => println!("server peak memory (VmHWM): {:.1} MiB", k as f64 / 1024.0),
            None => println!("server peak memory: /proc/{pid}/status unreadable"),
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        eprintln!("error: {failed} of {} plans failed", args.requests);
        ExitCode::from(1)
    })
}

/// Starts every plan, at most `concurrency` at once, seed = its index.
async fn spawn_all(
    args: &LoadCommand,
    client: PlannerClient<transport::Conn>,
    request: v1::PlanRequest,
) -> anyhow::Result<JoinSet<Outcome>> {
    let gate = Arc::new(tokio::sync::Semaphore::new(args.concurrency as usize));
    let mut tasks = JoinSet::new();
    for i in 0..args.requests {
        let permit = gate.clone().acquire_owned().await?;
        let mut client = client.clone();
        let mut request = request.clone();
        if let Some(o) = request.options.as_mut() {
            o.seed = u64::from(i);
        }
        let retry = !args.no_retry;
        tasks.spawn(async move {
            let _permit = permit;
            if retry {
                with_failover(&mut client, request).await
            } else {
                once(&mut client, request).await
            }
        });
    }
    Ok(tasks)
}

/// One plan through the library's failover (retried on another replica, budget kept).
async fn with_failover(client: &mut PlannerClient<transport::Conn>, r: v1::PlanRequest) -> Outcome {
    let t = Instant::now();
    match stream_finished(client, r, None).await {
        Ok(s) => Outcome::Completed(
            s.improvements
                .first()
                .map_or(t.elapsed(), |&(at, _)| Duration::from_secs_f64(at)),
        ),
        Err(e) => Outcome::Failed(format!("{e:#}")),
    }
}

/// One plan, sent once: a refusal or a broken stream counts as it is.
async fn once(client: &mut PlannerClient<transport::Conn>, r: v1::PlanRequest) -> Outcome {
    let t = Instant::now();
    let mut stream = match client.plan(r).await {
        Ok(s) => s.into_inner(),
        Err(s) if s.code() == Code::ResourceExhausted => return Outcome::Refused,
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
            Ok(None) => return Outcome::Failed("stream ended without a final message".into()),
            Err(s) => return Outcome::Failed(s.to_string()),
        }
    }
}

/// Every outcome, or a failure for each plan still running at `bound`.
async fn gather(tasks: &mut JoinSet<Outcome>, bound: Duration) -> Vec<Outcome> {
    let deadline = tokio::time::Instant::now() + bound;
    let mut out = Vec::new();
    loop {
        match tokio::time::timeout_at(deadline, tasks.join_next()).await {
            Ok(Some(Ok(o))) => out.push(o),
            Ok(Some(Err(e))) => out.push(Outcome::Failed(e.to_string())),
            Ok(None) => return out,
            Err(_) => {
                for _ in 0..tasks.len() {
                    out.push(Outcome::Failed(format!(
                        "still running at the {} s bound",
                        bound.as_secs()
                    )));
                }
                tasks.abort_all();
                return out;
            }
        }
    }
}

/// Prints the figures; returns how many failed.
fn report(
    args: &LoadCommand,
    name: &str,
    outcomes: &[Outcome],
    replicas: &Replicas,
    started: Instant,
) -> usize {
    let mut ttfp: Vec<Duration> = outcomes
        .iter()
        .filter_map(|o| match o {
            Outcome::Completed(d) => Some(*d),
            _ => None,
        })
        .collect();
    ttfp.sort();
    let refused = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::Refused))
        .count();
    let failed: Vec<&str> = outcomes
        .iter()
        .filter_map(|o| match o {
            Outcome::Failed(e) => Some(e.as_str()),
            _ => None,
        })
        .collect();
    println!(
        "{} requests, {} at once, {} ms budget on {name}: {} completed, {refused} refused (RESOURCE_EXHAUSTED), {} failed in {:.1} s",
        args.requests,
        args.concurrency,
        args.budget_ms,
        ttfp.len(),
        failed.len(),
        started.elapsed().as_secs_f64()
    );
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "time to first plan: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        ms(percentile(&ttfp, 0.5)),
        ms(percentile(&ttfp, 0.99)),
        ms(ttfp.last().copied().unwrap_or_default())
    );
    let served = replicas.served();
    let total: u64 = served.iter().map(|s| s.calls).sum();
    for s in &served {
        println!(
            "replica {}: {} calls ({:.0} %)",
            s.key,
            s.calls,
            100.0 * s.calls as f64 / total.max(1) as f64
        );
    }
    for e in failed.iter().take(5) {
        println!("failed: {e}");
    }
    failed.len()
}

/// The `p`-quantile of `sorted` (nearest rank), zero when empty.
fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

/// A local process's peak resident memory, KiB.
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
