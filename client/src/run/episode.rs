//! One run of the loop: the world, the kept target, the remaining plan, and the record.

use super::choice::{Candidate, Choice, choose, price};
use super::envelope::Envelope;
use super::judge::Judge;
use super::proposal::{PlannedStep, Proposal, target_to};
use super::record::{PlanRecord, RunRecord, StepRecord, Summary};
use super::stop::{Stop, Why};
use super::{RunSettings, Services};
use crate::portfolio::stream_best;
use crate::scenario::{ModelsFile, Pose, Scenario};
use crate::sight::Eyes;
use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;
use taskspace_core::pose::wrap_angle;
use taskspace_proto::v1;

/// Most recovery pushes in one run.
const MAX_RECOVERIES: usize = 5;

/// The loop stops as stalled, plan or no plan, when this many stall windows
/// ([`RunSettings::stall_pushes`]) of pushes and [`LIVELOCK_PLANS`] plans passed without a new
/// best observed cost: long plans may climb for a while, but not through plan after plan.
const LIVELOCK_STALLS: usize = 5;

/// See [`LIVELOCK_STALLS`].
const LIVELOCK_PLANS: usize = 6;

/// A correction push must be predicted to bring its object at least this much nearer its
/// waypoint, in pushes.
const CORRECTION_GAIN: f64 = 0.1;

/// A target that moved this far (m) from the kept one is a different arrangement.
const SWITCH_DISTANCE: f64 = 0.03;

/// What to do next.
enum Next {
    Push(PlannedStep),
    Replan(Why),
    Done,
}

/// How an executed push landed.
enum Landing {
    /// Near its one-push prediction.
    AsPredicted,
    /// So far from it that the loop replans: something unmodelled happened (a collision, a
    /// slip).
    Surprise,
    /// An object was lost: the run stops.
    Stop(Stop),
}

/// The best observed cost, and the push and plan counts when it was reached.
#[derive(Clone, Copy, Debug)]
struct Best {
    /// The cost.
    cost: f64,
    /// Pushes executed when it was reached.
    at_push: usize,
    /// Plans asked for when it was reached.
    at_plan: usize,
}

/// The loop's state.
pub(super) struct Episode<'a> {
    services: &'a mut Services,
    scenario: &'a Scenario,
    models: &'a ModelsFile,
    settings: &'a RunSettings,
    bar: Option<&'a indicatif::ProgressBar>,
    wire_models: Vec<v1::ActionModel>,
    judge: Judge,
    /// How the loop reads the world: the bridge's poses or the camera.
    eyes: Eyes,
    world: String,
    /// What the camera saw last: recorded, and judged at the end.
    seen: BTreeMap<String, Pose>,
    /// What it stands for ([`Judge::estimate`]): what the loop plans and pushes from.
    observed: BTreeMap<String, Pose>,
    initial: BTreeMap<String, Pose>,
    /// What the start's observation stands for: where the retreat heads when descent cannot.
    origin: BTreeMap<String, Pose>,
    initial_cost: f64,
    /// The kept target arrangement and its predicted cost (the start, until a plan commits
    /// the loop to a target).
    target: BTreeMap<String, Pose>,
    target_cost: f64,
    /// True once a plan has committed the loop to a target.
    committed: bool,
    /// The record (index into `plans`) of the plan being executed.
    executing: usize,
    remaining: VecDeque<PlannedStep>,
    steps: Vec<StepRecord>,
    plans: Vec<PlanRecord>,
    recoveries: usize,
    /// Correction pushes spent on the current waypoint.
    corrections: usize,
    /// A plan held, with its record's index, while it is asked again — a short repair that
    /// missed the kept target (escalated), or a shallow first plan (deepened): the cheaper of
    /// the two by price is adopted.
    missed: Option<(Proposal, usize)>,
    /// First plans deepened so far ([`RunSettings::deep_tries`]).
    deepened: usize,
    /// The known minimum from the start (`Judge::known_minimum`), once asked for.
    known: Option<f64>,
    /// True while the remaining plan is a recovery push, to be executed from an invalid state.
    recovering: bool,
    /// The best observed cost so far.
    best: Best,
    /// The push count when the remaining plan ran out and polishing began.
    polish_from: Option<usize>,
    /// Pushes spent retreating after the stop.
    retreat_pushes: usize,
    plan_seconds: f64,
    execute_seconds: f64,
}

