//! What a planning run achieved, in the spirit of OMPL's `PlannerStatus`: partial results are
//! statuses, not errors.

/// The outcome class of a planning run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlannerStatus {
    /// A plan reached the target cost.
    ExactSolution,
    /// A plan lowers the cost, but no target was given or it was not reached.
    ApproximateSolution,
    /// No push lowers the cost from the start: the best plan is empty, after at least one full
    /// round of the search (the start's descent and one DIRECTGD round).
    NoImprovement,
    /// The budget ended before the search finished its first round, and nothing lowering the
    /// cost was found yet: a larger budget may find a plan (not "nothing helps").
    Timeout,
    /// The start breaks the constraints (Eq. 4); the planner did not run.
    InvalidStart,
    /// Stopped by its caller; the best plan so far is returned.
    Cancelled,
}
