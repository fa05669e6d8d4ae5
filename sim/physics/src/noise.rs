//! The camera's randomness: standard normal samples from a seeded stream, for the noise on
//! observed poses (`observe.rs`) and on the picture's pixels (`render.rs`).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One standard normal sample (Box–Muller).
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
