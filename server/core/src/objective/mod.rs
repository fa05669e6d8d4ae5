//! The objective: a weighted sum of terms over object poses (Sect. III-A, Eq. 6), the abstract
//! goal the planner minimises instead of goal poses.
//!
//! Each term family lives in its own file behind the small [`Term`] trait, so a new term
//! (clearance from obstacles, keep-in-region, group-by-class) is one file and one match arm.

mod align;
mod centroid;
mod distance;
mod selector;
mod spread;

pub use align::Align;
pub use centroid::Centroid;
pub use distance::Distance;
pub use selector::{BadSelector, Selector, select};
pub use spread::Spread;

use crate::pose::Pose;
use crate::scene::Scene;
use std::f64::consts::FRAC_PI_2;

/// Within this distance (m, or rad for angles) of a kink — an object on its target, an angle
/// on a multiple of the period — gradients are those of the Huber-smoothed term, shrinking
/// linearly to zero, so that descent settles instead of chattering across the kink. Costs are
/// never smoothed.
pub const SMOOTHING: f64 = 0.005;

/// One term of the objective: a cost over the poses of the objects it selected, and its
/// gradient.
pub trait Term: Send + Sync + std::fmt::Debug {
    /// The term's (unweighted) cost at these poses, one per movable object.
    fn cost(&self, poses: &[Pose]) -> f64;
    /// Adds `scale` × ∂cost/∂(x, y, θ) of every object into `grad` (three entries per object),
    /// smoothed within [`SMOOTHING`] of kinks.
    fn add_gradient(&self, poses: &[Pose], scale: f64, grad: &mut [f64]);
    /// The objects the term selected.
    fn objects(&self) -> &[usize];
}

/// The families of terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TermKind {
    /// Eq. 1.
    Spread,
    /// Eq. 2.
    Distance,
    /// Distance of the selection's centroid to a target.
    Centroid,
    /// Eq. 3, wrapped.
    Align,
}

/// A term as a request states it, before its selectors are resolved against a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct TermSpec {
    /// The family.
    pub kind: TermKind,
    /// Selectors, united.
    pub select: Vec<Selector>,
    /// The paper's α, β, γ (Eq. 6).
    pub weight: f64,
    /// For distance and centroid; `None` means the table centre (Eq. 5).
    pub target: Option<[f64; 2]>,
    /// For align; `None` means π/2.
    pub period: Option<f64>,
}

/// Why an objective cannot be built for a scene.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ObjectiveError {
    /// A term's selectors match no movable object.
    #[error("term {term}: selectors {selectors} match no movable object")]
    EmptySelection {
        /// Index of the term.
        term: usize,
        /// The selectors, joined.
        selectors: String,
    },
    /// A spread term needs two objects to have a pair.
    #[error("term {term}: spread needs at least two selected objects, got {got}")]
    SpreadNeedsPairs {
        /// Index of the term.
        term: usize,
        /// How many were selected.
        got: usize,
    },
}

/// A term with its weight.
#[derive(Debug)]
struct Weighted {
    kind: TermKind,
    weight: f64,
    term: Box<dyn Term>,
}

/// The objective of Eq. 6: `C(q) = Σ_k w_k · term_k(q)`, minimised.
#[derive(Debug)]
pub struct Objective {
    terms: Vec<Weighted>,
}

impl Objective {
    /// Resolves each term's selectors against the scene.
    pub fn new(scene: &Scene, specs: &[TermSpec]) -> Result<Objective, ObjectiveError> {
        let terms = specs
            .iter()
            .enumerate()
            .map(|(k, spec)| build(scene, k, spec))
            .collect::<Result<_, _>>()?;
        Ok(Objective { terms })
    }

    /// `C(q)` (Eq. 6).
    pub fn cost(&self, poses: &[Pose]) -> f64 {
        self.terms
            .iter()
            .map(|t| t.weight * t.term.cost(poses))
            .sum()
    }

    /// True when objects `i` and `j` are selected by the same terms: every term is symmetric
    /// in its selection, so swapping their poses leaves the cost as it is.
    pub fn interchangeable(&self, i: usize, j: usize) -> bool {
        self.terms.iter().all(|t| {
            let objects = t.term.objects();
            objects.contains(&i) == objects.contains(&j)
        })
    }

    /// The weighted cost of each term, in request order, with its kind.
    pub fn breakdown(&self, poses: &[Pose]) -> Vec<(TermKind, f64)> {
        self.terms
            .iter()
            .map(|t| (t.kind, t.weight * t.term.cost(poses)))
            .collect()
    }

    /// ∇C(q): three entries (∂x, ∂y, ∂θ) per object, written into `grad`.
    pub fn gradient(&self, poses: &[Pose], grad: &mut [f64]) {
        grad.iter_mut().for_each(|g| *g = 0.0);
        for t in &self.terms {
            t.term.add_gradient(poses, t.weight, grad);
        }
    }
}

