//! When the planner stops: one composable condition, in the spirit of OMPL's
//! `PlannerTerminationCondition`.

use crate::tolerance::GAIN_EPS;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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
    /// The best cost stopped improving for the stall window (see [`Stall`]).
    Stalled,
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

/// Where a search stands, as its termination condition sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Nodes in the tree.
    pub nodes: usize,
    /// The cost of the tree's best node.
    pub best_cost: f64,
    /// The cheapest minimum the search knows of (DIRECTGD's target, which a connect may yet
    /// reach), or +∞ when it knows none.
    pub known_minimum: f64,
}

impl Progress {
    /// A search of `nodes` nodes whose best cost is `best_cost`, knowing no minimum.
    pub fn at(nodes: usize, best_cost: f64) -> Self {
        Progress {
            nodes,
            best_cost,
            known_minimum: f64::INFINITY,
        }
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
    /// Stop when the best cost has not improved enough for a while.
    Stall(Stall),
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

    /// Why to stop now, if at all, for a search at `at`. Cancellation is reported before any
    /// other reason.
    pub fn check(&self, at: &Progress) -> Option<StopReason> {
        match self {
            Termination::Deadline(t) => (Instant::now() >= *t).then_some(StopReason::Budget),
            Termination::MaxNodes(n) => (at.nodes >= *n).then_some(StopReason::MaxNodes),
            Termination::TargetCost(c) => (at.best_cost <= *c).then_some(StopReason::TargetCost),
            Termination::Flag(f) => f.is_stopped().then_some(StopReason::Cancelled),
            Termination::Stall(s) => s.check(at).then_some(StopReason::Stalled),
            Termination::Any(all) => {
                let reasons: Vec<_> = all.iter().filter_map(|t| t.check(at)).collect();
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
            Termination::MaxNodes(_) | Termination::TargetCost(_) | Termination::Stall(_) => false,
        }
    }

    /// The earliest deadline among the conditions, if any.
    pub fn deadline(&self) -> Option<Instant> {
        match self {
            Termination::Deadline(at) => Some(*at),
            Termination::Any(all) => all.iter().filter_map(Termination::deadline).min(),
            _ => None,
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

/// How much longer a stall takes while the search is behind a minimum it knows of — and how
/// much shorter once it has reached it (what is left to find is another minimum).
pub const BEHIND_PATIENCE: f64 = 3.0;

/// A search is behind while its best cost is above the cheapest minimum it knows of by more
/// than this share of the gain from its start to that minimum.
pub const BEHIND_FRACTION: f64 = 0.03;

/// A search is far behind while its best cost is above the cheapest minimum it knows of by
/// more than this share of the gain from its start to that minimum: its connects have not
/// reached the minimum at all (TSet 6 starts whose first plan ends a sixth of the way short).
pub const FAR_BEHIND_FRACTION: f64 = 0.10;

/// How much longer a stall takes while the search is far behind ([`FAR_BEHIND_FRACTION`]).
pub const FAR_BEHIND_PATIENCE: f64 = 8.0;

/// A stall detector: the search has stalled once its best cost has not improved by a
/// meaningful amount for `window` — [`BEHIND_PATIENCE`] times as long while it is behind a
/// minimum it knows of (DIRECTGD found it; a connect may yet reach it, as connects do in jumps),
/// [`FAR_BEHIND_PATIENCE`] times while far behind, and [`BEHIND_PATIENCE`] times shorter once
/// it is there (only another minimum can beat it).
/// An improvement is meaningful when it lowers the best cost by at least `min_fraction` of the
/// gain made so far over the first cost seen (the start), and by more than [`GAIN_EPS`]. Shared by
/// clones, so parallel workers stall together on the global best.
#[derive(Clone, Debug)]
pub struct Stall {
    window: Duration,
    min_fraction: f64,
    state: Arc<Mutex<StallState>>,
}

#[derive(Debug)]
struct StallState {
    initial: Option<f64>,
    best: f64,
    since: Instant,
}

impl Stall {
    /// A detector whose clock starts now.
    pub fn new(window: Duration, min_fraction: f64) -> Self {
        Stall {
            window,
            min_fraction,
            state: Arc::new(Mutex::new(StallState {
                initial: None,
                best: f64::INFINITY,
                since: Instant::now(),
            })),
        }
    }

    /// Records the search's best cost; true once no meaningful improvement came for the
    /// window (longer while the search is behind).
    pub fn check(&self, at: &Progress) -> bool {
        self.check_at(at, Instant::now())
    }

    /// [`Self::check`] at the instant `now`.
    fn check_at(&self, at: &Progress, now: Instant) -> bool {
        let best_cost = at.best_cost;
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let initial = *s.initial.get_or_insert(best_cost);
        let needed = (self.min_fraction * (initial - s.best.min(initial))).max(GAIN_EPS);
        if best_cost < s.best - needed || s.best == f64::INFINITY {
            s.best = best_cost;
            s.since = now;
        }
        let minimum = at.known_minimum;
        let behind = best_cost - minimum;
        let gain = (initial - minimum).max(0.0);
        let window = if !minimum.is_finite() {
            self.window
        } else if behind > FAR_BEHIND_FRACTION * gain {
            self.window.mul_f64(FAR_BEHIND_PATIENCE)
        } else if behind > BEHIND_FRACTION * gain {
            self.window.mul_f64(BEHIND_PATIENCE)
        } else {
            self.window.div_f64(BEHIND_PATIENCE)
        };
        now.saturating_duration_since(s.since) >= window
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_deadline_is_the_earliest_of_the_conditions() {
        let now = Instant::now();
        let (soon, later) = (now + Duration::from_secs(1), now + Duration::from_secs(60));
        let t = Termination::Deadline(later)
            .or(Termination::MaxNodes(10))
            .or(Termination::Deadline(soon));
        assert_eq!(t.deadline(), Some(soon));
        assert_eq!(Termination::Deadline(later).deadline(), Some(later));
        let untimed = Termination::MaxNodes(10).or(Termination::TargetCost(-1.0));
        assert_eq!(
            untimed.deadline(),
            None,
            "a node cap keeps a run reproducible"
        );
    }

    #[test]
    fn any_of_the_conditions_stops() {
        let flag = StopFlag::new();
        let t = Termination::MaxNodes(10)
            .or(Termination::TargetCost(-1.0))
            .or(Termination::Deadline(
                Instant::now() + Duration::from_secs(60),
            ))
            .or(Termination::Flag(flag.clone()));
        assert_eq!(t.check(&Progress::at(5, 0.0)), None);
        assert_eq!(t.check(&Progress::at(10, 0.0)), Some(StopReason::MaxNodes));
        assert_eq!(
            t.check(&Progress::at(5, -2.0)),
            Some(StopReason::TargetCost)
        );
        flag.stop();
        assert_eq!(
            t.check(&Progress::at(10, -2.0)),
            Some(StopReason::Cancelled)
        );
        assert_eq!(t.target_cost(), Some(-1.0));
        assert!(t.out_of_time(), "the flag is set");
        assert!(!Termination::MaxNodes(0).out_of_time());
        assert_eq!(
            Termination::Deadline(Instant::now()).check(&Progress::at(0, 0.0)),
            Some(StopReason::Budget)
        );
    }

    #[test]
    fn a_stall_needs_a_quiet_window_and_resets_on_real_gains() {
        let t = Termination::Stall(Stall::new(Duration::ZERO, 0.01));
        assert_eq!(
            t.check(&Progress::at(1, 1.0)),
            Some(StopReason::Stalled),
            "a zero window"
        );
        let s = Stall::new(Duration::from_secs(3600), 0.01);
        assert!(!s.check(&Progress::at(1, 1.0)));
        assert!(!s.check(&Progress::at(1, 0.5)), "a gain resets the clock");
        assert!(
            !Termination::Stall(s).out_of_time(),
            "checked between steps only"
        );
    }

    #[test]
    fn tiny_gains_do_not_hold_off_a_stall() {
        let s = Stall::new(Duration::from_millis(1), 0.1);
        assert!(!s.check(&Progress::at(1, 1.0)));
        assert!(!s.check(&Progress::at(1, 0.0)), "gain 1.0 so far");
        std::thread::sleep(Duration::from_millis(3));
        // 0.05 < 10 % of the gain of 1.0 made so far: not meaningful.
        assert!(s.check(&Progress::at(1, -0.05)));
    }

    #[test]
    fn a_search_behind_a_known_minimum_is_given_longer() {
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let s = Stall::new(Duration::from_millis(20), 0.01);
        let behind = Progress {
            known_minimum: -4.0,
            ..Progress::at(1, 1.0)
        };
        assert!(!s.check_at(&behind, ms(0)));
        // Past the window, but 5.0 above a minimum 5.0 below the start — far behind: not yet…
        assert!(!s.check_at(&behind, ms(60)));
        assert!(!s.check_at(&behind, ms(159)));
        // …until eight windows have passed.
        assert!(s.check_at(&behind, ms(160)));
        // 5 % of the minimum's gain above it (behind, not far): three windows.
        let b = Stall::new(Duration::from_millis(20), 0.01);
        let near = Progress {
            known_minimum: -4.0,
            ..Progress::at(1, -3.75)
        };
        assert!(!b.check_at(
            &Progress {
                best_cost: 1.0,
                ..near
            },
            ms(0)
        ));
        assert!(!b.check_at(&near, ms(0)), "the gain resets the clock");
        assert!(!b.check_at(&near, ms(59)));
        assert!(b.check_at(&near, ms(60)));
        // Within 3 % of the minimum's gain the search is there: a third of the window.
        let t = Stall::new(Duration::from_millis(30), 0.01);
        let there = Progress {
            best_cost: -3.9,
            ..behind
        };
        assert!(!t.check_at(&behind, ms(0)));
        assert!(!t.check_at(&there, ms(10)), "the gain resets the clock");
        assert!(!t.check_at(&there, ms(19)));
        assert!(t.check_at(&there, ms(20)));
        // Knowing no minimum, the plain window.
        let u = Stall::new(Duration::from_millis(30), 0.01);
        assert!(!u.check_at(&Progress::at(1, 1.0), ms(0)));
        assert!(!u.check_at(&Progress::at(1, 1.0), ms(29)));
        assert!(u.check_at(&Progress::at(1, 1.0), ms(30)));
    }
}
