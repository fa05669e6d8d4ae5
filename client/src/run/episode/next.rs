//! What the loop pushes next: the remaining plan's next step re-aimed by feedback from the
//! observed state, corrections toward a waypoint a push fell short of, polishing descent
//! once the plan is used up, and the retreat after a stop.

use super::super::judge::Push;
use super::execute::Landing;
use super::{Episode, PlannedStep, Pose, Why};

/// A correction push must be predicted to bring its object at least this much nearer its
/// waypoint, in pushes.
const CORRECTION_GAIN: f64 = 0.1;

/// What to do next.
pub(super) enum Next {
    /// Execute this push.
    Push(PlannedStep),
    /// Ask for a plan, for this reason.
    Replan(Why),
    /// Converged: stop.
    Done,
}

impl Episode<'_> {
    /// The remaining plan's next step, its push chosen by feedback: of the pushes valid from
    /// the object's *observed* pose, the one whose prediction lands nearest the step's
    /// waypoint (the world pose the plan predicted), so execution error does not compound
    /// along the plan. A repair when no push is valid or the object is too far off its path;
    /// done when the plan is used up and the observed cost is within tolerance of the target.
    pub(super) fn next(&self) -> Next {
        if !self.judge.valid(&self.world.observed) {
            return match self.course.remaining.front() {
                Some(step) if self.course.recovering => Next::Push(step.clone()),
                _ => Next::Replan(Why::InvalidState),
            };
        }
        let Some(step) = self.course.remaining.front() else {
            return self.polish();
        };
        match self
            .judge
            .track(&self.world.observed, &step.object, &step.predicted)
        {
            None => Next::Replan(Why::Blocked),
            Some((_, off)) if off > self.settings.max_off_path => Next::Replan(Why::Drift),
            Some((push, _)) => Next::Push(PlannedStep {
                primitive: push.primitive,
                fraction: push.fraction,
                ..step.clone()
            }),
        }
    }

    /// After the plan: done within tolerance of the target; else a push of closed-loop descent
    /// on the observed state while one is predicted to gain enough; else a repair.
    fn polish(&self) -> Next {
        if !self.target.committed {
            // Recovery pushes mended an invalid start: now the first plan.
            return Next::Replan(Why::First);
        }
        let now = self.observed_cost();
        if now <= self.target.cost + self.tolerance() {
            // Done — unless the camera's own reading has two objects a hair into each other
            // (pushed into contact, read under noise): then first a short push apart, so the
            // run ends in a state valid as observed, not only as estimated.
            if !self.judge.valid(&self.world.seen)
                && let Some((push, cost)) =
                    self.judge.separation(self.given.scenario, &self.world.seen)
            {
                return Next::Push(step_of(push, cost));
            }
            return Next::Done;
        }
        match self.judge.descent(&self.world.observed) {
            Some((push, gain)) if gain >= self.min_gain() => Next::Push(step_of(push, now - gain)),
            _ => Next::Replan(Why::PlanEnded),
        }
    }

    /// After a push toward `step`'s waypoint that left its object short of it, the same
    /// waypoint again — up to `RunSettings::corrections` times, while a push is predicted to
    /// bring the object nearer — so the lag of pushes that cannot quite reach their waypoints
    /// (a plate turned off its planned axes) does not pile up into a repair.
    pub(super) fn correct(&mut self, step: PlannedStep) {
        let observed = &self.world.observed;
        let off = self.judge.off_path(observed, &step.object, &step.predicted);
        let nearer = |(_, after): (_, f64)| after < off - CORRECTION_GAIN;
        if off > self.settings.on_path
            && self.course.corrections < self.settings.corrections
            && self.judge.valid(observed)
            && self
                .judge
                .track(observed, &step.object, &step.predicted)
                .is_some_and(nearer)
        {
            self.course.corrections += 1;
            self.course.remaining.push_front(step);
        } else {
            self.course.corrections = 0;
        }
    }

    /// After a stop above the start's cost: pushes back down — closed-loop descent on the
    /// observed state, or else the push that brings the object farthest from its start pose
    /// nearest to it — until the cost is back at or under the start's, within the whole push
    /// budget (the reserve the envelope kept back is for this).
    pub(super) async fn retreat(&mut self) -> anyhow::Result<()> {
        while self.observed_cost() > self.start.cost
            && self.pushes() < self.settings.push_budget
            && self.judge.valid(&self.world.observed)
        {
            let Some(step) = self.retreat_push() else {
                break;
            };
            self.log.retreat_pushes += 1;
            if let Landing::Stop(_) = self.execute_step(&step).await? {
                break;
            }
        }
        Ok(())
    }

    /// The retreat's next push: descent (whole pushes, or pushes stopped short of a blocker) if
    /// one is predicted to lower the cost, else a push of
    /// the object farthest from its start pose toward it, if one brings it nearer.
    fn retreat_push(&self) -> Option<PlannedStep> {
        let observed = &self.world.observed;
        let now = self.observed_cost();
        let down = self.judge.descent(observed);
        if let Some((push, gain)) = down.or_else(|| self.judge.shortened_descent(observed)) {
            return Some(step_of(push, now - gain));
        }
        let off = |(id, start): (&String, &Pose)| {
            let off = self.judge.off_path(observed, id, start);
            (off.is_finite()).then(|| (id.clone(), *start, off))
        };
        let (id, start, far) = self
            .start
            .estimated
            .iter()
            .filter_map(off)
            .max_by(|a, b| a.2.total_cmp(&b.2))?;
        let (push, after) = self.judge.track(observed, &id, &start)?;
        (after < far - CORRECTION_GAIN).then_some(step_of(push, now))
    }
}

/// A push the judge proposed, as a step of the remaining plan predicted to leave the cost
/// at `cost`.
fn step_of(push: Push, cost: f64) -> PlannedStep {
    PlannedStep {
        object: push.object,
        primitive: push.primitive,
        predicted: push.predicted,
        cost,
        fraction: push.fraction,
    }
}