fn build(scene: &Scene, k: usize, spec: &TermSpec) -> Result<Weighted, ObjectiveError> {
    let objects = select(scene, &spec.select);
    if objects.is_empty() {
        let selectors = spec
            .select
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(ObjectiveError::EmptySelection { term: k, selectors });
    }
    let target = spec.target.unwrap_or_else(|| scene.table.centre());
    let term: Box<dyn Term> = match spec.kind {
        TermKind::Spread if objects.len() < 2 => {
            return Err(ObjectiveError::SpreadNeedsPairs {
                term: k,
                got: objects.len(),
            });
        }
        TermKind::Spread => Box::new(Spread { objects }),
        TermKind::Distance => Box::new(Distance { objects, target }),
        TermKind::Centroid => Box::new(Centroid { objects, target }),
        TermKind::Align => Box::new(Align {
            objects,
            period: spec.period.unwrap_or(FRAC_PI_2),
        }),
    };
    Ok(Weighted {
        kind: spec.kind,
        weight: spec.weight,
        term,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Object;
    use crate::shape::Shape;

    fn scene() -> Scene {
        let disk = |id: &str, class: &str| Object {
            id: id.into(),
            class: class.into(),
            shape: Shape::Disk { radius: 0.05 },
        };
        Scene {
            table: crate::scene::unit_table(),
            objects: vec![disk("a", "plate"), disk("b", "plate"), disk("c", "cup")],
            obstacles: vec![],
        }
    }

    fn spec(kind: TermKind, sel: &str, weight: f64) -> TermSpec {
        TermSpec {
            kind,
            select: vec![Selector::parse(sel).unwrap()],
            weight,
            target: None,
            period: None,
        }
    }

    #[test]
    fn objects_are_interchangeable_only_when_the_same_terms_select_them() {
        let by_class =
            Objective::new(&scene(), &[spec(TermKind::Spread, "class:plate", 1.0)]).unwrap();
        assert!(by_class.interchangeable(0, 1));
        assert!(!by_class.interchangeable(0, 2));
        // A term naming one plate by id tells the two apart.
        let named = Objective::new(
            &scene(),
            &[
                spec(TermKind::Spread, "class:plate", 1.0),
                spec(TermKind::Distance, "id:a", 1.0),
            ],
        )
        .unwrap();
        assert!(!named.interchangeable(0, 1));
    }

    #[test]
    fn weighted_sum_with_default_target_at_the_table_centre() {
        let o = Objective::new(
            &scene(),
            &[
                spec(TermKind::Spread, "class:plate", 1.0),
                spec(TermKind::Distance, "id:c", 4.0),
            ],
        )
        .unwrap();
        let poses = [
            Pose::new(0.1, 0.5, 0.0),
            Pose::new(0.9, 0.5, 0.0),
            Pose::new(0.5, 0.8, 0.0),
        ];
        assert!((o.cost(&poses) - (-0.8 + 4.0 * 0.3)).abs() < 1e-12);
        let b = o.breakdown(&poses);
        assert_eq!(b[0].0, TermKind::Spread);
        assert!((b[1].1 - 1.2).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let o = Objective::new(
            &scene(),
            &[
                spec(TermKind::Spread, "*", 1.0),
                spec(TermKind::Centroid, "class:plate", 2.0),
                spec(TermKind::Align, "*", 0.5),
            ],
        )
        .unwrap();
        let poses = vec![
            Pose::new(0.2, 0.3, 0.1),
            Pose::new(0.7, 0.4, 1.2),
            Pose::new(0.4, 0.9, -0.3),
        ];
        let mut g = vec![0.0; 9];
        o.gradient(&poses, &mut g);
        for k in 0..9 {
            let mut p = poses.clone();
            let h = 1e-7;
            let v = |p: &mut Vec<Pose>, d: f64| {
                let q = &mut p[k / 3];
                match k % 3 {
                    0 => q.x += d,
                    1 => q.y += d,
                    _ => q.theta += d,
                }
            };
            v(&mut p, h);
            let up = o.cost(&p);
            v(&mut p, -2.0 * h);
            let down = o.cost(&p);
            assert!(
                ((up - down) / (2.0 * h) - g[k]).abs() < 1e-5,
                "component {k}"
            );
        }
    }

    #[test]
    fn selections_that_match_nothing_are_errors() {
        let e = Objective::new(&scene(), &[spec(TermKind::Distance, "class:bowl", 1.0)]);
        assert!(matches!(
            e,
            Err(ObjectiveError::EmptySelection { term: 0, .. })
        ));
        let e = Objective::new(&scene(), &[spec(TermKind::Spread, "id:a", 1.0)]);
        assert!(matches!(
            e,
            Err(ObjectiveError::SpreadNeedsPairs { got: 1, .. })
        ));
    }
}