impl<'a> Episode<'a> {
    /// Creates the run's world on the bridge and observes its start.
    pub(super) async fn start(
        services: &'a mut Services,
        scenario: &'a Scenario,
        models: &'a ModelsFile,
        settings: &'a RunSettings,
        bar: Option<&'a indicatif::ProgressBar>,
    ) -> anyhow::Result<Episode<'a>> {
        let wire_models = models.to_wire("models")?;
        let mut judge = Judge::new(&crate::plan::request(
            scenario,
            wire_models.clone(),
            None,
            &settings.plan,
        ))?;
        judge.set_clearance(settings.feedback_clearance);
        let created = services
            .bridge
            .create_world(v1::CreateWorldRequest {
                scene: Some(scenario.scene(None)),
                settings: Some(settings.sim),
            })
            .await?
            .into_inner();
        let mut eyes = Eyes::new(settings.sight, &scenario.objects, settings.pixel_size);
        let seen = eyes
            .look(
                &mut services.bridge,
                &created.world_id,
                &created.observation.unwrap_or_default(),
            )
            .await?
            .poses;
        let observed = judge.estimate(&seen, settings.observation_tolerance);
        let initial_cost = judge.cost(&observed);
        Ok(Episode {
            services,
            scenario,
            models,
            settings,
            bar,
            wire_models,
            judge,
            eyes,
            world: created.world_id,
            initial: seen.clone(),
            origin: observed.clone(),
            target: observed.clone(),
            seen,
            observed,
            initial_cost,
            target_cost: initial_cost,
            committed: false,
            executing: 0,
            remaining: VecDeque::new(),
            steps: Vec::new(),
            plans: Vec::new(),
            recoveries: 0,
            corrections: 0,
            missed: None,
            deepened: 0,
            known: None,
            recovering: false,
            best: Best {
                cost: initial_cost,
                at_push: 0,
                at_plan: 0,
            },
            polish_from: None,
            retreat_pushes: 0,
            plan_seconds: 0.0,
            execute_seconds: 0.0,
        })
    }

    /// Runs until a stop; a stop the loop did not choose (a stall, a budget, no gain) that left
    /// the observed cost above the start's is followed by the retreat.
    pub(super) async fn run(&mut self) -> anyhow::Result<Stop> {
        let stop = self.run_until_stop().await?;
        if !stop.chosen() && !matches!(stop, Stop::ObjectLost(_)) {
            self.retreat().await?;
        }
        Ok(stop)
    }

    /// After a stop above the start's cost: pushes back down — closed-loop descent on the
    /// observed state, or else the push that brings the object farthest from its start pose
    /// nearest to it — until the cost is back at or under the start's, within the whole push
    /// budget (the reserve the envelope kept back is for this).
    async fn retreat(&mut self) -> anyhow::Result<()> {
        while self.judge.cost(&self.observed) > self.initial_cost
            && self.steps.len() < self.settings.push_budget
            && self.judge.valid(&self.observed)
        {
            let Some(step) = self.retreat_push() else {
                break;
            };
            self.retreat_pushes += 1;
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
        let now = self.judge.cost(&self.observed);
        let down = self.judge.descent(&self.observed);
        if let Some((push, gain)) = down.or_else(|| self.judge.shortened_descent(&self.observed)) {
            return Some(step_of(push, now - gain));
        }
        let off = |(id, start): (&String, &Pose)| {
            let off = self.judge.off_path(&self.observed, id, start);
            (off.is_finite()).then(|| (id.clone(), *start, off))
        };
        let (id, start, far) = self
            .origin
            .iter()
            .filter_map(off)
            .max_by(|a, b| a.2.total_cmp(&b.2))?;
        let (push, after) = self.judge.track(&self.observed, &id, &start)?;
        (after < far - CORRECTION_GAIN).then_some(step_of(push, now))
    }

    /// The loop proper, until a stop.
    async fn run_until_stop(&mut self) -> anyhow::Result<Stop> {
        let mut why = if self.judge.valid(&self.observed) {
            Why::First
        } else {
            Why::InvalidState
        };
        if let Some(stop) = self.replan(why).await? {
            return Ok(stop);
        }
        loop {
            // The reserve stays for the retreat.
            let budget = self.settings.push_budget - self.reserve();
            if self.steps.len() >= budget {
                return Ok(Stop::PushBudget);
            }
            // Replans that keep the cost where it is — an object that cannot follow its route,
            // repaired onto the same route again — are a livelock, not progress.
            if self.livelocked() {
                return Ok(Stop::Stalled);
            }
            if self.remaining.is_empty() {
                let from = *self.polish_from.get_or_insert(self.steps.len());
                if self.steps.len() >= from.max(self.best.at_push) + self.settings.stall_pushes {
                    return Ok(Stop::Stalled);
                }
            }
            match self.next() {
                Next::Done => return Ok(Stop::Converged),
                Next::Push(step) => {
                    // A push toward a plan's waypoint (not a recovery or a polishing push).
                    let tracked = !self.remaining.is_empty() && !self.recovering;
                    match self.execute_step(&step).await? {
                        Landing::Stop(stop) => return Ok(stop),
                        Landing::Surprise => {
                            why = Why::Drift;
                            if let Some(stop) = self.replan(why).await? {
                                return Ok(stop);
                            }
                        }
                        Landing::AsPredicted if tracked => self.correct(step),
                        Landing::AsPredicted => {}
                    }
                }
                Next::Replan(w) => {
                    why = w;
                    if let Some(stop) = self.replan(why).await? {
                        return Ok(stop);
                    }
                }
            }
        }
    }

    /// After a push toward `step`'s waypoint that left its object short of it, the same
    /// waypoint again — up to [`RunSettings::corrections`] times, while a push is predicted to
    /// bring the object nearer — so the lag of pushes that cannot quite reach their waypoints
    /// (a plate turned off its planned axes) does not pile up into a repair.
    fn correct(&mut self, step: PlannedStep) {
        let off = self
            .judge
            .off_path(&self.observed, &step.object, &step.predicted);
        let nearer = |(_, after): (_, f64)| after < off - CORRECTION_GAIN;
        if off > self.settings.on_path
            && self.corrections < self.settings.corrections
            && self.judge.valid(&self.observed)
            && self
                .judge
                .track(&self.observed, &step.object, &step.predicted)
                .is_some_and(nearer)
        {
            self.corrections += 1;
            self.remaining.push_front(step);
        } else {
            self.corrections = 0;
        }
    }

    /// True when many pushes and plans in a row have not lowered the best observed cost.
    fn livelocked(&self) -> bool {
        self.steps.len() >= self.best.at_push + LIVELOCK_STALLS * self.settings.stall_pushes
            && self.plans.len() >= self.best.at_plan + LIVELOCK_PLANS
    }

    /// The tolerance on the target's cost.
    fn tolerance(&self) -> f64 {
        (self.settings.tolerance * (self.initial_cost - self.target_cost).abs()).max(1e-3)
    }

    /// The remaining plan's next step, its push chosen by feedback: of the pushes valid from
    /// the object's *observed* pose, the one whose prediction lands nearest the step's
    /// waypoint (the world pose the plan predicted), so execution error does not compound
    /// along the plan. A repair when no push is valid or the object is too far off its path;
    /// done when the plan is used up and the observed cost is within tolerance of the target.
    fn next(&self) -> Next {
        if !self.judge.valid(&self.observed) {
            return match self.remaining.front() {
                Some(step) if self.recovering => Next::Push(step.clone()),
                _ => Next::Replan(Why::InvalidState),
            };
        }
        let Some(step) = self.remaining.front() else {
            return self.polish();
        };
        match self
            .judge
            .track(&self.observed, &step.object, &step.predicted)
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
        if !self.committed {
            // Recovery pushes mended an invalid start: now the first plan.
            return Next::Replan(Why::First);
        }
        let now = self.judge.cost(&self.observed);
        if now <= self.target_cost + self.tolerance() {
            // Done — unless the camera's own reading has two objects a hair into each other
            // (pushed into contact, read under noise): then first a short push apart, so the
            // run ends in a state valid as observed, not only as estimated.
            if !self.judge.valid(&self.seen)
                && let Some((push, cost)) = self.judge.separation(self.scenario, &self.seen)
            {
                return Next::Push(step_of(push, cost));
            }
            return Next::Done;
        }
        match self.judge.descent(&self.observed) {
            Some((push, gain)) if gain >= self.min_gain() => Next::Push(step_of(push, now - gain)),
            _ => Next::Replan(Why::PlanEnded),
        }
    }

    /// The least predicted gain worth a push or a plan.
    fn min_gain(&self) -> f64 {
        self.settings.min_gain * self.tolerance()
    }

    /// Asks for a plan from the observed state — a repair toward the kept target after the
    /// first — and makes it the remaining plan; `Some` when the loop must stop instead.
    async fn replan(&mut self, why: Why) -> anyhow::Result<Option<Stop>> {
        if self.plans.len() >= self.settings.max_plans {
            return Ok(Some(Stop::PlanLimit));
        }
        if midway(why) && self.good_enough() {
            return Ok(Some(Stop::GoodEnough));
        }
        if let Some(s) = self.steps.last_mut() {
            s.replan = true;
        }
        let request = self.request(why);
        if let Some(b) = self.bar {
            b.set_message(format!("planning ({why}, plan {})", self.plans.len() + 1));
        }
        let t = Instant::now();
        let members = self.settings.plan.portfolio;
        let streamed = stream_best(&mut self.services.planner, request, members, None).await?;
        let finished = Proposal::try_from(streamed.finished)?;
        self.plan_seconds += t.elapsed().as_secs_f64();
        let (plan, choice) = self.choose_plan(why, finished, streamed.improved)?;
        self.record_plan(why, &plan, choice, t);
        if plan.status == v1::PlannerStatus::InvalidStart {
            self.executing = self.plans.len() - 1;
            return Ok(self.recover());
        }
        let short = midway(why) && why != Why::Escalated;
        if short && !self.reaches_target(&plan) && self.settings.escalate {
            self.missed = Some((plan, self.plans.len() - 1));
            return Box::pin(self.replan(Why::Escalated)).await;
        }
        let (plan, index) = self.held_or(why, plan);
        let first = matches!(why, Why::First | Why::Deepened);
        if first && self.deepened < self.settings.deep_tries && self.shallow(&plan) {
            self.deepened += 1;
            self.missed = Some((plan, index));
            return Box::pin(self.replan(Why::Deepened)).await;
        }
        if midway(why) && self.wants_room(&plan) {
            self.missed = Some((plan, index));
            return Box::pin(self.replan(Why::Roomier)).await;
        }
        if why == Why::Straighten
            && (!self.reaches_target(&plan) || plan.steps.len() >= self.remaining.len())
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
            self.executing = index;
        }
        if first && stop.is_none() && self.settings.straighten {
            // The first plan chose the target; a repair from the same start routes every
            // object straight to it.
            return Box::pin(self.replan(Why::Straighten)).await;
        }
        Ok(stop)
    }

    /// Records the plan `why` asked for, as chosen from its stream, asked for at `t`.
    fn record_plan(&mut self, why: Why, plan: &Proposal, choice: Choice, t: Instant) {
        let invalid = plan.status == v1::PlannerStatus::InvalidStart;
        self.plans.push(PlanRecord {
            after_pushes: self.steps.len(),
            why: why.to_string(),
            status: plan.status.as_str_name().to_string(),
            reason: plan.reason.as_str_name().to_string(),
            pushes: plan.steps.len(),
            predicted_cost: plan.cost,
            switched_target: choice.chosen.as_ref().is_some_and(|c| c.switched),
            reliability: plan.reliability.map(|r| r.probability),
            reliability_tolerance: plan.reliability.map(|r| r.tolerance),
            candidates: choice.offered,
            peak_cost: plan.peak(self.judge.cost(&self.observed)),
            refused: choice.refused.map(|r| r.to_string()),
            kept_over_switch: choice.kept_over_switch,
            culprits: if invalid {
                self.judge.culprits(&self.observed)
            } else {
                Vec::new()
            },
            seconds: t.elapsed().as_secs_f64(),
        });
    }

    /// The plan to adopt after `why` brought `plan`, with its record's index: the plan held
    /// while it was asked again (escalated or deepened) when that one is priced lower — a
    /// longer search from a new seed can do worse — else `plan`, the last record's.
    fn held_or(&mut self, why: Why, plan: Proposal) -> (Proposal, usize) {
        let now = self.judge.cost(&self.observed);
        match self.missed.take() {
            Some((held, at))
                if matches!(why, Why::Escalated | Why::Deepened | Why::Roomier)
                    && price(&held, now) < price(&plan, now) =>
            {
                (held, at)
            }
            _ => (plan, self.plans.len() - 1),
        }
    }

    /// The plan to execute of those the stream carried (see [`choose`]): the final plan with
    /// the chosen steps, or with none when every candidate fell outside the envelope.
    fn choose_plan(
        &self,
        why: Why,
        finished: Proposal,
        improved: Vec<v1::Plan>,
    ) -> anyhow::Result<(Proposal, Choice)> {
        if finished.status == v1::PlannerStatus::InvalidStart {
            return Ok((finished, Choice::default()));
        }
        let mut plans = improved
            .into_iter()
            .map(Proposal::from_wire)
            .collect::<anyhow::Result<Vec<_>>>()?;
        plans.push(finished.clone());
        let kept = why != Why::First && self.committed;
        let candidates = plans.into_iter().map(|proposal| Candidate {
            switched: kept && self.judge.distance(&proposal.target, &self.target) > SWITCH_DISTANCE,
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
            now: self.judge.cost(&self.observed),
            start: self.initial_cost,
            allowance: self.settings.envelope,
            pushes_left: self.settings.push_budget.saturating_sub(self.steps.len()),
            reserve: self.reserve(),
        }
    }

    /// The pushes kept back for the retreat: [`RunSettings::reserve`], at most a quarter of
    /// the budget.
    fn reserve(&self) -> usize {
        self.settings.reserve.min(self.settings.push_budget / 4)
    }

    /// Share of the gap from the start's cost to the best known minimum — the kept target's
    /// cost, or the known minimum (`Judge::known_minimum`) where that is lower — that the
    /// observed state closed (1 when neither is cheaper than the start).
    fn gap_closed(&self) -> f64 {
        let best = self
            .known
            .map_or(self.target_cost, |k| k.min(self.target_cost));
        let gap = self.initial_cost - best;
        if gap <= 0.0 {
            return 1.0;
        }
        (self.initial_cost - self.judge.cost(&self.observed)) / gap
    }

    /// True when the observed state, valid as estimated and as seen, closed the user's share
    /// of the gap ([`RunSettings::good_enough`]).
    fn good_enough(&self) -> bool {
        self.committed
            && self.judge.valid(&self.observed)
            && self.judge.valid(&self.seen)
            && self.gap_closed() >= self.settings.good_enough
    }

    /// True when the observed cost has been within tolerance of its best for
    /// [`RunSettings::plateau_pushes`] pushes without a new best.
    fn plateaued(&self) -> bool {
        self.steps.len() >= self.best.at_push + self.settings.plateau_pushes
            && self.judge.cost(&self.observed) <= self.best.cost + self.tolerance()
    }

    /// True when the first `plan` gains less than [`super::DEEPEN_SHARE`] of the way from the
    /// observed cost to the known minimum.
    fn shallow(&mut self, plan: &Proposal) -> bool {
        let now = self.judge.cost(&self.observed);
        let budget = std::time::Duration::from_millis(super::KNOWN_MINIMUM_MS);
        let seed = self.settings.plan.seed;
        let observed = &self.observed;
        let judge = &self.judge;
        let known = *self
            .known
            .get_or_insert_with(|| judge.known_minimum(observed, budget, seed));
        now - known > 1e-9 && now - plan.cost < super::DEEPEN_SHARE * (now - known)
    }

    /// True when a repair came back so unreliable ([`RunSettings::low_reliability`]) that the
    /// loop asks again with more room ([`RunSettings::roomier`]) before it chooses.
    fn wants_room(&self, plan: &Proposal) -> bool {
        self.settings.roomier > 1.0
            && !plan.steps.is_empty()
            && plan.probability() < self.settings.low_reliability
    }

    /// True when `plan` is predicted to end within tolerance of the kept target's cost.
    fn reaches_target(&self, plan: &Proposal) -> bool {
        plan.cost <= self.target_cost + self.tolerance()
    }

    /// The request for a plan from the observed state; after the first, a repair toward the
    /// kept target with the remaining pushes as its warm start (none when straightening), on
    /// the short repair budget unless escalated.
    fn request(&self, why: Why) -> v1::PlanRequest {
        let s = self.settings;
        let mut settings = s.plan.clone();
        settings.seed = s.plan.seed.wrapping_add(self.plans.len() as u64);
        let repair = !matches!(why, Why::First | Why::Deepened);
        if why == Why::Deepened {
            settings.budget_ms = s.deep_budget_ms;
            settings.stall_ms = s.deep_stall_ms;
        }
        if why == Why::Roomier {
            settings.clearance = s.plan.clearance.map(|c| c * s.roomier);
        }
        if repair {
            if why != Why::Escalated {
                settings.budget_ms = s.repair_budget_ms;
                settings.stall_ms = s.repair_stall_ms;
            }
            if why == Why::Straighten {
                // Straight routes are found at once or not worth waiting for.
                settings.budget_ms = settings.budget_ms.min(s.straighten_budget_ms);
            }
            settings.target_cost = Some(self.target_cost + 0.5 * self.tolerance());
        }
        let mut request = crate::plan::request(
            self.scenario,
            self.wire_models.clone(),
            Some(&self.observed),
            &settings,
        );
        if repair {
            request.target_poses = target_to(&self.target);
            if self.settings.warm_start && why != Why::Straighten {
                request.warm_start = self.remaining.iter().map(PlannedStep::to_wire).collect();
            }
        }
        request
    }

    /// Makes `plan` the remaining plan, keeping the target unless the plan is cheaper (a plan
    /// that misses the target does not move it); `Some` when no plan is expected to gain enough
    /// (its price, not only its end cost, must lie below the observed cost by the least gain).
    fn adopt(&mut self, why: Why, plan: Proposal) -> Option<Stop> {
        let now = self.judge.cost(&self.observed);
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
            return Some(if now <= self.target_cost + self.tolerance() {
                Stop::Converged
            } else {
                Stop::NoGain
            });
        }
        // A repair that misses the kept target is executed — it lowers the cost — but the
        // target stays, and the next repair aims at it again from wherever this one left the
        // objects: settling for the missed plan's end committed a tset6 run to −3.28 where the
        // kept target was −4.14, one start in fourteen.
        if matches!(why, Why::First | Why::Deepened) || plan.cost < self.target_cost {
            self.target = plan.target.clone();
            self.target_cost = plan.cost;
        }
        self.committed = true;
        self.corrections = 0;
        self.remaining = plan.steps.into();
        self.recovering = false;
        self.polish_from = None;
        None
    }

    /// After an invalid start: the cheapest push predicted to mend the observed state, ahead of
    /// the rest of the plan.
    fn recover(&mut self) -> Option<Stop> {
        if self.recoveries >= MAX_RECOVERIES {
            return Some(Stop::Stuck);
        }
        let Some((object, primitive)) = self.judge.recovery_push(self.scenario, &self.observed)
        else {
            return Some(Stop::Stuck);
        };
        self.recoveries += 1;
        self.recovering = true;
        self.corrections = 0;
        let predicted = self
            .judge
            .predict(&self.observed, &object, primitive, 1.0)?;
        let cost = self.judge.cost(&self.observed);
        // The recovery push goes before what is left of the plan, which feedback then resumes.
        self.remaining.push_front(PlannedStep {
            object,
            primitive,
            predicted,
            cost,
            fraction: 1.0,
        });
        None
    }

    /// Applies one push on the bridge, observes, and records it: apply → observe → evaluate →
    /// record. Returns how it landed: as predicted, so far from its one-push prediction that
    /// the loop should replan, or with an object lost.
    async fn execute_step(&mut self, step: &PlannedStep) -> anyhow::Result<Landing> {
        self.remaining.pop_front();
        self.recovering = false;
        let predicted = self
            .judge
            .predict(&self.observed, &step.object, step.primitive, step.fraction)
            .unwrap_or(step.predicted);
        let observation = match self.apply(step).await? {
            Ok(observation) => observation,
            Err(lost) => return Ok(Landing::Stop(lost)),
        };
        let lost = self.look_after(step, predicted, &observation).await?;
        let (drift, turn_error) =
            self.observed
                .get(&step.object)
                .map_or((f64::INFINITY, f64::INFINITY), |o| {
                    (
                        (o.x - predicted.x).hypot(o.y - predicted.y),
                        wrap_angle(o.theta - predicted.theta).abs(),
                    )
                });
        let observed_cost = self.judge.cost(&self.observed);
        if observed_cost < self.best.cost - self.min_gain() {
            self.best = Best {
                cost: observed_cost,
                at_push: self.steps.len() + 1,
                at_plan: self.plans.len(),
            };
        }
        self.steps.push(StepRecord {
            plan: self.executing,
            object: step.object.clone(),
            primitive: step.primitive.name().to_string(),
            fraction: step.fraction,
            predicted,
            planned_cost: step.cost,
            observed: self.seen.clone(),
            observed_cost,
            drift,
            turn_error,
            replan: false,
            correction: self.corrections > 0,
        });
        self.show(observed_cost, drift);
        if let Some(lost) = lost {
            return Ok(Landing::Stop(Stop::ObjectLost(format!(
                "{lost} left the table"
            ))));
        }
        let surprise =
            drift > self.settings.drift_position || turn_error > self.settings.drift_angle;
        Ok(if surprise {
            Landing::Surprise
        } else {
            Landing::AsPredicted
        })
    }

    /// Applies `step` on the bridge (its time counted as execution): the observation after
    /// it, or the stop when the bridge refuses it because an object is lost.
    async fn apply(&mut self, step: &PlannedStep) -> anyhow::Result<Result<v1::Observation, Stop>> {
        let t = Instant::now();
        let applied = self
            .services
            .bridge
            .apply_primitive(v1::ApplyPrimitiveRequest {
                world_id: self.world.clone(),
                object_id: step.object.clone(),
                primitive: taskspace_proto::models::primitive_to(step.primitive) as i32,
                distance: (step.fraction < 1.0).then(|| step.fraction * self.push_distance()),
            })
            .await;
        self.execute_seconds += t.elapsed().as_secs_f64();
        match applied {
            Ok(o) => Ok(Ok(o.into_inner().observation.unwrap_or_default())),
            Err(status) if status.code() == tonic::Code::FailedPrecondition => {
                Ok(Err(Stop::ObjectLost(status.message().to_string())))
            }
            Err(status) => Err(status.into()),
        }
    }

    /// Reads the world after `step` (predicted to leave its object at `predicted`) from
    /// `observation`: what was seen, and the estimate the loop plans from; the object that
    /// left the table, if one did.
    async fn look_after(
        &mut self,
        step: &PlannedStep,
        predicted: Pose,
        observation: &v1::Observation,
    ) -> anyhow::Result<Option<String>> {
        let look = self
            .eyes
            .look(&mut self.services.bridge, &self.world, observation)
            .await?;
        self.seen = look.poses;
        if look.ambiguous.contains(&step.object) {
            // The camera could not read the pushed object: where the push was predicted to
            // leave it stands in for where it was last seen.
            self.seen.insert(step.object.clone(), predicted);
            self.eyes.assume(&step.object, predicted);
        }
        self.observed = self
            .judge
            .estimate(&self.seen, self.settings.observation_tolerance);
        Ok(look.lost)
    }

    /// The full length of a push on the bridge (m): what the models were learned with.
    fn push_distance(&self) -> f64 {
        self.settings
            .sim
            .push_distance
            .unwrap_or(super::DEFAULT_PUSH_DISTANCE)
    }

    fn show(&self, cost: f64, drift: f64) {
        if let Some(b) = self.bar {
            b.set_message(format!(
                "push {} of plan {}: cost {cost:.4} (target {:.4}), drift {:.1} mm",
                self.steps.len(),
                self.plans.len(),
                self.target_cost,
                drift * 1e3
            ));
        }
    }

    /// Closes the world and assembles the record; the final state is judged by the planner's
    /// `Evaluate`, independently of the loop's own judge.
    pub(super) async fn finish(self, stop: Stop, learn: (usize, f64)) -> anyhow::Result<RunRecord> {
        let end = self
            .services
            .planner
            .evaluate(v1::EvaluateRequest {
                scene: Some(self.scenario.scene(Some(&self.seen))),
                objective: Some(self.scenario.objective()),
            })
            .await?
            .into_inner();
        let truth = crate::sight::true_poses(&mut self.services.bridge, &self.world).await?;
        let true_end = match &truth {
            Some(poses) => Some(
                self.services
                    .planner
                    .evaluate(v1::EvaluateRequest {
                        scene: Some(self.scenario.scene(Some(poses))),
                        objective: Some(self.scenario.objective()),
                    })
                    .await?
                    .into_inner(),
            ),
            None => None,
        };
        let _ = self
            .services
            .bridge
            .close_world(v1::CloseWorldRequest {
                world_id: self.world.clone(),
            })
            .await;
        let summary = Summary {
            scenario: self.scenario.name.clone(),
            pushes: self.steps.len(),
            replans: self.plans.len().saturating_sub(1),
            corrections: self.steps.iter().filter(|s| s.correction).count(),
            initial_cost: self.initial_cost,
            final_cost: end.cost,
            target_cost: self.target_cost,
            final_valid: end.valid,
            learn_pushes: learn.0,
            learn_seconds: learn.1,
            plan_seconds: self.plan_seconds,
            execute_seconds: self.execute_seconds,
            stop: stop.to_string(),
            stop_rule: stop.rule().to_string(),
            retreat_pushes: self.retreat_pushes,
            true_final_cost: true_end.as_ref().map(|e| e.cost),
            true_final_valid: true_end.as_ref().map(|e| e.valid),
        };
        let camera =
            (self.eyes.sight() == crate::sight::Sight::Camera).then(|| self.eyes.tally().clone());
        Ok(RunRecord {
            summary,
            initial_observed_poses: self.initial,
            final_observed_poses: self.seen,
            target_poses: self.target,
            steps: self.steps,
            plans: self.plans,
            models: self.models.clone(),
            final_true_poses: truth,
            camera,
            snapshot: self.eyes.last().cloned(),
        })
    }
}

/// A push the judge proposed, as a step of the remaining plan predicted to leave the cost
/// at `cost`.
fn step_of(push: super::judge::Push, cost: f64) -> PlannedStep {
    PlannedStep {
        object: push.object,
        primitive: push.primitive,
        predicted: push.predicted,
        cost,
        fraction: push.fraction,
    }
}

/// True for the replans asked for mid-run, from a state the loop could stop at.
fn midway(why: Why) -> bool {
    matches!(
        why,
        Why::Blocked | Why::Drift | Why::PlanEnded | Why::Escalated
    )
}
