//! Constants calibrated against reality — a leaf module, so that the scene's defaults and the
//! MIT replay read the same numbers without importing each other.

/// Tip–object Coulomb friction calibrated on `data/mit-push/abs-train.json` (steel on steel).
pub const CALIBRATED_TIP_FRICTION: f64 = 0.15;
/// Object–surface Coulomb friction calibrated on `data/mit-push/abs-train.json` (steel on ABS).
pub const CALIBRATED_SURFACE_FRICTION: f64 = 0.2;
