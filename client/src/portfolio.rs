//! A portfolio query: one plan request sent to K replicas at once, each with its own seed, their
//! streams merged into one anytime stream of the best plan so far. Randomised planners differ
//! most in *when* they find a good plan, so the best of K seeds comes sooner than any one's.
//! The query ends when every member has ended its budget, or as soon as one reaches the
//! target cost — the rest are cancelled then (their streams dropped: each replica stops its
//! planner). A member whose replica fails is dropped and the rest go on; the query fails only
//! when every member has.

use crate::stream::{Streamed, keep_best};
use crate::transport::{Conn, Spread};
use indicatif::ProgressBar;
use std::time::Instant;
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;
use tokio_stream::{StreamExt, StreamMap};

/// How each member of a portfolio ended.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Member {
    /// The member's seed (the request's seed plus its index).
    pub seed: u64,
    /// Its final cost, if it sent a final message with a plan.
    pub cost: Option<f64>,
    /// Why it stopped (`StopReason` name), or `CANCELLED_BY_PORTFOLIO` when another reached
    /// the target first, `FAILED` (see `error`), or `NO_FINAL_MESSAGE` when its stream ended
    /// without one.
    pub reason: String,
    /// Its tree nodes.
    pub nodes: u64,
    /// The error that ended it, if one did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl std::fmt::Display for Member {
    /// `  member seed 3: BUDGET cost 0.1234, 5120 nodes` (and the error, if one ended it).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "  member seed {}: {}", self.seed, self.reason)?;
        if let Some(c) = self.cost {
            write!(f, " cost {c:.4}")?;
        }
        write!(f, ", {} nodes", self.nodes)?;
        if let Some(e) = &self.error {
            write!(f, " ({e})")?;
        }
        Ok(())
    }
}

/// What a portfolio query brought.
#[derive(Clone, Debug, Default)]
pub struct Portfolio {
    /// The merged stream: the best member's final message (with the cheapest plan any member
    /// sent, its `nodes` the members' total and `elapsed_s` the query's wall time), and every
    /// plan that improved on the best so far, timed from the query's start.
    pub streamed: Streamed,
    /// Each member, in seed order.
    pub members: Vec<Member>,
}

