//! Action models: how an object responds to each primitive (Sect. III-B).

use crate::pose::{Displacement, Pose, wrap_angle};
use crate::primitive::Primitive;
use crate::tolerance::MIN_STEP;

/// The Gaussian over one primitive's displacement in the object's own frame (Eq. 8–10).
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveModel {
    /// Mean displacement μ (Eq. 9).
    pub mean: Displacement,
    /// Covariance Σ of (dx, dy, dθ), row-major (Eq. 10).
    pub covariance: [[f64; 3]; 3],
    /// Pushes the model was learned from (0 when given rather than learned).
    pub samples: u64,
}

impl PrimitiveModel {
    /// The Gaussian of a push of `fraction` of the full length: mean × fraction, covariance ×
    /// fraction. The contract a client replays a fractional step by: displacement grows with
    /// the tip's travel, and its spread like a sum of independent pieces.
    pub fn scaled(&self, fraction: f64) -> PrimitiveModel {
        let mut covariance = self.covariance;
        for row in &mut covariance {
            for v in row {
                *v *= fraction;
            }
        }
        PrimitiveModel {
            mean: Displacement {
                dx: self.mean.dx * fraction,
                dy: self.mean.dy * fraction,
                dtheta: self.mean.dtheta * fraction,
            },
            covariance,
            samples: self.samples,
        }
    }
}

/// How one object responds to each of the six primitives: the planner's forward simulator.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionModel {
    primitives: [PrimitiveModel; 6],
}

impl ActionModel {
    /// A model from one Gaussian per primitive, in [`Primitive::ALL`] order.
    pub fn new(primitives: [PrimitiveModel; 6]) -> Self {
        Self { primitives }
    }

    /// The Gaussian of one primitive.
    pub fn primitive(&self, p: Primitive) -> &PrimitiveModel {
        &self.primitives[p.index()]
    }

    /// The predicted pose after applying `p` at `pose`: `pose ∘ μ(p)` (Eq. 7).
    pub fn predict(&self, pose: &Pose, p: Primitive) -> Pose {
        pose.compose(&self.primitives[p.index()].mean)
    }

    /// The predicted pose after each whole primitive at `pose`, indexed as
    /// [`Primitive::ALL`] (Eq. 7 six times, the pose's rotation computed once).
    pub fn predict_all(&self, pose: &Pose) -> [Pose; 6] {
        let (s, c) = pose.theta.sin_cos();
        std::array::from_fn(|k| {
            let d = &self.primitives[Primitive::ALL[k].index()].mean;
            Pose {
                x: pose.x + c * d.dx - s * d.dy,
                y: pose.y + s * d.dx + c * d.dy,
                theta: pose.theta + d.dtheta,
            }
        })
    }

    /// The predicted pose after a push of `fraction` of `p`'s full length at `pose`:
    /// `pose ∘ (fraction · μ(p))` (Eq. 7 for a shorter push).
    pub fn predict_fraction(&self, pose: &Pose, p: Primitive, fraction: f64) -> Pose {
        let m = &self.primitives[p.index()].mean;
        pose.compose(&Displacement {
            dx: m.dx * fraction,
            dy: m.dy * fraction,
            dtheta: m.dtheta * fraction,
        })
    }

    /// The largest translation one push causes, over the primitives (m).
    pub fn max_translation(&self) -> f64 {
        self.primitives
            .iter()
            .map(|m| m.mean.dx.hypot(m.mean.dy))
            .fold(0.0, f64::max)
    }

    /// The largest turn one push causes, over the primitives (rad).
    pub fn max_turn(&self) -> f64 {
        self.primitives
            .iter()
            .map(|m| m.mean.dtheta.abs())
            .fold(0.0, f64::max)
    }

    /// The straight-line lower bound on pushes from `a` to `b`: the larger of the distance over
    /// the longest push and the net turn over the largest turn.
    pub fn straight_line_pushes(&self, a: &Pose, b: &Pose) -> f64 {
        let moves = a.distance(b) / self.max_translation().max(MIN_STEP);
        let turns = wrap_angle(b.theta - a.theta).abs() / self.max_turn().max(MIN_STEP);
        moves.max(turns)
    }
}

/// Models for the core's unit tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;

    /// A mirror-symmetric model: ±`push` along x, ±`side` along y, and turns of ±`turn` that
    /// shift the object ±`shift` along y.
    pub(crate) fn model(push: f64, side: f64, shift: f64, turn: f64) -> ActionModel {
        let m = |dx, dy, dtheta| PrimitiveModel {
            mean: Displacement { dx, dy, dtheta },
            covariance: [[0.0; 3]; 3],
            samples: 0,
        };
        ActionModel::new([
            m(push, 0.0, 0.0),
            m(-push, 0.0, 0.0),
            m(0.0, side, 0.0),
            m(0.0, -side, 0.0),
            m(0.0, shift, turn),
            m(0.0, -shift, -turn),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn model() -> ActionModel {
        fixtures::model(0.04, 0.03, 0.02, 0.14)
    }

    #[test]
    fn prediction_is_the_mean_in_the_object_frame() {
        let p = model().predict(&Pose::new(0.5, 0.5, FRAC_PI_2), Primitive::PushPosX);
        assert!((p.x - 0.5).abs() < 1e-12 && (p.y - 0.54).abs() < 1e-12);
        let r = model().predict(&Pose::new(0.5, 0.5, 0.0), Primitive::RotNeg);
        assert!((r.y - 0.48).abs() < 1e-12 && (r.theta + 0.14).abs() < 1e-12);
    }

    #[test]
    fn predicting_all_six_is_predicting_each() {
        let m = ActionModel::new(std::array::from_fn(|k| PrimitiveModel {
            mean: Displacement {
                dx: 0.01 * k as f64,
                dy: -0.02 + 0.005 * k as f64,
                dtheta: 0.1 * k as f64 - 0.2,
            },
            covariance: [[0.0; 3]; 3],
            samples: 0,
        }));
        let at = Pose::new(0.3, 0.4, 2.5);
        for (p, got) in Primitive::ALL.iter().zip(m.predict_all(&at)) {
            let want = m.predict(&at, *p);
            assert!(
                (got.x - want.x).abs() + (got.y - want.y).abs() < 1e-15,
                "{p:?}"
            );
            assert_eq!(got.theta, want.theta);
        }
    }

    #[test]
    fn a_fractional_push_scales_mean_and_covariance() {
        let mut m = model().primitive(Primitive::RotPos).clone();
        m.covariance[0][0] = 4e-6;
        let half = m.scaled(0.5);
        assert!((half.mean.dy - 0.01).abs() < 1e-12 && (half.mean.dtheta - 0.07).abs() < 1e-12);
        assert!((half.covariance[0][0] - 2e-6).abs() < 1e-18);
        let p = model().predict_fraction(&Pose::new(0.0, 0.0, 0.0), Primitive::PushPosX, 0.25);
        assert!((p.x - 0.01).abs() < 1e-12 && p.y.abs() < 1e-12);
    }

    #[test]
    fn extremes_over_primitives() {
        assert!((model().max_translation() - 0.04).abs() < 1e-12);
        assert!((model().max_turn() - 0.14).abs() < 1e-12);
    }
}
