//! The planner's named tolerances: what "equal", "better" and "moved" mean in floating point.
//! Every comparison that needs one uses these, so a reader sees which sense is meant.

/// Costs within this of each other are equal: a smaller difference is rounding, not a better
/// plan (absolute, in objective units).
pub const COST_EPS: f64 = 1e-12;

/// The least gain that counts as progress — of the objective, or of ρ toward a target: smaller
/// gains are float noise, and counting them would let a loop spin.
pub const GAIN_EPS: f64 = 1e-9;

/// Distances at or below this — in meters, or under ρ (Eq. 11) — are zero: the object is there.
pub const LENGTH_EPS: f64 = 1e-9;

/// The floor of a push's length (m) and turn (rad) where they divide: a model of a push that
/// does not move keeps the quotient finite.
pub const MIN_STEP: f64 = 1e-9;

/// Fractions of a push within this of a whole push are whole.
pub const FRACTION_EPS: f64 = 1e-9;
