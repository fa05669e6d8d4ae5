//! The `Planner` service: handlers validate, convert, schedule the core planner off the async
//! runtime, and stream its anytime results.

use crate::deadline::request_timeout;
use crate::limits::Limits;
use crate::message_size::fit;
use crate::metrics::{FirstPlan, OpenStream, PlannerMetrics};
use crate::observer::{StopOnDrop, StreamObserver, reliability_of};
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use taskspace_core::{
    Constraints, Outcome, StopFlag, Termination, constraints::DEFAULT_PUSHER_RADIUS,
};
use taskspace_proto::plan::{plan_to, reason_to, status_to, term_costs, violations_to};
use taskspace_proto::v1::planner_server::Planner;
use taskspace_proto::{ApiError, EvaluateJob, FieldError, PlanJob, v1};
use taskspace_serving::Activity;
use taskspace_serving::transport::Arrival;
use tokio::sync::{Semaphore, mpsc};
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tracing::{Instrument, error, info, info_span, warn};

/// The planner service. Stateless between requests but for its figures (clones share them).
#[derive(Clone)]
pub struct PlannerService {
    limits: Arc<Limits>,
    jobs: Arc<Semaphore>,
    next_id: Arc<AtomicU64>,
    active: Arc<AtomicUsize>,
    activity: Activity,
    shutdown: StopFlag,
    metrics: PlannerMetrics,
}

/// Counts a planning thread as busy while alive, raising the service's [`Activity`] as it
/// starts and ends.
struct Busy {
    gauge: Arc<AtomicUsize>,
    activity: Activity,
}

impl Busy {
    fn new(gauge: &Arc<AtomicUsize>, activity: &Activity) -> Self {
        gauge.fetch_add(1, Ordering::SeqCst);
        activity.moved();
        Busy {
            gauge: gauge.clone(),
            activity: activity.clone(),
        }
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.gauge.fetch_sub(1, Ordering::SeqCst);
        self.activity.moved();
    }
}

impl PlannerService {
    /// A service enforcing `limits`.
    pub fn new(limits: Limits) -> Self {
        let jobs = Arc::new(Semaphore::new(limits.max_jobs.max(1)));
        let metrics = PlannerMetrics::new();
        PlannerService {
            limits: Arc::new(limits),
            jobs,
            next_id: Arc::new(AtomicU64::new(1)),
            active: Arc::new(AtomicUsize::new(0)),
            activity: metrics.activity().clone(),
            shutdown: StopFlag::new(),
            metrics,
        }
    }

    /// The figures this service keeps (registered by `serve_with_metrics`).
    pub fn metrics(&self) -> &PlannerMetrics {
        &self.metrics
    }

