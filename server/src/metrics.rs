//! The planner's own figures, registered beside `taskspace_requests_total` (see
//! `taskspace_serving::metrics`). Every name below is a contract with the operators' dashboards:
//!
//! | name | type | what |
//! | --- | --- | --- |
//! | `taskspace_plan_duration_seconds` | histogram | an admitted Plan stream's whole run: from the call's arrival to its last message handed to the stream |
//! | `taskspace_first_plan_seconds` | histogram | from a Plan call's arrival to the first message carrying a plan (an improvement, or the final `PlanFinished` when none came earlier) |
//! | `taskspace_active_streams` | gauge | Plan streams open now (from the answer until the stream is dropped: ended, or its client gone) |
//! | `taskspace_admission_refusals_total{reason}` | counter | plans refused `RESOURCE_EXHAUSTED` before planning; `reason="slots"`: all planning slots were busy |
//! | `taskspace_plan_nodes_total` | counter | tree nodes grown by finished plans, over all workers |
//! | `taskspace_plan_nodes_per_second` | histogram | each finished plan's nodes ÷ its planning time (the bench's `knodes/s`, × 1000) |

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::{Registry, Unit};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use taskspace_core::Outcome;
use taskspace_serving::Activity;

/// Upper bounds of `taskspace_first_plan_seconds`: 1 ms to 10 s, 1-2-5 per decade.
pub const FIRST_PLAN_BUCKETS: [f64; 13] = [
    0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0,
];
/// Upper bounds of `taskspace_plan_duration_seconds`: 10 ms to the largest budget (120 s).
pub const PLAN_DURATION_BUCKETS: [f64; 14] = [
    0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0,
];
/// Upper bounds of `taskspace_plan_nodes_per_second`: 100 to 5 M nodes a second (a release
/// build's tree without DIRECTGD grows 10–100 k a second per worker; with it, and in debug
/// builds, far fewer).
pub const NODES_PER_SECOND_BUCKETS: [f64; 15] = [
    1e2, 2e2, 5e2, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, 2e5, 5e5, 1e6, 2e6, 5e6,
];

/// The labels of `taskspace_admission_refusals_total`.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct Refusal {
    /// Why: `slots`.
    reason: &'static str,
}

/// The planner service's figures (clones share them).
#[derive(Clone, Debug)]
pub struct PlannerMetrics {
    plan_duration: Histogram,
    first_plan: Histogram,
    active_streams: Gauge,
    refusals: Family<Refusal, Counter>,
    plan_nodes: Counter,
    nodes_per_second: Histogram,
    activity: Activity,
}

impl Default for PlannerMetrics {
    fn default() -> Self {
        Self::new()
    }
}

impl PlannerMetrics {
    /// Figures at zero, not yet in any registry.
    pub fn new() -> Self {
        PlannerMetrics {
            plan_duration: Histogram::new(PLAN_DURATION_BUCKETS),
            first_plan: Histogram::new(FIRST_PLAN_BUCKETS),
            active_streams: Gauge::default(),
            refusals: Family::default(),
            plan_nodes: Counter::default(),
            nodes_per_second: Histogram::new(NODES_PER_SECOND_BUCKETS),
            activity: Activity::default(),
        }
    }

    /// The signal raised as streams open and close (and, from the service, as requests
    /// arrive and jobs start and end).
    pub fn activity(&self) -> &Activity {
        &self.activity
    }

    /// Plan streams open now (`taskspace_active_streams`).
    pub fn active_streams(&self) -> i64 {
        self.active_streams.get()
    }

    /// Registers every figure in `registry` (under its `taskspace_` prefix).
    pub fn register(&self, registry: &mut Registry) {
        registry.register_with_unit(
            "plan_duration",
            "An admitted Plan stream's whole run, from the call's arrival to its last message",
            Unit::Seconds,
            self.plan_duration.clone(),
        );
        registry.register_with_unit(
            "first_plan",
            "From a Plan call's arrival to the first message carrying a plan",
            Unit::Seconds,
            self.first_plan.clone(),
        );
        registry.register(
            "active_streams",
            "Plan streams open now",
            self.active_streams.clone(),
        );
        registry.register(
            "admission_refusals",
            "Plans refused RESOURCE_EXHAUSTED before planning, by reason (slots: all planning slots busy)",
            self.refusals.clone(),
        );
        registry.register(
            "plan_nodes",
            "Tree nodes grown by finished plans, over all workers",
            self.plan_nodes.clone(),
        );
        registry.register(
            "plan_nodes_per_second",
            "Each finished plan's tree nodes divided by its planning time",
            self.nodes_per_second.clone(),
        );
    }

    /// A plan refused because every planning slot was busy.
    pub fn refused_for_slots(&self) {
        self.refusals
            .get_or_create(&Refusal { reason: "slots" })
            .inc();
    }

    /// A Plan stream opened: counted in `taskspace_active_streams` until the guard drops.
    pub fn stream_opened(&self) -> OpenStream {
        self.active_streams.inc();
        self.activity.moved();
        OpenStream(self.active_streams.clone(), self.activity.clone())
    }

    /// The tracker of a Plan call's first plan, from its arrival at `received`.
    pub fn first_plan(&self, received: Instant) -> FirstPlan {
        FirstPlan {
            received,
            sent: AtomicBool::new(false),
            histogram: self.first_plan.clone(),
        }
    }

    /// A stream's last message is ready to hand over: its run since `received`.
    pub fn finished(&self, received: Instant) {
        self.plan_duration.observe(received.elapsed().as_secs_f64());
    }

    /// Planning returned `outcome`: the nodes it grew, and how fast.
    pub fn planned(&self, outcome: &Outcome) {
        self.plan_nodes.inc_by(outcome.nodes as u64);
        let secs = outcome.elapsed.as_secs_f64();
        if outcome.nodes > 0 && secs > 0.0 {
            self.nodes_per_second.observe(outcome.nodes as f64 / secs);
        }
    }
}

/// Holds one count of `taskspace_active_streams` while alive.
#[derive(Debug)]
pub struct OpenStream(Gauge, Activity);

impl Drop for OpenStream {
    fn drop(&mut self) {
        self.0.dec();
        self.1.moved();
    }
}

/// Times a Plan call's first plan, once.
#[derive(Debug)]
pub struct FirstPlan {
    received: Instant,
    sent: AtomicBool,
    histogram: Histogram,
}

impl FirstPlan {
    /// A message carrying a plan was handed to the stream: the first such is timed.
    pub fn sent(&self) {
        if !self.sent.swap(true, Ordering::Relaxed) {
            self.histogram
                .observe(self.received.elapsed().as_secs_f64());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_plan_is_timed_once_and_an_open_stream_counts_until_dropped() {
        let m = PlannerMetrics::new();
        let mut registry = Registry::with_prefix("taskspace");
        m.register(&mut registry);
        let first = m.first_plan(Instant::now());
        first.sent();
        first.sent();
        let open = m.stream_opened();
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &registry).unwrap();
        assert!(
            text.contains("taskspace_first_plan_seconds_count 1\n"),
            "{text}"
        );
        assert!(text.contains("taskspace_active_streams 1\n"), "{text}");
        drop(open);
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &registry).unwrap();
        assert!(text.contains("taskspace_active_streams 0\n"), "{text}");
    }
}
