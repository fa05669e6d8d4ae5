//! The overhead camera: observed poses with seeded Gaussian noise, and displacements in the
//! object's own frame at the start of a push (the paper's Eq. 8).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::wrap_angle;
use crate::scene::Pose2;

/// A displacement `(dx, dy, dtheta)` in the object's own frame at the start of a push (Eq. 8):
/// the domain's, computed with [`Pose2::displacement_to`].
pub use taskspace_domain::Displacement;

/// One object as the camera sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservedObject {
    /// The object's id.
    pub id: String,
    /// Observed (noisy) pose; heading wrapped into `(-pi, pi]`.
    pub pose: Pose2,
    /// `false` once the object has left the table; the pose is then where it lies.
    pub on_table: bool,
}

/// What the camera sees of the whole world at one time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Every object of the scene, in scene order (fallen ones included).
    pub objects: Vec<ObservedObject>,
    /// Simulated time since the world was built or last reset, seconds.
    pub sim_time_s: f64,
}

impl Observation {
    /// The observed object with this id.
    pub fn get(&self, id: &str) -> Option<&ObservedObject> {
        self.objects.iter().find(|o| o.id == id)
    }
}

/// An overhead camera adding independent zero-mean Gaussian noise to positions and angles,
/// reproducibly from a seed.
#[derive(Debug, Clone)]
pub struct Camera {
    position_noise: f64,
    angle_noise: f64,
    rng: ChaCha8Rng,
}

impl Camera {
    /// A camera with these standard deviations (meters, radians) and seed.
    pub fn new(position_noise: f64, angle_noise: f64, seed: u64) -> Self {
        Self {
            position_noise,
            angle_noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn standard_normal(&mut self) -> f64 {
        crate::noise::standard_normal(&mut self.rng)
    }

    /// The observed version of a true pose. Draws three samples even without noise, so that
    /// changing the noise level does not change which samples later observations get.
    pub fn observe(&mut self, truth: Pose2) -> Pose2 {
        let (nx, ny, nt) = (
            self.standard_normal(),
            self.standard_normal(),
            self.standard_normal(),
        );
        Pose2::new(
            truth.x + self.position_noise * nx,
            truth.y + self.position_noise * ny,
            wrap_angle(truth.theta + self.angle_noise * nt),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displacement_is_in_the_start_frame_and_inverts_compose() {
        let before = Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let after = Pose2::new(1.0, 1.05, std::f64::consts::FRAC_PI_2 + 0.1);
        let d = before.displacement_to(&after);
        assert!(
            (d.dx - 0.05).abs() < 1e-12 && d.dy.abs() < 1e-12 && (d.dtheta - 0.1).abs() < 1e-12
        );
        let back = before.compose(&d);
        assert!((back.x - after.x).abs() < 1e-12 && (back.y - after.y).abs() < 1e-12);
    }

    #[test]
    fn wraps_angles() {
        // The domain's one wrap, to [-π, π).
        assert!((wrap_angle(3.0 * std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-12);
        assert!((wrap_angle(std::f64::consts::TAU + 0.2) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn noise_is_seeded_and_has_the_given_spread() {
        let truth = Pose2::new(0.0, 0.0, 0.0);
        let mut a = Camera::new(0.002, 0.01, 7);
        let mut b = Camera::new(0.002, 0.01, 7);
        let mut c = Camera::new(0.002, 0.01, 8);
        let xa: Vec<Pose2> = (0..2000).map(|_| a.observe(truth)).collect();
        let xb: Vec<Pose2> = (0..2000).map(|_| b.observe(truth)).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa[0], c.observe(truth));
        let sd = (xa.iter().map(|p| p.x * p.x).sum::<f64>() / xa.len() as f64).sqrt();
        assert!((sd - 0.002).abs() < 0.0002, "{sd}");
        let sd_t = (xa.iter().map(|p| p.theta * p.theta).sum::<f64>() / xa.len() as f64).sqrt();
        assert!((sd_t - 0.01).abs() < 0.001, "{sd_t}");
        let mut quiet = Camera::new(0.0, 0.0, 1);
        assert_eq!(
            quiet.observe(Pose2::new(1.0, 2.0, 0.5)),
            Pose2::new(1.0, 2.0, 0.5)
        );
    }
}