    /// Stops every running job at once and refuses new ones (`UNAVAILABLE`): each stream ends
    /// with its best plan so far and reason `SERVER_SHUTDOWN`. Called when the server is told
    /// to shut down, so draining takes one planner iteration, not the jobs' budgets.
    pub fn shut_down(&self) {
        self.shutdown.stop();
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

    /// Planning slots free now, of [`Limits::max_jobs`]: a slot is held from admission until
    /// the job's final message is in its stream.
    pub fn free_slots(&self) -> usize {
        self.jobs.available_permits()
    }

    /// Plan requests this service has received (a counter; each also names its tracing span).
    pub fn plan_requests(&self) -> u64 {
        self.next_id.load(Ordering::Relaxed) - 1
    }

    /// Returns once `ready` holds of this service, looked at again each time a request
    /// arrives, a planning job starts or ends, or a stream opens or closes
    /// ([`active_jobs`](Self::active_jobs), [`free_slots`](Self::free_slots),
    /// [`plan_requests`](Self::plan_requests), [`PlannerMetrics::active_streams`]): for a caller that must know the service got
    /// there — a drain, a test — without polling. Bound it with a timeout where the state may
    /// never come.
    pub async fn wait_until(&self, ready: impl Fn(&Self) -> bool) {
        self.activity.until(|| ready(self)).await;
    }

    /// Takes the next request id, raising the activity a waiter on
    /// [`plan_requests`](Self::plan_requests) looks at.
    fn next_request(&self) -> u64 {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        self.activity.moved();
        id
    }
}

/// Messages a stream holds for a slow reader. Past it, progress is dropped and only the newest
/// improvement waits (see [`StreamObserver`]); the last message always has its room.
const STREAM_BUFFER: usize = 64;

type PlanStream = Pin<Box<dyn Stream<Item = Result<v1::PlanUpdate, tonic::Status>> + Send>>;

/// The response stream: the updates, holding the guard that stops the planner when dropped
/// and its count in `taskspace_active_streams`.
struct Guarded {
    inner: ReceiverStream<Result<v1::PlanUpdate, tonic::Status>>,
    _guard: StopOnDrop,
    _open: OpenStream,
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
        let id = self.next_request();
        let received = Instant::now();
        // The figures count from the call's arrival, as its client does.
        let arrived = request
            .extensions()
            .get::<Arrival>()
            .map_or(received, |a| a.0);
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
        if self.shutdown.is_stopped() {
            return Err(tonic::Status::unavailable(
                "the planner is shutting down; retry on another",
            ));
        }
        let mut job = self
            .limits
            .admit(&msg)
            .inspect_err(|e| warn!(error = %e, "invalid request"))?;
        let stop = StopFlag::new();
        let termination = self
            .limits
            .termination(&job, deadline, &stop)
            .or(Termination::Flag(self.shutdown.clone()));
        let permit = self.jobs.clone().try_acquire_owned().map_err(|_| {
            self.metrics.refused_for_slots();
            ApiError::Exhausted(format!(
                "all {} planning slots are busy; retry later",
                self.limits.max_jobs
            ))
        })?;
        job.options.improve_interval = job.options.improve_interval.max(Duration::from_millis(5));
        let (tx, rx) = mpsc::channel(STREAM_BUFFER);
        // The last message's room, taken now: planning never waits on a reader to finish, and
        // the job's slot is free the moment it stops, read or not.
        let last_slot = tx
            .clone()
            .try_reserve_owned()
            .map_err(|_| ApiError::Internal("a new stream has no room".into()))?;
        let running = Running {
            id,
            job,
            termination,
            tx,
            last_slot,
            stop: stop.clone(),
            shutdown: self.shutdown.clone(),
            deadline,
            received,
            span: span.clone(),
            busy: Busy::new(&self.active, &self.activity),
            permit,
            first: self.metrics.first_plan(arrived),
            arrived,
            metrics: self.metrics.clone(),
        };
        drop(_entered);
        tokio::task::spawn_blocking(move || running.run());
        let stream = Guarded {
            inner: ReceiverStream::new(rx),
            _guard: StopOnDrop(stop),
            _open: self.metrics.stream_opened(),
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
            self.limits.admit_size(msg.scene.as_ref())?;
            let job = EvaluateJob::try_from(&msg).map_err(ApiError::from)?;
            let id = self.next_request();
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| evaluate(&job)))
                .map_err(|panic| internal_panic(id, "evaluating", panic.as_ref()))?
                .map(tonic::Response::new)
        }
        .instrument(span)
        .await
    }
}

/// Judges a state: cost, terms, constraints. Never answers a non-finite number.
fn evaluate(job: &EvaluateJob) -> Result<v1::EvaluateResponse, tonic::Status> {
    let poses = &job.state.poses;
    let constraints = Constraints::new(&job.scene, DEFAULT_PUSHER_RADIUS);
    let violations = constraints.violations(poses);
    let cost = job.objective.cost(poses);
    let terms = term_costs(&job.objective, poses);
    if !cost.is_finite() || terms.iter().any(|t| !t.cost.is_finite()) {
        return Err(ApiError::from(FieldError::new(
            "objective",
            format!("the cost at these poses is not a finite number ({cost})"),
        ))
        .into());
    }
    Ok(v1::EvaluateResponse {
        cost,
        terms,
        valid: violations.is_empty(),
        violations: violations_to(&job.scene, &violations),
    })
}

/// One admitted job on its blocking thread: what it plans, where its stream goes, and what it
/// holds — the busy gauge until planning stops, the planning slot until the final message is
/// in the stream (which never waits: its room was reserved when the stream opened) — and the
/// figures it adds to.
struct Running {
    id: u64,
    job: PlanJob,
    termination: Termination,
    tx: mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
    last_slot: mpsc::OwnedPermit<Result<v1::PlanUpdate, tonic::Status>>,
    stop: StopFlag,
    shutdown: StopFlag,
    deadline: Option<Duration>,
    received: Instant,
    span: tracing::Span,
    busy: Busy,
    permit: tokio::sync::OwnedSemaphorePermit,
    first: FirstPlan,
    arrived: Instant,
    metrics: PlannerMetrics,
}

impl Running {
    /// Plans, streaming improvements, then sends the final message and frees the slot.
    fn run(self) {
        let _entered = self.span.enter();
        let started = Instant::now();
        let last = run_job(
            self.id,
            &self.job,
            &self.termination,
            &self.tx,
            self.stop.clone(),
            taskspace_core::plan_parallel,
            Some(&self.first),
        );
        drop(self.busy);
        self.span.record("ms", started.elapsed().as_millis() as u64);
        if let Ok(outcome) = &last {
            self.metrics.planned(outcome);
            self.span.record("outcome", format!("{:?}", outcome.status));
            info!(nodes = outcome.nodes, cost = outcome.plan.cost, pushes = outcome.plan.len(), reason = ?outcome.reason, "finished");
        }
        let until = final_estimate_until(self.deadline, self.received);
        let (stop, shutdown) = (&self.stop, &self.shutdown);
        let halt = || stop.is_stopped() || shutdown.is_stopped() || Instant::now() >= until;
        let down = shutdown.is_stopped();
        let last = last.and_then(|outcome| fit(finished(&self.job, &outcome, down, &halt)));
        if last.is_ok() {
            self.first.sent();
        }
        // Counted before it is handed over, so a client that has seen the end sees it counted.
        self.metrics.finished(self.arrived);
        self.last_slot.send(last);
        drop(self.permit);
        self.metrics.activity().moved();
    }
}

