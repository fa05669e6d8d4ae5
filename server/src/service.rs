//! The `Planner` service: handlers validate, convert, schedule the core planner off the async
//! runtime, and stream its anytime results.

use crate::deadline::request_timeout;
use crate::limits::Limits;
use crate::observer::{StopOnDrop, StreamObserver, reliability_of};
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use taskspace_core::{
    Constraints, Outcome, Stall, StopFlag, Termination, constraints::DEFAULT_PUSHER_RADIUS,
};
use taskspace_proto::plan::{plan_to, reason_to, status_to, term_costs, violation_to};
use taskspace_proto::v1::planner_server::Planner;
use taskspace_proto::{ApiError, EvaluateJob, FieldError, PlanJob, v1};
use tokio::sync::{Semaphore, mpsc};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tracing::{Instrument, info, info_span, warn};

/// An improvement counts against a stall when it lowers the best cost by this share of the
/// gain made so far (`options.stall_ms`).
pub const STALL_FRACTION: f64 = 0.005;

/// The planner service. Stateless between requests.
#[derive(Clone)]
pub struct PlannerService {
    limits: Arc<Limits>,
    jobs: Arc<Semaphore>,
    next_id: Arc<AtomicU64>,
    active: Arc<AtomicUsize>,
}

/// Counts a planning thread as busy while alive.
struct Busy(Arc<AtomicUsize>);

