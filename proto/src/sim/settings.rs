//! A world's settings from the wire: the robot's pusher, the camera's noise and light, the
//! frictions; absent ones take the physics' defaults.

use taskspace_physics as phys;

use super::{MAX_FRICTION, Result, invalid, rooted};
use crate::error::{non_negative, positive, within};
use crate::v1;

/// World settings from the wire (absent: all defaults), validated (paths `settings.…`).
pub fn settings_from(msg: Option<&v1::SimSettings>) -> Result<phys::WorldSettings> {
    let d = phys::WorldSettings::default();
    let Some(v1::SimSettings {
        pusher_radius,
        push_distance,
        push_speed,
        position_noise,
        angle_noise,
        seed,
        tip_friction,
        object_friction,
        camera,
    }) = msg
    else {
        return Ok(d);
    };
    let s = phys::WorldSettings {
        pusher_radius: match pusher_radius {
            Some(v) => positive("settings.pusher_radius", *v)?,
            None => d.pusher_radius,
        },
        push_distance: match push_distance {
            Some(v) => push_distance_from(*v)?,
            None => d.push_distance,
        },
        push_speed: match push_speed {
            Some(v) => positive("settings.push_speed", *v)?,
            None => d.push_speed,
        },
        position_noise: within(
            "settings.position_noise",
            non_negative("settings.position_noise", *position_noise)?,
            1.0,
        )?,
        angle_noise: within(
            "settings.angle_noise",
            non_negative("settings.angle_noise", *angle_noise)?,
            std::f64::consts::PI,
        )?,
        seed: *seed,
        tip_friction: friction_or("settings.tip_friction", *tip_friction, d.tip_friction)?,
        object_friction: friction_or(
            "settings.object_friction",
            *object_friction,
            d.object_friction,
        )?,
        dt: d.dt,
        camera: camera_from(camera.as_ref()),
    };
    s.validate().map_err(|e| rooted(e, ""))?;
    if s.pusher_radius > 0.1 {
        return Err(invalid(
            "settings.pusher_radius",
            format!("must be at most 0.1 m, got {}", s.pusher_radius),
        ));
    }
    if s.push_speed > phys::tip_path::MAX_TIP_SPEED {
        return Err(invalid(
            "settings.push_speed",
            format!(
                "must be at most {} m/s, got {}",
                phys::tip_path::MAX_TIP_SPEED,
                s.push_speed
            ),
        ));
    }
    Ok(s)
}

/// A friction coefficient: `default` when unset, else in [0, MAX_FRICTION].
fn friction_or(field: &str, value: Option<f64>, default: f64) -> Result<f64> {
    match value {
        Some(v) => Ok(within(field, non_negative(field, v)?, MAX_FRICTION)?),
        None => Ok(default),
    }
}

/// `settings.push_distance`: positive, at most 1 m.
fn push_distance_from(v: f64) -> Result<f64> {
    let v = positive("settings.push_distance", v)?;
    if v > 1.0 {
        return Err(invalid(
            "settings.push_distance",
            format!("must be at most 1 m, got {v}"),
        ));
    }
    Ok(v)
}

/// The camera's light and sensor from the wire (absent: the defaults); the ranges are checked
/// with the rest of the settings (`settings.camera.…`).
fn camera_from(msg: Option<&v1::CameraSettings>) -> phys::render::Lighting {
    let d = phys::render::Lighting::default();
    let Some(v1::CameraSettings {
        table_brightness,
        unevenness,
        light_direction,
        noise,
        blur,
    }) = msg
    else {
        return d;
    };
    phys::render::Lighting {
        table_brightness: table_brightness.unwrap_or(d.table_brightness),
        unevenness: unevenness.unwrap_or(d.unevenness),
        direction: light_direction.unwrap_or(d.direction),
        noise: noise.unwrap_or(d.noise),
        blur: blur.unwrap_or(d.blur),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_default_and_validate() {
        let s = settings_from(None).unwrap();
        assert_eq!(s, phys::WorldSettings::default());
        let bad = v1::SimSettings {
            pusher_radius: Some(f64::NAN),
            ..Default::default()
        };
        assert!(
            settings_from(Some(&bad))
                .unwrap_err()
                .to_string()
                .starts_with("settings.pusher_radius")
        );
        let noisy = v1::SimSettings {
            position_noise: 0.001,
            seed: 9,
            ..Default::default()
        };
        let s = settings_from(Some(&noisy)).unwrap();
        assert_eq!((s.position_noise, s.seed), (0.001, 9));
    }

    #[test]
    fn push_distance_is_named_as_a_setting() {
        let s = v1::SimSettings {
            push_distance: Some(5.0),
            ..Default::default()
        };
        let e = settings_from(Some(&s)).unwrap_err();
        assert!(e.to_string().starts_with("settings.push_distance"), "{e}");
    }
}