/// How long the final plan's reliability estimate may draw samples once planning has stopped.
const FINAL_ESTIMATE: Duration = Duration::from_millis(50);

/// When the final plan's reliability estimate stops drawing samples: [`FINAL_ESTIMATE`] from
/// now, and never past 95 % of the client's `deadline` (from `received`), which keeps its last
/// tenth for the final message (see [`Limits::termination`]).
fn final_estimate_until(deadline: Option<Duration>, received: Instant) -> Instant {
    let soon = Instant::now() + FINAL_ESTIMATE;
    deadline.map_or(soon, |d| soon.min(received + d.mul_f64(0.95)))
}

/// The core's planner, as `plan_parallel` is called.
type PlanFn = fn(
    &taskspace_core::Problem,
    &taskspace_core::Options,
    &Termination,
    u64,
    &dyn taskspace_core::Observer,
) -> Outcome;

/// Runs one planning job on the current (blocking) thread, streaming improvements into `tx`
/// (the first one handed over told to `first`). A panic anywhere in the planner becomes
/// `INTERNAL` with its message, logged with the request id: a stream must never end OK without
/// its `PlanFinished`.
fn run_job(
    id: u64,
    job: &PlanJob,
    termination: &Termination,
    tx: &mpsc::Sender<Result<v1::PlanUpdate, tonic::Status>>,
    stop: StopFlag,
    plan: PlanFn,
    first: Option<&FirstPlan>,
) -> Result<Outcome, tonic::Status> {
    let mut observer = StreamObserver::new(tx.clone(), job, stop, termination);
    observer.first_plan = first;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        plan(&job.problem, &job.options, termination, job.seed, &observer)
    }))
    .map_err(|panic| internal_panic(id, "planning", panic.as_ref()))
}

/// The `INTERNAL` status of a panic, logged with the request id.
fn internal_panic(id: u64, what: &str, panic: &(dyn std::any::Any + Send)) -> tonic::Status {
    let message = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into());
    error!(request = id, panic = %message, "{what} panicked");
    ApiError::Internal(format!(
        "{what} failed on the server (request {id}): {}",
        taskspace_proto::error::clip(&message)
    ))
    .into()
}

/// The stream's last message. A job stopped by its flag while the server is `shutting_down`
/// says `SERVER_SHUTDOWN`, not that its client cancelled.
fn finished(
    job: &PlanJob,
    outcome: &Outcome,
    shutting_down: bool,
    stop: &dyn Fn() -> bool,
) -> v1::PlanUpdate {
    let scene = &job.problem.scene;
    let reason = match outcome.reason {
        taskspace_core::StopReason::Cancelled if shutting_down => v1::StopReason::ServerShutdown,
        r => reason_to(r),
    };
    v1::PlanUpdate {
        update: Some(v1::plan_update::Update::Finished(v1::PlanFinished {
            status: status_to(outcome.status) as i32,
            reason: reason as i32,
            plan: Some(plan_to(
                scene,
                &job.problem.objective,
                &outcome.plan,
                reliability_of(job, &outcome.plan, stop).as_ref(),
            )),
            nodes: outcome.nodes as u64,
            elapsed_s: outcome.elapsed.as_secs_f64(),
            initial_cost: outcome.initial_cost,
            violations: violations_to(scene, &outcome.violations),
        })),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use taskspace_proto::fixtures::two_disks_plan as request;

    fn panicking_planner(
        _: &taskspace_core::Problem,
        _: &taskspace_core::Options,
        _: &Termination,
        _: u64,
        _: &dyn taskspace_core::Observer,
    ) -> Outcome {
        panic!("index out of bounds: the planner broke");
    }

    #[test]
    fn a_panicking_planner_answers_internal_with_its_message() {
        let job = PlanJob::try_from(&request()).unwrap();
        let (tx, _rx) = mpsc::channel(4);
        let stop = StopFlag::new();
        let termination = Termination::MaxNodes(10);
        let status =
            run_job(7, &job, &termination, &tx, stop, panicking_planner, None).unwrap_err();
        assert_eq!(status.code(), tonic::Code::Internal);
        assert!(
            status.message().contains("request 7")
                && status.message().contains("the planner broke"),
            "{}",
            status.message()
        );
        let outcome = run_job(
            8,
            &job,
            &termination,
            &tx,
            StopFlag::new(),
            taskspace_core::plan_parallel,
            None,
        );
        assert!(outcome.is_ok());
    }
}