impl Busy {
    fn new(gauge: &Arc<AtomicUsize>) -> Self {
        gauge.fetch_add(1, Ordering::SeqCst);
        Busy(gauge.clone())
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl PlannerService {
    /// A service enforcing `limits`.
    pub fn new(limits: Limits) -> Self {
        let jobs = Arc::new(Semaphore::new(limits.max_jobs.max(1)));
        PlannerService {
            limits: Arc::new(limits),
            jobs,
            next_id: Arc::new(AtomicU64::new(1)),
            active: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// The limits this service enforces.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Planning jobs whose core planner is running right now (a gauge: it drops as soon as
    /// `plan_parallel` returns, e.g. after a stop flag set by a dropped stream).
    pub fn active_jobs(&self) -> usize {
        self.active.load(Ordering::SeqCst)
    }

    /// Plan requests this service has received (a counter; each also names its tracing span).
    pub fn plan_requests(&self) -> u64 {
        self.next_id.load(Ordering::Relaxed) - 1
    }

    fn check_size(&self, scene: Option<&v1::Scene>) -> Result<(), ApiError> {
        let n = scene.map_or(0, |s| s.objects.len());
        if n > self.limits.max_objects {
            return Err(FieldError::new(
                "scene.objects",
                format!(
                    "{n} objects exceed this server's limit of {}",
                    self.limits.max_objects
                ),
            )
            .into());
        }
        Ok(())
    }

    /// The termination condition of a job: its budget (capped by the server and the client's
    /// deadline), node cap, target cost and stop flag.
    fn termination(
        &self,
        job: &PlanJob,
        deadline: Option<Duration>,
        stop: &StopFlag,
    ) -> Result<Termination, ApiError> {
        let mut budget = job
            .budget
            .unwrap_or(self.limits.default_budget)
            .min(self.limits.max_budget);
        if let Some(d) = deadline {
            // Leave a little of the client's deadline for the final message to arrive.
            budget = budget.min(d.mul_f64(0.9).saturating_sub(Duration::from_millis(5)));
        }
        let nodes = job.max_nodes.unwrap_or(self.limits.max_nodes);
        if nodes > self.limits.max_nodes {
            return Err(FieldError::new(
                "options.max_nodes",
                format!(
                    "{nodes} exceeds this server's limit of {}",
                    self.limits.max_nodes
                ),
            )
            .into());
        }
        let mut t = Termination::Deadline(Instant::now() + budget)
            .or(Termination::MaxNodes(nodes))
            .or(Termination::Flag(stop.clone()));
        if let Some(c) = job.target_cost {
            t = t.or(Termination::TargetCost(c));
        }
        if let Some(window) = job.stall {
            t = t.or(Termination::Stall(Stall::new(window, STALL_FRACTION)));
        }
        Ok(t)
    }
}

type PlanStream = Pin<Box<dyn Stream<Item = Result<v1::PlanUpdate, tonic::Status>> + Send>>;

/// The response stream: the updates, holding the guard that stops the planner when dropped.
struct Guarded {
    inner: ReceiverStream<Result<v1::PlanUpdate, tonic::Status>>,
    _guard: StopOnDrop,
}

impl Stream for Guarded {
    type Item = Result<v1::PlanUpdate, tonic::Status>;

    fn poll_next(
        mut self: Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Self::Item>> {
        Pin::new(&mut self.inner).poll_next(cx)
    }
}

#[tonic::async_trait]
impl Planner for PlannerService {
    type PlanStream = PlanStream;

    async fn plan(
        &self,
        request: tonic::Request<v1::PlanRequest>,
    ) -> Result<tonic::Response<PlanStream>, tonic::Status> {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let deadline = request_timeout(&request);
        let msg = request.into_inner();
        let objects = msg.scene.as_ref().map_or(0, |s| s.objects.len());
        let span = info_span!(
            "plan",
            request = id,
            objects,
            outcome = tracing::field::Empty,
            ms = tracing::field::Empty
        );
        let _entered = span.enter();
        self.check_size(msg.scene.as_ref())?;
        let mut job = PlanJob::try_from(&msg).map_err(|e| {
            warn!(error = %e, "invalid request");
            ApiError::from(e)
        })?;
        if job.options.workers > self.limits.max_workers {
            return Err(ApiError::from(FieldError::new(
                "options.workers",
                format!(
                    "{} exceeds this server's limit of {}",
                    job.options.workers, self.limits.max_workers
                ),
            ))
            .into());
        }
        let stop = StopFlag::new();
        let termination = self.termination(&job, deadline, &stop)?;
        let permit = self.jobs.clone().try_acquire_owned().map_err(|_| {
            ApiError::Exhausted(format!(
                "all {} planning slots are busy; retry later",
                self.limits.max_jobs
            ))
        })?;
        job.options.improve_interval = job.options.improve_interval.max(Duration::from_millis(5));
        let (tx, rx) = mpsc::channel(64);
        let worker_span = span.clone();
        let flag = stop.clone();
        let busy = Busy::new(&self.active);
        drop(_entered);
        tokio::task::spawn_blocking(move || {
            let _entered = worker_span.enter();
            let started = Instant::now();
            let observer = StreamObserver {
                tx: tx.clone(),
                job: &job,
                stop: flag,
            };
            let outcome = taskspace_core::plan_parallel(
                &job.problem,
                &job.options,
                &termination,
                job.seed,
                &observer,
            );
            drop(busy);
            worker_span.record("outcome", format!("{:?}", outcome.status));
            worker_span.record("ms", started.elapsed().as_millis() as u64);
            info!(nodes = outcome.nodes, cost = outcome.plan.cost, pushes = outcome.plan.len(), reason = ?outcome.reason, "finished");
            let _ = tx.blocking_send(Ok(finished(&job, &outcome)));
            drop(permit);
        });
        let stream = Guarded {
            inner: ReceiverStream::new(rx),
            _guard: StopOnDrop(stop),
        };
        Ok(tonic::Response::new(Box::pin(stream)))
    }

    async fn evaluate(
        &self,
        request: tonic::Request<v1::EvaluateRequest>,
    ) -> Result<tonic::Response<v1::EvaluateResponse>, tonic::Status> {
        let msg = request.into_inner();
        let span = info_span!(
            "evaluate",
            objects = msg.scene.as_ref().map_or(0, |s| s.objects.len())
        );
        async move {
            self.check_size(msg.scene.as_ref())?;
            let job = EvaluateJob::try_from(&msg).map_err(ApiError::from)?;
            let poses = &job.state.poses;
            let constraints = Constraints::new(&job.scene, DEFAULT_PUSHER_RADIUS);
            let violations: Vec<_> = constraints
                .violations(poses)
                .iter()
                .map(|v| violation_to(&job.scene, v))
                .collect();
            Ok(tonic::Response::new(v1::EvaluateResponse {
                cost: job.objective.cost(poses),
                terms: term_costs(&job.objective, poses),
                valid: violations.is_empty(),
                violations,
            }))
        }
        .instrument(span)
        .await
    }
}

fn finished(job: &PlanJob, outcome: &Outcome) -> v1::PlanUpdate {
    let scene = &job.problem.scene;
    v1::PlanUpdate {
        update: Some(v1::plan_update::Update::Finished(v1::PlanFinished {
            status: status_to(outcome.status) as i32,
            reason: reason_to(outcome.reason) as i32,
            plan: Some(plan_to(
                scene,
                &job.problem.objective,
                &outcome.plan,
                reliability_of(job, &outcome.plan).as_ref(),
            )),
            nodes: outcome.nodes as u64,
            elapsed_s: outcome.elapsed.as_secs_f64(),
            initial_cost: outcome.initial_cost,
            violations: outcome
                .violations
                .iter()
                .map(|v| violation_to(scene, v))
                .collect(),
        })),
    }
}
