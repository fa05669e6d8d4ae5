//! When the planner stops: one composable condition, in the spirit of OMPL's
//! `PlannerTerminationCondition`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Why a planner stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The time budget (or the caller's deadline) ran out.
    Budget,
    /// The tree reached its node cap.
    MaxNodes,
    /// A plan reached the target cost.
    TargetCost,
    /// The stop flag was set: the caller went away or asked to stop.
    Cancelled,
    /// The planner never ran (the start was invalid).
    NotStarted,
}

/// A flag the planner polls; set it (from any thread) to stop planning. Cloning shares it.
#[derive(Clone, Debug, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A flag not yet set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks every planner polling this flag to stop.
    pub fn stop(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once [`StopFlag::stop`] was called.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// A termination condition: any of deadline, node cap, target cost and stop flag.
#[derive(Clone, Debug)]
pub enum Termination {
    /// Stop at this instant.
    Deadline(Instant),
    /// Stop when the tree holds this many nodes.
    MaxNodes(usize),
    /// Stop when the best cost is at or below this.
    TargetCost(f64),
    /// Stop when the flag is set.
    Flag(StopFlag),
    /// Stop when any of these says so.
    Any(Vec<Termination>),
}

impl Termination {
    /// Stops when either `self` or `other` does.
    pub fn or(self, other: Termination) -> Termination {
        match self {
            Termination::Any(mut all) => {
                all.push(other);
                Termination::Any(all)
            }
            one => Termination::Any(vec![one, other]),
        }
    }

    /// Why to stop now, if at all, for a tree of `nodes` nodes whose best cost is `best_cost`.
    /// Cancellation is reported before any other reason.
    pub fn check(&self, nodes: usize, best_cost: f64) -> Option<StopReason> {
        match self {
            Termination::Deadline(at) => (Instant::now() >= *at).then_some(StopReason::Budget),
            Termination::MaxNodes(n) => (nodes >= *n).then_some(StopReason::MaxNodes),
            Termination::TargetCost(c) => (best_cost <= *c).then_some(StopReason::TargetCost),
            Termination::Flag(f) => f.is_stopped().then_some(StopReason::Cancelled),
            Termination::Any(all) => {
                let reasons: Vec<_> = all
                    .iter()
                    .filter_map(|t| t.check(nodes, best_cost))
                    .collect();
                reasons
                    .iter()
                    .find(|r| **r == StopReason::Cancelled)
                    .or(reasons.first())
                    .copied()
            }
        }
    }

    /// True when a deadline has passed or the stop flag is set: long steps (a descent, a
    /// shortcut) poll this to end early; node caps and targets are checked between steps.
    pub fn out_of_time(&self) -> bool {
        match self {
            Termination::Deadline(at) => Instant::now() >= *at,
            Termination::Flag(f) => f.is_stopped(),
            Termination::Any(all) => all.iter().any(Termination::out_of_time),
            Termination::MaxNodes(_) | Termination::TargetCost(_) => false,
        }
    }

    /// The target cost, if one of the conditions is a target.
    pub fn target_cost(&self) -> Option<f64> {
        match self {
            Termination::TargetCost(c) => Some(*c),
            Termination::Any(all) => all.iter().find_map(|t| t.target_cost()),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn any_of_the_conditions_stops() {
        let flag = StopFlag::new();
        let t = Termination::MaxNodes(10)
            .or(Termination::TargetCost(-1.0))
            .or(Termination::Deadline(
                Instant::now() + Duration::from_secs(60),
            ))
            .or(Termination::Flag(flag.clone()));
        assert_eq!(t.check(5, 0.0), None);
        assert_eq!(t.check(10, 0.0), Some(StopReason::MaxNodes));
        assert_eq!(t.check(5, -2.0), Some(StopReason::TargetCost));
        flag.stop();
        assert_eq!(t.check(10, -2.0), Some(StopReason::Cancelled));
        assert_eq!(t.target_cost(), Some(-1.0));
        assert!(t.out_of_time(), "the flag is set");
        assert!(!Termination::MaxNodes(0).out_of_time());
        assert_eq!(
            Termination::Deadline(Instant::now()).check(0, 0.0),
            Some(StopReason::Budget)
        );
    }
}
