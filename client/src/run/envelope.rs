//! The loop's promise on cost, checked before it adopts a plan: the plan's path may climb
//! above the observed cost only by an allowance that the plan's own gain, or half the progress
//! already made, pays for (a detour round a blocker), and a path that climbs above the start's cost is begun only when the pushes left
//! can finish it — so a loop that has to stop is never left mid-transit above where it began.
//! What a stop mid-plan leaves behind is the plan's peak ([`Proposal::peak`]); the retreat
//! (`Episode::retreat`) spends the reserve when execution still leaves the loop above its start.

use super::proposal::Proposal;
use std::fmt;

/// Pushes the loop executes per planned push, corrections included: plans are begun only when
/// this many times their length fits in what is left of the budget.
pub const EXECUTION_OVERHEAD: f64 = 1.25;

/// How much of a plan's path the loop accepts, from where it stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    /// The observed cost now.
    pub now: f64,
    /// The start's observed cost: the loop means never to end above it.
    pub start: f64,
    /// How far above `now` a plan's path may climb, as a share of the larger of the gain the
    /// plan promises (`now − plan.cost`) and half the progress made (`(start − now) / 2`): at
    /// 1, a first plan that gains 0.2 may pass through `now + 0.2`, and a repair that gains
    /// little, late in a run, may give back up to half of what the run has gained.
    pub allowance: f64,
    /// Pushes left in the run's budget.
    pub pushes_left: usize,
    /// Pushes kept back for the retreat, never planned into.
    pub reserve: usize,
}

/// Why a plan falls outside the envelope.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Refusal {
    /// Its path climbs to `peak`, above the cap its gain pays for.
    Climbs {
        /// The highest predicted cost on the path.
        peak: f64,
        /// The most the envelope admits.
        cap: f64,
    },
    /// Its path climbs above the start's cost and the pushes left cannot finish it.
    TooLong {
        /// The pushes it is expected to take ([`EXECUTION_OVERHEAD`] × its length).
        needs: usize,
        /// The pushes left, less the reserve.
        left: usize,
    },
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Climbs { peak, cap } => {
                write!(f, "its path climbs to {peak:.4}, above the cap {cap:.4}")
            }
            Refusal::TooLong { needs, left } => write!(
                f,
                "it climbs above the start's cost and needs {needs} pushes, {left} are left"
            ),
        }
    }
}

impl Envelope {
    /// The highest cost `plan`'s path may reach: `now` plus the allowance on the larger of its
    /// gain and half the progress made.
    pub fn cap(&self, plan: &Proposal) -> f64 {
        let gain = (self.now - plan.cost).max(0.0);
        let progress = (self.start - self.now).max(0.0);
        self.now + self.allowance * gain.max(0.5 * progress)
    }

    /// Whether the loop may begin `plan` from here.
    pub fn admits(&self, plan: &Proposal) -> Result<(), Refusal> {
        let peak = plan.peak(self.now);
        let cap = self.cap(plan);
        if peak > cap + 1e-12 {
            return Err(Refusal::Climbs { peak, cap });
        }
        let needs = (plan.steps.len() as f64 * EXECUTION_OVERHEAD).ceil() as usize;
        let left = self.pushes_left.saturating_sub(self.reserve);
        if peak > self.start && needs > left {
            return Err(Refusal::TooLong { needs, left });
        }
        Ok(())
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::run::proposal::PlannedStep;
    use crate::scenario::Pose;
    use taskspace_core::Primitive;
    use taskspace_proto::v1;

    /// A plan whose steps are predicted to pass through `costs`, ending at the last, with
    /// reliability `r`.
    pub(crate) fn plan_through(costs: &[f64], r: f64) -> Proposal {
        let step = |&cost: &f64| PlannedStep {
            object: "a".into(),
            primitive: Primitive::PushPosX,
            predicted: Pose::default(),
            cost,
            fraction: 1.0,
        };
        Proposal {
            status: v1::PlannerStatus::ApproximateSolution,
            reason: v1::StopReason::Unspecified,
            steps: costs.iter().map(step).collect(),
            cost: *costs.last().unwrap_or(&0.0),
            target: Default::default(),
            reliability: Some(v1::Reliability {
                probability: r,
                tolerance: 0.01,
                samples: 64,
            }),
            seconds: 0.0,
        }
    }

    fn envelope(now: f64, start: f64, pushes_left: usize) -> Envelope {
        Envelope {
            now,
            start,
            allowance: 0.5,
            pushes_left,
            reserve: 10,
        }
    }

    #[test]
    fn a_detour_is_admitted_only_as_far_as_its_gain_pays_for() {
        let e = envelope(1.0, 1.0, 400);
        // Gains 0.8: may pass through 1.0 + 0.4.
        assert_eq!(e.admits(&plan_through(&[1.3, 1.39, 0.5, 0.2], 0.0)), Ok(()));
        let refused = e.admits(&plan_through(&[1.3, 1.45, 0.5, 0.2], 1.0));
        assert!(matches!(refused, Err(Refusal::Climbs { peak, .. }) if peak == 1.45));
        // The dense boxes' switch: from 0.04 through 0.6 to gain 0.035.
        let e = envelope(0.04, 0.52, 300);
        let switch = plan_through(&[0.3, 0.6, 0.1, 0.005], 0.0);
        assert!(matches!(e.admits(&switch), Err(Refusal::Climbs { .. })));
        // A plan that only descends is always inside.
        assert_eq!(e.admits(&plan_through(&[0.03, 0.01], 0.0)), Ok(()));
    }

    #[test]
    fn late_in_a_run_a_detour_may_give_back_half_the_progress() {
        // From 0.07 the run came down to 0.02; a repair gaining 0.0055 may pass 0.02 + 0.025.
        let e = Envelope {
            allowance: 1.0,
            ..envelope(0.02, 0.07, 300)
        };
        assert_eq!(e.admits(&plan_through(&[0.04, 0.0145], 0.0)), Ok(()));
        let too_high = e.admits(&plan_through(&[0.046, 0.0145], 0.0));
        assert!(
            matches!(too_high, Err(Refusal::Climbs { cap, .. }) if (cap - 0.045).abs() < 1e-12)
        );
    }

    #[test]
    fn a_transit_above_the_start_is_begun_only_when_the_pushes_left_finish_it() {
        // 20 steps need 25 pushes; 34 left less a reserve of 10 is 24.
        let climbs = plan_through(&[[1.1; 19].as_slice(), &[0.1]].concat(), 1.0);
        let e = envelope(1.0, 1.0, 34);
        assert_eq!(
            e.admits(&climbs),
            Err(Refusal::TooLong {
                needs: 25,
                left: 24
            })
        );
        assert_eq!(envelope(1.0, 1.0, 35).admits(&climbs), Ok(()));
        // The same length below the start's cost: stopping mid-way leaves the loop no worse.
        let below = plan_through(&[[0.9; 19].as_slice(), &[0.1]].concat(), 1.0);
        assert_eq!(e.admits(&below), Ok(()));
        // A climb above `now` that stays under the start's cost is not a transit above it.
        let e = Envelope {
            now: 0.5,
            ..envelope(0.5, 1.0, 12)
        };
        assert_eq!(e.admits(&plan_through(&[0.6, 0.1], 1.0)), Ok(()));
    }
}
