//! Why the closed loop stopped, and why it asked for a plan: typed, and printed for people.

use std::fmt;

/// Why the loop stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum Stop {
    /// The observed cost is within the tolerance of the kept target's predicted cost.
    Converged,
    /// The observed state closed the user's share of the gap to the best known minimum
    /// (`RunSettings::good_enough`), and the plan it followed ended or went off: the loop
    /// stops there rather than replan toward the rest.
    GoodEnough,
    /// The observed cost stayed within tolerance of its best for the plateau window and the
    /// plan offered from there was not reliable enough to try (`RunSettings::plateau_*`).
    Plateau,
    /// No plan is predicted to lower the observed cost by more than the loop's threshold.
    NoGain,
    /// The observed cost stopped improving: the last pushes only random-walked it (after the
    /// plan ran out), or many pushes and repairs in a row left it where it was (a livelock).
    Stalled,
    /// The push budget ran out.
    PushBudget,
    /// The plan budget ran out.
    PlanLimit,
    /// The observed state breaks the constraints and no recovery push is predicted to mend it.
    Stuck,
    /// An object left the table (the message says which).
    ObjectLost(String),
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stop::Converged => write!(
                f,
                "converged: the observed cost is within tolerance of the target"
            ),
            Stop::GoodEnough => write!(
                f,
                "good enough: the observed state closed the asked share of the gap"
            ),
            Stop::Plateau => write!(
                f,
                "plateau: the cost stayed at its best and no reliable plan improves it"
            ),
            Stop::NoGain => write!(f, "no plan is predicted to lower the observed cost further"),
            Stop::Stalled => write!(
                f,
                "stalled: the last pushes did not lower the observed cost"
            ),
            Stop::PushBudget => write!(f, "push budget"),
            Stop::PlanLimit => write!(f, "plan limit"),
            Stop::Stuck => write!(
                f,
                "the observed state breaks the constraints and no push mends it"
            ),
            Stop::ObjectLost(what) => write!(f, "object lost: {what}"),
        }
    }
}

impl Stop {
    /// The rule that ended the run, as one word for records and tables.
    pub fn rule(&self) -> &'static str {
        match self {
            Stop::Converged => "converged",
            Stop::GoodEnough => "good-enough",
            Stop::Plateau => "plateau",
            Stop::NoGain => "no-gain",
            Stop::Stalled => "stalled",
            Stop::PushBudget => "push-budget",
            Stop::PlanLimit => "plan-limit",
            Stop::Stuck => "stuck",
            Stop::ObjectLost(_) => "object-lost",
        }
    }

    /// True for the stops at a state the loop chose to end at; the others may leave it
    /// mid-plan, where the retreat makes sure it ends no worse than it started.
    pub fn chosen(&self) -> bool {
        matches!(self, Stop::Converged | Stop::GoodEnough)
    }
}

/// Why the loop asked the planner for a plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Why {
    /// The first plan, from the observed start.
    First,
    /// The next push of the remaining plan, re-predicted from the observed state, breaks the
    /// constraints.
    Blocked,
    /// The remaining plan, re-predicted from the observed state, no longer reaches the target
    /// within tolerance — or one push landed far from its prediction.
    Drift,
    /// The plan ran out before the observed cost reached the target.
    PlanEnded,
    /// The observed state breaks the constraints.
    InvalidState,
    /// Straight routes to the first plan's target, from the same start.
    Straighten,
    /// A repair came back with a near-zero reliability: asked again with more clearance,
    /// room for the next push's error, before the loop executes the better of the two.
    Roomier,
    /// The first plan ended well short of the known minimum (a trap it had not found the way
    /// out of when its stall window closed): asked again from scratch on the deep budget.
    Deepened,
    /// A repair did not reach the kept target within its short budget: asked again with the
    /// first plan's budget before the loop executes the cheaper of the two.
    Escalated,
}

impl fmt::Display for Why {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Why::First => "first",
            Why::Blocked => "blocked",
            Why::Drift => "drift",
            Why::PlanEnded => "plan ended",
            Why::InvalidState => "invalid state",
            Why::Straighten => "straighten",
            Why::Deepened => "deepened",
            Why::Roomier => "roomier",
            Why::Escalated => "escalated",
        })
    }
}
