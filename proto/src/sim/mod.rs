//! Validation and conversions of the `Bridge` service's messages to and from the sim's physics
//! types (`taskspace-physics`), and the one mapping of their errors into `tonic::Status`.
//!
//! Every message is destructured field by field, so that a field added to the proto fails to
//! compile here until it is handled. `scene` reads scenes, `settings` a world's settings,
//! `requests` each call's request, `replies` what the bridge sends back, `error` the errors.

use taskspace_physics as phys;

use crate::error::{bounded_id, within};

mod error;
mod replies;
mod requests;
mod scene;
mod settings;

pub use error::SimRequestError;
pub use replies::{observation_to, outcome_to, pose_to};
pub use requests::{
    ApplyPrimitive, ApplyTipPath, Capture, CreateWorld, DEFAULT_PIXEL_SIZE, Observe, ResetWorld,
    primitive_from,
};
pub use scene::{BRIDGE_RULES, check_polygon_points, pose_from, scene_from};
pub use settings::settings_from;

type Result<T> = std::result::Result<T, SimRequestError>;

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> SimRequestError {
    SimRequestError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// The range within which the bridge's f32 physics is accurate, meters: table edges, poses,
/// sizes, polygon points and tip waypoints must lie within ±this. The engine runs in
/// centimeters in f32; at 50 m from the origin a float's step is 5 µm, well below the 0.05 mm
/// its contact tolerances need (at 1 km it is 0.1 mm, and a push drifts).
pub const MAX_SIM_COORDINATE: f64 = 50.0;
/// Largest |heading| accepted, radians (an f32 angle of 100 rad is exact to 8 µrad).
pub const MAX_SIM_HEADING: f64 = 100.0;
/// Largest mass of an object, kg.
pub const MAX_MASS: f64 = 1e4;
/// Largest friction coefficient.
pub const MAX_FRICTION: f64 = 100.0;
/// Largest tip height above the table, meters.
pub const MAX_TIP_HEIGHT: f64 = 1.0;
/// Most points per polygon unless the server is configured otherwise.
pub const DEFAULT_MAX_POLYGON_POINTS: usize = 256;

/// A world id from a request: must not be empty nor longer than
/// [`MAX_ID_BYTES`](crate::error::MAX_ID_BYTES).
pub fn world_id(id: &str) -> Result<String> {
    if id.is_empty() {
        return Err(invalid("world_id", "must not be empty"));
    }
    bounded_id("world_id", id)?;
    Ok(id.to_owned())
}

/// An object id naming what to push or report: non-empty, bounded.
fn object_id_from(id: &str) -> Result<String> {
    if id.is_empty() {
        return Err(invalid("object_id", "must not be empty"));
    }
    bounded_id("object_id", id)?;
    Ok(id.to_owned())
}

/// A coordinate within the accurate range (±[`MAX_SIM_COORDINATE`]).
fn sim_coordinate(field: impl Into<String>, v: f64) -> Result<f64> {
    Ok(within(field, v, MAX_SIM_COORDINATE)?)
}

/// Re-roots a physics validation error at `prefix` (e.g. `scene.`).
fn rooted(e: phys::PhysicsError, prefix: &str) -> SimRequestError {
    match e {
        phys::PhysicsError::InvalidInput { field, reason } => {
            invalid(format!("{prefix}{field}"), reason)
        }
        other => other.into(),
    }
}
