//! The overhead camera's picture on the wire (`CameraFrame`) and back: what the bridge sends
//! and what a client perceives, checked on the way in.

use crate::error::{FieldError, finite, positive, required};
use crate::v1;
use taskspace_domain::Frame;

/// A camera picture to the wire, taken at `sim_time_s`.
pub fn frame_to(f: Frame, sim_time_s: f64) -> v1::CameraFrame {
    let Frame {
        width,
        height,
        pixel_size,
        origin,
        pixels,
    } = f;
    v1::CameraFrame {
        width,
        height,
        pixel_size,
        origin: Some(v1::Point2 {
            x: origin[0],
            y: origin[1],
        }),
        pixels,
        sim_time_s,
    }
}

/// A camera picture from the wire, checked: `width × height` pixels, a positive finite pixel
/// and origin — what a client reads before perceiving it.
pub fn frame_from(msg: v1::CameraFrame) -> Result<Frame, FieldError> {
    let v1::CameraFrame {
        width,
        height,
        pixel_size,
        origin,
        pixels,
        sim_time_s: _,
    } = msg;
    let origin = required("origin", origin.as_ref())?;
    let origin = [finite("origin.x", origin.x)?, finite("origin.y", origin.y)?];
    let pixel_size = positive("pixel_size", pixel_size)?;
    if width == 0 || height == 0 || pixels.len() as u64 != width as u64 * height as u64 {
        return Err(FieldError::new(
            "pixels",
            format!(
                "must hold width x height = {width} x {height} grey levels, got {}",
                pixels.len()
            ),
        ));
    }
    Ok(Frame {
        width,
        height,
        pixel_size,
        origin,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        Frame {
            width: 3,
            height: 2,
            pixel_size: 0.002,
            origin: [0.0, 0.8],
            pixels: vec![1, 2, 3, 4, 5, 6],
        }
    }

    #[test]
    fn a_picture_crosses_the_wire_unchanged() {
        let wire = frame_to(frame(), 1.5);
        assert_eq!(wire.sim_time_s, 1.5);
        assert_eq!(frame_from(wire).unwrap(), frame());
    }

    #[test]
    fn a_picture_whose_pixels_do_not_fill_it_is_refused_by_field() {
        let mut wire = frame_to(frame(), 0.0);
        wire.pixels.pop();
        let e = frame_from(wire).unwrap_err();
        assert_eq!(e.field, "pixels");
        assert!(e.reason.contains("3 x 2"), "{e}");
        let mut wire = frame_to(frame(), 0.0);
        wire.pixel_size = f64::NAN;
        assert_eq!(frame_from(wire).unwrap_err().field, "pixel_size");
        let mut wire = frame_to(frame(), 0.0);
        wire.origin = None;
        assert_eq!(frame_from(wire).unwrap_err().field, "origin");
        let mut wire = frame_to(frame(), 0.0);
        (wire.width, wire.height, wire.pixels) = (0, 0, vec![]);
        assert_eq!(frame_from(wire).unwrap_err().field, "pixels");
    }
}
