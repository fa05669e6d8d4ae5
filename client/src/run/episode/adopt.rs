//! What the loop makes of a plan the planner proposed: the candidate it executes of those the
//! stream carried (inside the cost envelope), whether it adopts it — keeping the target unless
//! the plan is cheaper — and the recovery push after an invalid start.

use super::super::choice::{Candidate, Choice, choose, price};
use super::super::envelope::Envelope;
use super::{Episode, PlannedStep, Proposal, Stop, Why};
use taskspace_proto::v1;

/// Most recovery pushes in one run.
const MAX_RECOVERIES: usize = 5;

/// A target that moved this far (m) from the kept one is a different arrangement.
const SWITCH_DISTANCE: f64 = 0.03;

impl Episode<'_> {
    /// The plan to execute of those the stream carried (see `choose`): the final plan with
    /// the chosen steps, or with none when every candidate fell outside the envelope.
    pub(super) fn choose_plan(
        &self,
        why: Why,
        finished: Proposal,
        improved: Vec<v1::Plan>,
    ) -> anyhow::Result<(Proposal, Choice)> {
        if finished.status == v1::PlannerStatus::InvalidStart {
            return Ok((finished, Choice::default()));
        }
        let mut proposals = improved
            .into_iter()
            .map(Proposal::from_wire)
            .collect::<anyhow::Result<Vec<_>>>()?;
        proposals.push(finished.clone());
        let kept = why != Why::First && self.target.committed;
        let candidates = proposals.into_iter().map(|proposal| Candidate {
            switched: kept
                && self.judge.distance(&proposal.target, &self.target.poses) > SWITCH_DISTANCE,
            proposal,
        });
        let choice = choose(candidates.collect(), &self.envelope(), self.min_gain());
        let chosen = match &choice.chosen {
            Some(c) => Proposal {
                status: finished.status,
                reason: finished.reason,
                seconds: finished.seconds,
                ..c.proposal.clone()
            },
            None => Proposal {
                steps: Vec::new(),
                ..finished
            },
        };
        Ok((chosen, choice))
    }

    /// The cost envelope a plan must keep from here (see [`Envelope`]).
    fn envelope(&self) -> Envelope {
        Envelope {
            now: self.observed_cost(),
            start: self.start.cost,
            allowance: self.settings.envelope,
            pushes_left: self.settings.push_budget.saturating_sub(self.pushes()),
            reserve: self.reserve(),
        }
    }

    /// True when `plan` is predicted to end within tolerance of the kept target's cost.
    pub(super) fn reaches_target(&self, plan: &Proposal) -> bool {
        plan.cost <= self.target.cost + self.tolerance()
    }

    /// Makes `plan` the remaining plan, keeping the target unless the plan is cheaper (a plan
    /// that misses the target does not move it); `Some` when no plan is expected to gain enough
    /// (its price, not only its end cost, must lie below the observed cost by the least gain).
    pub(super) fn adopt(&mut self, why: Why, plan: Proposal) -> Option<Stop> {
        let now = self.observed_cost();
        // The gain the plan is expected to bring: its end, less the climb it strands in the
        // executions its reliability says go wrong (see `choice::price`).
        let gain = now - price(&plan, now);
        // Once a plan has run out, a repair that detours through disorder and still misses the
        // target loses more to execution error on the way than it promises (mid-plan repairs,
        // and repairs that reach the target, may go round).
        let peak = plan.peak(now);
        let detour = why == Why::PlanEnded
            && !self.reaches_target(&plan)
            && peak > now + self.settings.detour * self.tolerance();
        if plan.steps.is_empty() || gain < self.min_gain() || detour {
            return Some(if now <= self.target.cost + self.tolerance() {
                Stop::Converged
            } else {
                Stop::NoGain
            });
        }
        // A repair that misses the kept target is executed — it lowers the cost — but the
        // target stays, and the next repair aims at it again from wherever this one left the
        // objects: settling for the missed plan's end can commit a run to a costlier minimum.
        if matches!(why, Why::First | Why::Deepened) || plan.cost < self.target.cost {
            self.target.poses = plan.target.clone();
            self.target.cost = plan.cost;
        }
        self.target.committed = true;
        self.course.follow(plan.steps);
        None
    }

    /// After an invalid start: the cheapest push predicted to mend the observed state, ahead of
    /// the rest of the plan.
    pub(super) fn recover(&mut self) -> Option<Stop> {
        if self.course.recoveries >= MAX_RECOVERIES {
            return Some(Stop::Stuck);
        }
        let observed = &self.world.observed;
        let Some((object, primitive)) = self.judge.recovery_push(self.given.scenario, observed)
        else {
            return Some(Stop::Stuck);
        };
        self.course.recoveries += 1;
        self.course.recovering = true;
        self.course.corrections = 0;
        let predicted = self
            .judge
            .predict(&self.world.observed, &object, primitive, 1.0)?;
        let cost = self.observed_cost();
        // The recovery push goes before what is left of the plan, which feedback then resumes.
        self.course.remaining.push_front(PlannedStep {
            object,
            primitive,
            predicted,
            cost,
            fraction: 1.0,
        });
        None
    }
}
