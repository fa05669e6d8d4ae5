//! What one server accepts: budgets, node caps, sizes and concurrent jobs.

use std::time::Duration;

/// Server-side limits; every request is capped by them.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Budget of a request that gives none.
    pub default_budget: Duration,
    /// Largest budget a request may have (also capped by its gRPC deadline).
    pub max_budget: Duration,
    /// Node cap of a request that gives none, and the largest it may ask for.
    pub max_nodes: usize,
    /// Most movable objects and obstacles in one scene.
    pub max_objects: usize,
    /// Most parallel workers one request may ask for.
    pub max_workers: usize,
    /// Planning jobs running at once; more are refused with RESOURCE_EXHAUSTED.
    pub max_jobs: usize,
    /// Largest request message, bytes.
    pub max_message_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        Limits {
            default_budget: Duration::from_secs(2),
            max_budget: Duration::from_secs(120),
            max_nodes: 1_000_000,
            max_objects: 500,
            max_workers: cores,
            max_jobs: 2 * cores,
            max_message_bytes: 16 * 1024 * 1024,
        }
    }
}
