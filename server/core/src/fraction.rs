//! Pushes of a chosen length. A step may push for a fraction in (0, 1] of its primitive's full
//! length; its predicted displacement is the model's mean × fraction and its covariance ×
//! fraction ([`crate::action_model::PrimitiveModel::scaled`]). This is the 1-D search that
//! picks the fraction, shared by the planner's LAND and the closed loop's feedback.

use crate::pose::Pose;
use crate::problem::Problem;
use crate::tolerance::FRACTION_EPS;
use crate::tree::Action;

/// The fraction of `whole`'s push (its `fraction` ignored) that lowers the objective most
/// with the other objects where they are in `scratch` (see [`best_fraction`]), and the cost it
/// reaches; validity is the caller's to check. Leaves `scratch` as it found it.
pub fn best_partial(
    problem: &Problem,
    scratch: &mut [Pose],
    whole: Action,
    min: f64,
) -> (f64, f64) {
    let i = whole.object;
    let keep = scratch[i];
    let best = best_fraction(min, |f| {
        scratch[i] = problem.models[i].predict_fraction(&keep, whole.primitive, f);
        problem.objective.cost(scratch)
    });
    scratch[i] = keep;
    best
}

/// Golden-section iterations refining the best grid fraction (the bracket shrinks to 0.8 % of
/// its width).
const REFINE: usize = 10;

/// The fraction in `[min, 1]` that minimises `cost` and its cost: a grid of steps `min` (from
/// `min` to 1), then golden section in the two grid cells around the best. `cost` need not be
/// unimodal over the whole range — the grid finds the best basin, the refinement its floor.
/// `min` outside (0, 1] is read as 1: whole pushes only.
pub fn best_fraction(min: f64, mut cost: impl FnMut(f64) -> f64) -> (f64, f64) {
    if !(min > 0.0 && min < 1.0) {
        return (1.0, cost(1.0));
    }
    let mut best = (1.0, cost(1.0));
    let mut f = min;
    while f < 1.0 - FRACTION_EPS {
        let c = cost(f);
        if c < best.1 {
            best = (f, c);
        }
        f += min;
    }
    let (mut lo, mut hi) = ((best.0 - min).max(min), (best.0 + min).min(1.0));
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..REFINE {
        let a = hi - phi * (hi - lo);
        let b = lo + phi * (hi - lo);
        if cost(a) < cost(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let mid = 0.5 * (lo + hi);
    let c = cost(mid);
    if c < best.1 {
        best = (mid, c);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_floor_of_a_parabola_between_grid_points() {
        let (f, c) = best_fraction(0.1, |f| (f - 0.437) * (f - 0.437));
        assert!((f - 0.437).abs() < 2e-3 && c < 4e-6, "{f} {c}");
    }

    #[test]
    fn a_whole_push_wins_when_cost_falls_all_the_way() {
        assert_eq!(best_fraction(0.1, |f| -f).0, 1.0);
    }

    #[test]
    fn the_grid_finds_the_better_of_two_basins() {
        let cost = |f: f64| ((f - 0.25).abs() - 0.01).min((f - 0.8).abs() - 0.05);
        let (f, _) = best_fraction(0.1, cost);
        assert!((f - 0.8).abs() < 5e-3, "{f}");
    }

    #[test]
    fn whole_pushes_only_when_the_minimum_is_one() {
        let mut calls = 0;
        let (f, _) = best_fraction(1.0, |f| {
            calls += 1;
            f
        });
        assert_eq!((f, calls), (1.0, 1));
    }
}
