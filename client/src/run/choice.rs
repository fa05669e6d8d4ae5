//! Which of the plans a planner streamed the loop executes. Every improvement the stream
//! carried is a candidate, not only the last: a repair's stream often holds a plan that
//! reaches the kept target before one that switches to another near-equal arrangement.
//! Candidates outside the [`Envelope`] are refused; of the rest, the loop takes the lowest
//! [`price`] — the cost a plan is expected to leave it at, its Monte Carlo reliability
//! weighing its end against its climb — and a switch of target only when its price beats the
//! best plan toward the kept target by a margin.

use super::envelope::{Envelope, Refusal};
use super::proposal::Proposal;

/// The cost `plan` is expected to leave the loop at, from observed cost `now`: its end cost,
/// plus the climb its path makes above `now` in the share `1 − r` of executions that go wrong
/// (`r`: its reliability over N(μ, Σ) draws of Eq. 9–10), where the loop is left somewhere on
/// that climb. A plan that only descends is priced at its end cost, whatever its reliability.
pub fn price(plan: &Proposal, now: f64) -> f64 {
    let climb = plan.peak(now) - now;
    plan.cost + (1.0 - plan.probability()) * climb
}

/// A streamed plan and whether its target is another arrangement than the kept one.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The proposed plan.
    pub proposal: Proposal,
    /// True when its end is not the kept target (see `SWITCH_DISTANCE` in the episode).
    pub switched: bool,
}

/// What [`choose`] decided.
#[derive(Debug, Default)]
pub struct Choice {
    /// Candidates offered, empty ones included.
    pub offered: usize,
    /// The candidate to execute, if any was admitted.
    pub chosen: Option<Candidate>,
    /// Why the cheapest refused candidate was refused (when one was).
    pub refused: Option<Refusal>,
    /// True when a switched candidate was priced out by one toward the kept target.
    pub kept_over_switch: bool,
}

/// Chooses among `candidates` (non-empty plans): the admitted one of lowest [`price`]; within
/// `near` of that price, the most reliable, then the one with fewest pushes. A switched
/// candidate is taken over the best one toward the kept target only when it is priced more
/// than `near` below it.
pub fn choose(candidates: Vec<Candidate>, envelope: &Envelope, near: f64) -> Choice {
    let now = envelope.now;
    let offered = candidates.len();
    let mut refused: Option<(f64, Refusal)> = None;
    let mut admitted = Vec::new();
    for c in candidates
        .into_iter()
        .filter(|c| !c.proposal.steps.is_empty())
    {
        match envelope.admits(&c.proposal) {
            Ok(()) => admitted.push(c),
            Err(r) if refused.is_none_or(|(cost, _)| c.proposal.cost < cost) => {
                refused = Some((c.proposal.cost, r))
            }
            Err(_) => {}
        }
    }
    let (switched, kept): (Vec<_>, Vec<_>) = admitted.into_iter().partition(|c| c.switched);
    let best_kept = best(kept, now, near);
    let best_switch = best(switched, now, near);
    let (chosen, kept_over_switch) = match (best_kept, best_switch) {
        (Some(k), Some(s)) if price(&s.proposal, now) < price(&k.proposal, now) - near => {
            (Some(s), false)
        }
        (Some(k), Some(_)) => (Some(k), true),
        (k, s) => (k.or(s), false),
    };
    Choice {
        offered,
        chosen,
        refused: refused.map(|(_, r)| r),
        kept_over_switch,
    }
}

/// The lowest-priced candidate; within `near` of it, the most reliable, then the shortest.
fn best(candidates: Vec<Candidate>, now: f64, near: f64) -> Option<Candidate> {
    let lowest = candidates
        .iter()
        .map(|c| price(&c.proposal, now))
        .fold(f64::INFINITY, f64::min);
    candidates
        .into_iter()
        .filter(|c| price(&c.proposal, now) <= lowest + near)
        .max_by(|a, b| {
            let (ra, rb) = (a.proposal.probability(), b.proposal.probability());
            ra.total_cmp(&rb)
                .then(b.proposal.steps.len().cmp(&a.proposal.steps.len()))
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::envelope::tests::plan_through;

    fn envelope(now: f64) -> Envelope {
        Envelope {
            now,
            start: 0.52,
            allowance: 100.0,
            pushes_left: 300,
            reserve: 0,
        }
    }

    fn kept(costs: &[f64], r: f64) -> Candidate {
        Candidate {
            proposal: plan_through(costs, r),
            switched: false,
        }
    }

    fn switch(costs: &[f64], r: f64) -> Candidate {
        Candidate {
            switched: true,
            ..kept(costs, r)
        }
    }

    #[test]
    fn a_climb_is_priced_by_the_share_of_executions_it_strands() {
        let steady = plan_through(&[0.5, 0.3], 0.0);
        assert_eq!(price(&steady, 0.6), 0.3);
        let climb = plan_through(&[0.9, 0.2], 0.25);
        assert!((price(&climb, 0.6) - (0.2 + 0.75 * 0.3)).abs() < 1e-12);
    }

    #[test]
    fn a_switch_through_disorder_loses_to_repairing_toward_the_kept_target() {
        // The dense boxes: at 0.04, the kept target 0.01 by a short plain path; a switch to
        // 0.005 through 0.6 with reliability 0.
        let c = vec![kept(&[0.03, 0.01], 0.2), switch(&[0.3, 0.6, 0.005], 0.0)];
        let choice = choose(c, &envelope(0.04), 1e-3);
        let plan = choice.chosen.expect("a plan");
        assert!(!plan.switched && plan.proposal.cost == 0.01 && choice.kept_over_switch);
        // A switch that is clearly cheaper, by its path too, is taken.
        let c = vec![kept(&[0.03, 0.02], 0.9), switch(&[0.03, 0.001], 0.9)];
        let plan = choose(c, &envelope(0.04), 1e-3).chosen.expect("a plan");
        assert!(plan.switched);
        // A switch only as good as the kept target is not taken.
        let c = vec![kept(&[0.03, 0.0105], 0.9), switch(&[0.03, 0.01], 0.9)];
        assert!(!choose(c, &envelope(0.04), 1e-3).chosen.unwrap().switched);
    }

    #[test]
    fn near_equal_prices_go_to_the_more_reliable_then_the_shorter() {
        let c = vec![
            kept(&[0.3, 0.2, 0.1], 0.1),
            kept(&[0.3, 0.1005], 0.8),
            kept(&[0.2, 0.1004], 0.8),
        ];
        let plan = choose(c, &envelope(0.4), 1e-3).chosen.unwrap().proposal;
        assert_eq!((plan.steps.len(), plan.cost), (2, 0.1004));
        let c = vec![kept(&[0.3, 0.1], 0.1), kept(&[0.2, 0.15], 1.0)];
        assert_eq!(
            choose(c, &envelope(0.4), 1e-3)
                .chosen
                .unwrap()
                .proposal
                .cost,
            0.1
        );
    }

    #[test]
    fn refused_candidates_are_never_chosen_and_the_refusal_is_told() {
        let tight = Envelope {
            allowance: 0.5,
            ..envelope(0.04)
        };
        let c = vec![switch(&[0.3, 0.6, 0.005], 0.0), kept(&[], 1.0)];
        let choice = choose(c, &tight, 1e-3);
        assert!(choice.chosen.is_none());
        assert!(matches!(choice.refused, Some(Refusal::Climbs { .. })));
    }
}