/// One query as the loop sends it: a portfolio of `members` when more than one, else one stream
/// with failover ([`crate::stream::stream_finished`]).
pub async fn stream_best(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    members: u32,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Streamed> {
    if members > 1 {
        Ok(stream_portfolio(client, request, members as usize, bar)
            .await?
            .streamed)
    } else {
        crate::stream::stream_finished(client, request, bar).await
    }
}

/// Sends `request` to `k` members (seeds `seed`, `seed + 1`, …, spread over distinct replicas
/// where there are as many) and merges their streams; see the module's doc.
pub async fn stream_portfolio(
    client: &PlannerClient<Conn>,
    request: v1::PlanRequest,
    k: usize,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Portfolio> {
    anyhow::ensure!(k >= 1, "a portfolio needs at least one member");
    let started = Instant::now();
    let base = request.options.as_ref().map_or(0, |o| o.seed);
    let mut members: Vec<Member> = (0..k)
        .map(|i| Member {
            seed: base.wrapping_add(i as u64),
            cost: None,
            reason: "NO_FINAL_MESSAGE".into(),
            nodes: 0,
            error: None,
        })
        .collect();
    let mut streams = StreamMap::new();
    for (i, m) in members.iter_mut().enumerate() {
        match open(client.clone(), &request, i, m.seed).await {
            Ok(s) => {
                streams.insert(i, s);
            }
            Err(status) => failed(m, &status),
        }
    }
    let mut merged = Merged::default();
    while let Some((i, item)) = streams.next().await {
        match item {
            Ok(update) => {
                if merged.take(update, &mut members[i], started, bar) {
                    break;
                }
            }
            Err(status) => {
                failed(&mut members[i], &status);
                streams.remove(&i);
            }
        }
    }
    // Members still streaming without their final message are cancelled by the drop.
    for i in streams.keys() {
        if members[*i].reason == "NO_FINAL_MESSAGE" {
            members[*i].reason = "CANCELLED_BY_PORTFOLIO".into();
        }
    }
    drop(streams);
    merged.finish(members, started)
}

/// Opens member `i`'s stream, on the `i`-th replica.
async fn open(
    mut client: PlannerClient<Conn>,
    request: &v1::PlanRequest,
    i: usize,
    seed: u64,
) -> Result<tonic::Streaming<v1::PlanUpdate>, tonic::Status> {
    let mut r = request.clone();
    r.options.get_or_insert_with(Default::default).seed = seed;
    let mut call = tonic::Request::new(r);
    call.extensions_mut().insert(Spread(i));
    Ok(client.plan(call).await?.into_inner())
}

fn failed(m: &mut Member, status: &tonic::Status) {
    tracing::warn!(seed = m.seed, %status, "a portfolio member failed; the rest go on");
    m.reason = "FAILED".into();
    m.error = Some(format!("{}: {}", status.code(), status.message()));
}

/// The merged stream so far.
#[derive(Default)]
struct Merged {
    got: Streamed,
    best: Option<f64>,
    finals: Vec<v1::PlanFinished>,
    nodes: u64,
}

impl Merged {
    /// Takes member `i`'s update; `true` when the query is over (a member reached its target).
    fn take(
        &mut self,
        update: v1::PlanUpdate,
        member: &mut Member,
        started: Instant,
        bar: Option<&ProgressBar>,
    ) -> bool {
        match update.update {
            Some(v1::plan_update::Update::Improved(i)) => {
                if let Some(p) = i.plan {
                    self.offer(p, started, bar);
                }
                false
            }
            Some(v1::plan_update::Update::Finished(f)) => {
                member.cost = f.plan.as_ref().map(|p| p.cost);
                member.nodes = f.nodes;
                member.reason = v1::StopReason::try_from(f.reason)
                    .map_or("UNKNOWN".into(), |r| r.as_str_name().to_string());
                self.nodes += f.nodes;
                if let Some(p) = f.plan.clone() {
                    self.offer(p, started, bar);
                }
                let reached = f.reason == v1::StopReason::TargetCost as i32;
                self.finals.push(f);
                reached
            }
            Some(v1::plan_update::Update::Progress(_)) | None => false,
        }
    }

    /// A plan from any member: kept in the anytime stream if it beats the best so far.
    fn offer(&mut self, plan: v1::Plan, started: Instant, bar: Option<&ProgressBar>) {
        if self.best.is_some_and(|b| plan.cost >= b) {
            return;
        }
        let t = started.elapsed().as_secs_f64();
        self.best = Some(plan.cost);
        self.got.improvements.push((t, plan.cost));
        if let Some(b) = bar {
            b.set_message(format!(
                "best {:.4}  pushes {}  {:.0} ms (portfolio)",
                plan.cost,
                plan.steps.len(),
                t * 1e3
            ));
        }
        self.got.improved.push(plan);
    }

    /// The query's result: the best final message carrying the cheapest plan.
    fn finish(mut self, members: Vec<Member>, started: Instant) -> anyhow::Result<Portfolio> {
        let cost = |f: &v1::PlanFinished| f.plan.as_ref().map_or(f64::INFINITY, |p| p.cost);
        let best = self
            .finals
            .iter()
            .min_by(|a, b| cost(a).total_cmp(&cost(b)))
            .cloned();
        let Some(mut f) = best else {
            let why: Vec<String> = members.iter().filter_map(|m| m.error.clone()).collect();
            anyhow::bail!("every member of the portfolio failed: {}", why.join("; "));
        };
        f.nodes = self.nodes;
        f.elapsed_s = started.elapsed().as_secs_f64();
        self.got.finished = keep_best(f, &self.got.improved);
        Ok(Portfolio {
            streamed: self.got,
            members,
        })
    }
}
