//! Engine units: the world is given in meters, the engine runs in centimeters.

use rapier3d::prelude::*;

/// Simulation length units per meter. The engine runs in centimeters: parry's GJK uses
/// absolute tolerances that, in meters, misjudge points within a few millimeters of thin convex
/// prisms (a 13 mm thick steel plate) as inside them; in centimeters they are exact to 0.05 mm.
pub(super) const SCALE: f64 = 100.0;

/// A length in meters as engine units.
pub(super) fn len(x: f64) -> Real {
    (x * SCALE) as Real
}

/// A point in meters as an engine vector.
pub(super) fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(len(x), len(y), len(z))
}

/// A rotation vector (axis times angle, radians) — not scaled.
pub(super) fn rot(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as Real, y as Real, z as Real)
}
