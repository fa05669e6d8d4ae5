//! The bridge from the planner's threads to the response stream: anytime results become
//! `PlanUpdate` messages.

use crate::metrics::FirstPlan;
use rand::SeedableRng;
use std::sync::Mutex;
use taskspace_core::reliability::{self, Reliability};
use taskspace_core::{Observer, Plan, Problem, Stats, StopFlag, Termination};
use taskspace_proto::PlanJob;
use taskspace_proto::plan::plan_to;
use taskspace_proto::v1;
use tokio::sync::mpsc;

/// Sends improvements and progress without ever waiting on the reader: the planner's thread
/// (and the job's slot) must not be held by a client that reads slowly or not at all. When the
/// stream's buffer is full, the newest improvement waits in `pending` (an older one is
/// superseded: the final message carries the best plan anyway) and progress is dropped; progress
/// also leaves [`IMPROVEMENT_ROOM`] free for improvements. If the client has gone, it sets the
/// stop flag.
pub struct StreamObserver<'a> {
    /// Where updates go.
    pub tx: mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
    /// The job: its problem gives ids, the per-term breakdown and the reliability estimate.
    pub job: &'a PlanJob,
    /// Set when the receiver is gone.
    pub stop: StopFlag,
    /// The job's termination: a reliability estimate stops drawing samples when planning must.
    pub termination: &'a Termination,
    /// The newest improvement the buffer had no room for.
    pub pending: Mutex<Option<v1::PlanUpdate>>,
    /// Told when a plan is first handed to the stream (`taskspace_first_plan_seconds`).
    pub first_plan: Option<&'a FirstPlan>,
}

/// Buffer slots progress messages leave free for improvements.
pub const IMPROVEMENT_ROOM: usize = 16;

impl<'a> StreamObserver<'a> {
    /// An observer streaming `job`'s updates into `tx`.
    pub fn new(
        tx: mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
        job: &'a PlanJob,
        stop: StopFlag,
        termination: &'a Termination,
    ) -> StreamObserver<'a> {
        StreamObserver {
            tx,
            job,
            stop,
            termination,
            pending: Mutex::new(None),
            first_plan: None,
        }
    }

    /// Sends `update` (an improvement) if there is room; keeps it as the pending one if not.
    /// False once the client is gone.
    fn offer(&self, update: v1::PlanUpdate) -> bool {
        match self.tx.try_send(Ok(update)) {
            Ok(()) => {
                if let Some(f) = self.first_plan {
                    f.sent();
                }
                true
            }
            Err(mpsc::error::TrySendError::Full(Ok(update))) => {
                *self.pending.lock().unwrap_or_else(|p| p.into_inner()) = Some(update);
                true
            }
            Err(_) => false,
        }
    }

    /// Sends the pending improvement if there is room now.
    fn flush(&self) -> bool {
        let waiting = self
            .pending
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        waiting.is_none_or(|u| self.offer(u))
    }
}

/// The Monte Carlo reliability of `plan` as the job asks for it (`None` for no samples or an
/// empty plan), drawn from a generator seeded by the job's seed and the plan's length, so the
/// same plan gets the same estimate — on fewer samples when `stop()` turns true first (the
/// estimate says how many).
pub fn reliability_of(job: &PlanJob, plan: &Plan, stop: &dyn Fn() -> bool) -> Option<Reliability> {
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
        stop,
    ))
}

impl Observer for StreamObserver<'_> {
    fn improved(&self, plan: &Plan, stats: &Stats) {
        let update = v1::plan_update::Update::Improved(v1::PlanImproved {
            plan: Some(plan_to(
                &self.job.problem.scene,
                &self.job.problem.objective,
                plan,
                reliability_of(self.job, plan, &|| self.termination.out_of_time()).as_ref(),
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
        self.pending
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        if !self.offer(update) {
            self.stop.stop();
        }
    }

    fn progress(&self, stats: &Stats) {
        if !self.flush() {
            self.stop.stop();
            return;
        }
        if self.tx.capacity() <= IMPROVEMENT_ROOM {
            return;
        }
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
