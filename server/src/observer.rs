//! The bridge from the planner's threads to the response stream: anytime results become
//! `PlanUpdate` messages.

use rand::SeedableRng;
use taskspace_core::reliability::{self, Reliability};
use taskspace_core::{Observer, Plan, Problem, Stats, StopFlag};
use taskspace_proto::PlanJob;
use taskspace_proto::plan::plan_to;
use taskspace_proto::v1;
use tokio::sync::mpsc;

/// Sends improvements (waiting for room: they are throttled by the planner) and progress
/// (dropped when the client is behind). If the client has gone, it sets the stop flag.
pub struct StreamObserver<'a> {
    /// Where updates go.
    pub tx: mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
    /// The job: its problem gives ids, the per-term breakdown and the reliability estimate.
    pub job: &'a PlanJob,
    /// Set when the receiver is gone.
    pub stop: StopFlag,
}

/// The Monte Carlo reliability of `plan` as the job asks for it (`None` for no samples or an
/// empty plan), drawn from a generator seeded by the job's seed and the plan's length, so the
/// same plan gets the same estimate.
pub fn reliability_of(job: &PlanJob, plan: &Plan) -> Option<Reliability> {
    if job.reliability_samples == 0 || plan.is_empty() {
        return None;
    }
    let problem: &Problem = &job.problem;
    let initial = problem.objective.cost(&problem.start.poses);
    let tolerance = job
        .reliability_tolerance
        .unwrap_or_else(|| reliability::default_tolerance(initial, plan));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(job.seed ^ plan.len() as u64);
    Some(reliability::estimate(
        problem,
        plan,
        job.reliability_samples,
        tolerance,
        &mut rng,
    ))
}

impl Observer for StreamObserver<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let update = v1::plan_update::Update::Improved(v1::PlanImproved {
            plan: Some(plan_to(
                &self.job.problem.scene,
                &self.job.problem.objective,
                plan,
                reliability_of(self.job, plan).as_ref(),
            )),
            nodes: stats.nodes as u64,
            elapsed_s: stats.elapsed.as_secs_f64(),
        });
        // An improvement too large to stream is skipped (the final message says what).
        let Ok(update) = crate::message_size::fit(v1::PlanUpdate {
            update: Some(update),
        }) else {
            return;
        };
        if self.tx.blocking_send(Ok(update)).is_err() {
            self.stop.stop();
        }
    }

    fn progress(&self, stats: &Stats) {
        let update = v1::plan_update::Update::Progress(v1::PlanProgress {
            nodes: stats.nodes as u64,
            best_cost: stats.best_cost,
            elapsed_s: stats.elapsed.as_secs_f64(),
        });
        if let Err(mpsc::error::TrySendError::Closed(_)) = self.tx.try_send(Ok(v1::PlanUpdate {
            update: Some(update),
        })) {
            self.stop.stop();
        }
    }
}

/// Sets the stop flag when dropped: held by the response stream, so a client that goes away
/// stops its planner within one iteration.
pub struct StopOnDrop(pub StopFlag);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.stop();
    }
}
