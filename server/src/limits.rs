//! What one server accepts: budgets, node caps, sizes and concurrent jobs — and the one place
//! a request is admitted against them ([`Limits::admit`]) and given its termination condition.

use std::time::{Duration, Instant};
use taskspace_core::{Stall, StopFlag, Termination};
use taskspace_proto::{ApiError, FieldError, PlanJob, v1};

/// An improvement counts against a stall when it lowers the best cost by this share of the
/// gain made so far (`options.stall_ms`).
pub const STALL_FRACTION: f64 = 0.005;

/// Default of [`Limits::default_budget`], ms.
pub const DEFAULT_BUDGET_MS: u64 = 2_000;
/// Default of [`Limits::max_budget`], ms.
pub const MAX_BUDGET_MS: u64 = 120_000;
/// Default of [`Limits::max_nodes`].
pub const MAX_NODES: usize = 1_000_000;
/// Default of [`Limits::max_objects`].
pub const MAX_OBJECTS: usize = 500;
/// Default of [`Limits::max_message_bytes`]: 16 MiB.
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024 * 1024;

/// Server-side limits; every request is capped by them. Each field's default is the constant
/// it names (the binary's flags default to the same constants).
#[derive(Clone, Debug)]
pub struct Limits {
    /// Budget of a request that gives none (default [`DEFAULT_BUDGET_MS`]).
    pub default_budget: Duration,
    /// Largest budget a request may have, also capped by its gRPC deadline (default
    /// [`MAX_BUDGET_MS`]).
    pub max_budget: Duration,
    /// Node cap of a request that gives none, and the largest it may ask for (default
    /// [`MAX_NODES`]).
    pub max_nodes: usize,
    /// Most movable objects and obstacles in one scene (default [`MAX_OBJECTS`]).
    pub max_objects: usize,
    /// Most parallel workers one request may ask for (default: the machine's cores).
    pub max_workers: usize,
    /// Planning jobs running at once; more are refused with RESOURCE_EXHAUSTED (default:
    /// twice the cores).
    pub max_jobs: usize,
    /// Largest request message, bytes (default [`MAX_MESSAGE_BYTES`]).
    pub max_message_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        Limits {
            default_budget: Duration::from_millis(DEFAULT_BUDGET_MS),
            max_budget: Duration::from_millis(MAX_BUDGET_MS),
            max_nodes: MAX_NODES,
            max_objects: MAX_OBJECTS,
            max_workers: cores,
            max_jobs: 2 * cores,
            max_message_bytes: MAX_MESSAGE_BYTES,
        }
    }
}

impl Limits {
    /// Admits a plan request: the scene's size before anything else is read, then every field
    /// (the conversion), then the options this server bounds (workers, node cap). The job, or
    /// the first field at fault as `INVALID_ARGUMENT`.
    pub fn admit(&self, msg: &v1::PlanRequest) -> Result<PlanJob, ApiError> {
        self.admit_size(msg.scene.as_ref())?;
        let job = PlanJob::try_from(msg)?;
        if job.options.workers > self.max_workers {
            return Err(over(
                "options.workers",
                job.options.workers,
                self.max_workers,
            ));
        }
        if let Some(nodes) = job.max_nodes.filter(|&n| n > self.max_nodes) {
            return Err(over("options.max_nodes", nodes, self.max_nodes));
        }
        Ok(job)
    }

    /// Admits a scene's size (`scene.objects` at most [`Limits::max_objects`]).
    pub fn admit_size(&self, scene: Option<&v1::Scene>) -> Result<(), ApiError> {
        let n = scene.map_or(0, |s| s.objects.len());
        if n > self.max_objects {
            return Err(FieldError::new(
                "scene.objects",
                format!(
                    "{n} objects exceed this server's limit of {}",
                    self.max_objects
                ),
            )
            .into());
        }
        Ok(())
    }

    /// The termination condition of an admitted job: its budget (capped by the server and by
    /// the client's `deadline`, leaving a little of it for the final message), node cap,
    /// target cost, stall window and `stop` flag.
    pub fn termination(
        &self,
        job: &PlanJob,
        deadline: Option<Duration>,
        stop: &StopFlag,
    ) -> Termination {
        let mut budget = job
            .budget
            .unwrap_or(self.default_budget)
            .min(self.max_budget);
        if let Some(d) = deadline {
            budget = budget.min(d.mul_f64(0.9).saturating_sub(Duration::from_millis(5)));
        }
        let nodes = job.max_nodes.unwrap_or(self.max_nodes);
        let mut t = Termination::Deadline(Instant::now() + budget)
            .or(Termination::MaxNodes(nodes))
            .or(Termination::Flag(stop.clone()));
        if let Some(c) = job.target_cost {
            t = t.or(Termination::TargetCost(c));
        }
        if let Some(window) = job.stall {
            t = t.or(Termination::Stall(Stall::new(window, STALL_FRACTION)));
        }
        t
    }
}

/// `value` of `field` over this server's `limit`.
fn over(field: &str, value: usize, limit: usize) -> ApiError {
    FieldError::new(
        field,
        format!("{value} exceeds this server's limit of {limit}"),
    )
    .into()
}
