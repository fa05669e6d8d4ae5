//! One plan query's stream, read to its end: every improved plan kept in order, with failover
//! when the stream breaks or its replica shuts down (see [`stream_finished`]).

use crate::transport::{Backoff, Conn, retryable};
use indicatif::ProgressBar;
use std::time::Instant;
use taskspace_proto::v1;
use taskspace_proto::v1::planner_client::PlannerClient;

/// What one planner stream brought: its final message, the anytime curve, and every improved
/// plan in the order it arrived (the closed loop chooses among them, not only the last).
#[derive(Clone, Debug, Default)]
pub struct Streamed {
    /// The planner's final message.
    pub finished: v1::PlanFinished,
    /// When each improved plan arrived (s) and its cost.
    pub improvements: Vec<(f64, f64)>,
    /// The improved plans themselves, oldest first (with, after a failover, the plan the
    /// replica that went away ended on).
    pub improved: Vec<v1::Plan>,
}

/// Streams one plan query to its end, returning all the stream brought.
///
/// Failover: when the stream breaks or its replica shuts down (`SERVER_SHUTDOWN`) the request
/// goes again (to another replica, where there are several) with what is left of its budget
/// (at least a quarter of it); plans that arrived before are kept, and the final message
/// carries the best of them if the retry found nothing better.
pub async fn stream_finished(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Streamed> {
    let started = Instant::now();
    let mut backoff = Backoff::default();
    let mut got = Streamed::default();
    let mut shut_down: Option<v1::PlanFinished> = None;
    loop {
        let attempt = with_budget_left(&request, started);
        let offset = started.elapsed().as_secs_f64();
        match stream_plan_once(client, attempt, bar, offset, &mut got).await {
            Err(status) if retryable(&status) && backoff.wait().await => {
                tracing::warn!(%status, "planner call failed; retrying");
                if let Some(b) = bar {
                    b.set_message(format!("retrying after {}", status.code()));
                }
            }
            // No replica took the retry: the one that shut down gave the last word.
            Err(status) => match shut_down {
                Some(f) => {
                    got.finished = keep_best(f, &got.improved);
                    return Ok(got);
                }
                None => return Err(status.into()),
            },
            Ok(None) => anyhow::bail!("the planner's stream ended without a final message"),
            Ok(Some(f)) if went_away(&f) && backoff.wait().await => {
                tracing::warn!("the planner shut down mid-plan; going on on another");
                got.improved.extend(f.plan.clone());
                shut_down = Some(f);
            }
            Ok(Some(f)) => {
                got.finished = keep_best(f, &got.improved);
                return Ok(got);
            }
        }
    }
}

/// Whether the replica stopped planning because it is shutting down (it ends the stream with
/// its best plan and `SERVER_SHUTDOWN`).
fn went_away(f: &v1::PlanFinished) -> bool {
    f.reason == v1::StopReason::ServerShutdown as i32
}

/// `request` with its budget lowered to what is left of it since `started` (at least a
/// quarter); unchanged when it has none (the server's default).
fn with_budget_left(request: &v1::PlanRequest, started: Instant) -> v1::PlanRequest {
    let mut r = request.clone();
    if let Some(o) = r.options.as_mut().filter(|o| o.budget_ms > 0) {
        let spent = started.elapsed().as_millis() as u64;
        o.budget_ms = o
            .budget_ms
            .saturating_sub(spent)
            .max(o.budget_ms / 4)
            .max(1);
    }
    r
}

/// The final message, carrying the cheapest of its own plan and `earlier` ones (from attempts
/// cut short): a retry that found nothing better does not lose what was found before.
pub(crate) fn keep_best(mut f: v1::PlanFinished, earlier: &[v1::Plan]) -> v1::PlanFinished {
    let own = f.plan.as_ref().map_or(f64::INFINITY, |p| p.cost);
    let best = earlier
        .iter()
        .filter(|p| p.cost < own && p.cost < f.initial_cost)
        .min_by(|a, b| a.cost.total_cmp(&b.cost));
    if let Some(p) = best {
        f.plan = Some(p.clone());
        let planned = [
            v1::PlannerStatus::ExactSolution as i32,
            v1::PlannerStatus::ApproximateSolution as i32,
        ];
        if !planned.contains(&f.status) {
            f.status = v1::PlannerStatus::ApproximateSolution as i32;
        }
    }
    f
}

/// One stream, its improvements (times shifted by `offset`, s) added to `got`.
async fn stream_plan_once(
    client: &mut PlannerClient<Conn>,
    request: v1::PlanRequest,
    bar: Option<&ProgressBar>,
    offset: f64,
    got: &mut Streamed,
) -> Result<Option<v1::PlanFinished>, tonic::Status> {
    let mut stream = client.plan(request).await?.into_inner();
    while let Some(update) = stream.message().await? {
        match update.update {
            Some(v1::plan_update::Update::Improved(i)) => {
                let cost = i.plan.as_ref().map_or(f64::NAN, |p| p.cost);
                got.improvements.push((offset + i.elapsed_s, cost));
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {cost:.4}  pushes {}  nodes {}  {:.0} ms",
                        i.plan.as_ref().map_or(0, |p| p.steps.len()),
                        i.nodes,
                        (offset + i.elapsed_s) * 1e3
                    ));
                }
                got.improved.extend(i.plan);
            }
            Some(v1::plan_update::Update::Progress(p)) => {
                if let Some(b) = bar {
                    b.set_message(format!(
                        "best {:.4}  nodes {}  {:.0} ms",
                        p.best_cost,
                        p.nodes,
                        (offset + p.elapsed_s) * 1e3
                    ));
                }
            }
            Some(v1::plan_update::Update::Finished(f)) => return Ok(Some(f)),
            None => {}
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn plan_costing(cost: f64) -> v1::Plan {
        v1::Plan {
            cost,
            ..Default::default()
        }
    }

    #[test]
    fn a_retry_that_found_nothing_better_keeps_the_earlier_plan() {
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::Timeout as i32,
            initial_cost: 5.0,
            ..Default::default()
        };
        let kept = keep_best(f, &[plan_costing(3.0), plan_costing(2.0)]);
        assert_eq!(kept.plan.unwrap().cost, 2.0);
        assert_eq!(kept.status, v1::PlannerStatus::ApproximateSolution as i32);
        // Its own plan, when better, stays, and so does its status.
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::ExactSolution as i32,
            initial_cost: 5.0,
            plan: Some(plan_costing(1.0)),
            ..Default::default()
        };
        let kept = keep_best(f, &[plan_costing(2.0)]);
        assert_eq!(kept.plan.unwrap().cost, 1.0);
        assert_eq!(kept.status, v1::PlannerStatus::ExactSolution as i32);
        // A plan no better than the start is no plan.
        let f = v1::PlanFinished {
            status: v1::PlannerStatus::NoImprovement as i32,
            initial_cost: 5.0,
            ..Default::default()
        };
        assert!(keep_best(f, &[plan_costing(5.0)]).plan.is_none());
    }

    #[test]
    fn a_retry_gets_what_is_left_of_the_budget_and_at_least_a_quarter() {
        let r = |budget_ms| v1::PlanRequest {
            options: Some(v1::PlannerOptions {
                budget_ms,
                ..Default::default()
            }),
            ..Default::default()
        };
        let budget = |r: v1::PlanRequest| r.options.unwrap().budget_ms;
        let now = Instant::now();
        assert!(budget(with_budget_left(&r(10_000), now)) > 9_000);
        let long_ago = now - Duration::from_secs(60);
        assert_eq!(budget(with_budget_left(&r(1000), long_ago)), 250);
        assert_eq!(
            budget(with_budget_left(&r(0), long_ago)),
            0,
            "the server's default"
        );
    }
}
