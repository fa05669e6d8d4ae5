//! Asking the planner: when the loop asks again (escalated, deepened, roomier, straightened)
//! before it adopts a plan, the request for each reason, and the record of each plan.

use super::super::choice::{Choice, price};
use super::super::proposal::target_to;
use super::super::{DEEPEN_SHARE, KNOWN_MINIMUM_MS};
use super::{Episode, PlanRecord, PlannedStep, Proposal, Recorded, Stop, Why};
use crate::portfolio::stream_best;
use std::time::{Duration, Instant};
use taskspace_proto::v1;

impl Episode<'_> {
    /// Asks for a plan from the observed state — a repair toward the kept target after the
    /// first — and makes it the remaining plan; `Some` when the loop must stop instead.
    pub(super) async fn replan(&mut self, why: Why) -> anyhow::Result<Option<Stop>> {
        if self.log.plans.len() >= self.settings.max_plans {
            return Ok(Some(Stop::PlanLimit));
        }
        if midway(why) && self.good_enough() {
            return Ok(Some(Stop::GoodEnough));
        }
        let plan = self.ask(why).await?;
        let last = self.log.plans.len() - 1;
        if plan.status == v1::PlannerStatus::InvalidStart {
            self.course.record = last;
            return Ok(self.recover());
        }
        let short = midway(why) && why != Why::Escalated;
        if short && !self.reaches_target(&plan) && self.settings.escalate {
            self.hold(plan, last);
            return Box::pin(self.replan(Why::Escalated)).await;
        }
        let Recorded {
            proposal: plan,
            record,
        } = self.held_or(why, plan);
        let first = matches!(why, Why::First | Why::Deepened);
        if first && self.reask.deepened < self.settings.deep_tries && self.shallow(&plan) {
            self.reask.deepened += 1;
            self.hold(plan, record);
            return Box::pin(self.replan(Why::Deepened)).await;
        }
        if midway(why) && self.wants_room(&plan) {
            self.hold(plan, record);
            return Box::pin(self.replan(Why::Roomier)).await;
        }
        if why == Why::Straighten
            && (!self.reaches_target(&plan) || plan.steps.len() >= self.course.remaining.len())
        {
            // Straight routes did not reach the target, or took no fewer pushes: the first
            // plan stays.
            return Ok(None);
        }
        if midway(why) && self.plateaued() && plan.probability() < self.settings.plateau_reliability
        {
            return Ok(Some(Stop::Plateau));
        }
        let stop = self.adopt(why, plan);
        if stop.is_none() {
            self.course.record = record;
        }
        if first && stop.is_none() && self.settings.straighten {
            // The first plan chose the target; a repair from the same start routes every
            // object straight to it.
            return Box::pin(self.replan(Why::Straighten)).await;
        }
        Ok(stop)
    }

    /// Asks the planner for the plan `why` calls for, and records it: the plan chosen from
    /// what the stream carried (see `choose_plan`).
    async fn ask(&mut self, why: Why) -> anyhow::Result<Proposal> {
        if let Some(s) = self.log.steps.last_mut() {
            s.replan = true;
        }
        let request = self.request(why);
        if let Some(b) = self.given.bar {
            b.set_message(format!(
                "planning ({why}, plan {})",
                self.log.plans.len() + 1
            ));
        }
        let t = Instant::now();
        let members = self.settings.query.portfolio;
        let streamed = stream_best(&mut self.services.planner, request, members, None).await?;
        let finished = Proposal::try_from(streamed.finished)?;
        self.log.plan_seconds += t.elapsed().as_secs_f64();
        let (plan, choice) = self.choose_plan(why, finished, streamed.improved)?;
        self.record_plan(why, &plan, choice, t);
        Ok(plan)
    }

    /// Holds `proposal` (its record at `record`) while the planner is asked again.
    fn hold(&mut self, proposal: Proposal, record: usize) {
        self.reask.held = Some(Recorded { proposal, record });
    }

    /// Records the plan `why` asked for, as chosen from its stream, asked for at `t`.
    fn record_plan(&mut self, why: Why, plan: &Proposal, choice: Choice, t: Instant) {
        let invalid = plan.status == v1::PlannerStatus::InvalidStart;
        self.log.plans.push(PlanRecord {
            after_pushes: self.pushes(),
            why: why.to_string(),
            status: plan.status.as_str_name().to_string(),
            reason: plan.reason.as_str_name().to_string(),
            pushes: plan.steps.len(),
            predicted_cost: plan.cost,
            switched_target: choice.chosen.as_ref().is_some_and(|c| c.switched),
            reliability: plan.reliability.map(|r| r.probability),
            reliability_tolerance: plan.reliability.map(|r| r.tolerance),
            candidates: choice.offered,
            peak_cost: plan.peak(self.observed_cost()),
            refused: choice.refused.map(|r| r.to_string()),
            kept_over_switch: choice.kept_over_switch,
            culprits: if invalid {
                self.judge.culprits(&self.world.observed)
            } else {
                Vec::new()
            },
            seconds: t.elapsed().as_secs_f64(),
        });
    }

    /// The plan to adopt after `why` brought `plan`, with its record's index: the plan held
    /// while it was asked again (escalated or deepened) when that one is priced lower — a
    /// longer search from a new seed can do worse — else `plan`, the last record's.
    fn held_or(&mut self, why: Why, plan: Proposal) -> Recorded {
        let now = self.observed_cost();
        match self.reask.held.take() {
            Some(held)
                if matches!(why, Why::Escalated | Why::Deepened | Why::Roomier)
                    && price(&held.proposal, now) < price(&plan, now) =>
            {
                held
            }
            _ => Recorded {
                proposal: plan,
                record: self.log.plans.len() - 1,
            },
        }
    }

    /// True when the first `plan` gains less than `DEEPEN_SHARE` of the way from the
    /// observed cost to the known minimum.
    fn shallow(&mut self, plan: &Proposal) -> bool {
        let now = self.observed_cost();
        let budget = Duration::from_millis(KNOWN_MINIMUM_MS);
        let seed = self.settings.query.seed;
        let (judge, observed) = (&self.judge, &self.world.observed);
        let known = *self
            .start
            .known_minimum
            .get_or_insert_with(|| judge.known_minimum(observed, budget, seed));
        now - known > 1e-9 && now - plan.cost < DEEPEN_SHARE * (now - known)
    }

    /// True when a repair came back so unreliable (`RunSettings::low_reliability`) that the
    /// loop asks again with more room (`RunSettings::roomier`) before it chooses.
    fn wants_room(&self, plan: &Proposal) -> bool {
        self.settings.roomier > 1.0
            && !plan.steps.is_empty()
            && plan.probability() < self.settings.low_reliability
    }

    /// The request for a plan from the observed state; after the first, a repair toward the
    /// kept target with the remaining pushes as its warm start (none when straightening), on
    /// the short repair budget unless escalated.
    fn request(&self, why: Why) -> v1::PlanRequest {
        let s = self.settings;
        let mut query = s.query.clone();
        query.seed = s.query.seed.wrapping_add(self.log.plans.len() as u64);
        let repair = !matches!(why, Why::First | Why::Deepened);
        if why == Why::Deepened {
            query.budget_ms = s.deep_budget_ms;
            query.stall_ms = s.deep_stall_ms;
        }
        if why == Why::Roomier {
            query.clearance = s.query.clearance.map(|c| c * s.roomier);
        }
        if repair {
            if why != Why::Escalated {
                query.budget_ms = s.repair_budget_ms;
                query.stall_ms = s.repair_stall_ms;
            }
            if why == Why::Straighten {
                // Straight routes are found at once or not worth waiting for.
                query.budget_ms = query.budget_ms.min(s.straighten_budget_ms);
            }
            query.target_cost = Some(self.target.cost + 0.5 * self.tolerance());
        }
        let mut request = crate::plan::request(
            self.given.scenario,
            self.given.wire_models.clone(),
            Some(&self.world.observed),
            &query,
        );
        if repair {
            request.target_poses = target_to(&self.target.poses);
            if self.settings.warm_start && why != Why::Straighten {
                request.warm_start = self
                    .course
                    .remaining
                    .iter()
                    .map(PlannedStep::to_wire)
                    .collect();
            }
        }
        request
    }
}

/// True for the replans asked for mid-run, from a state the loop could stop at.
pub(super) fn midway(why: Why) -> bool {
    matches!(
        why,
        Why::Blocked | Why::Drift | Why::PlanEnded | Why::Escalated
    )
}
