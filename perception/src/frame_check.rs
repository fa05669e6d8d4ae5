//! The frame's own sanity: a picture that perception can read without guessing.

use crate::error::PerceptionError;
use taskspace_domain::Frame;

/// Most pixels perception reads in one frame (a 4000 × 4000 picture, the sim camera's bound).
pub const MAX_PIXELS: u64 = 16_000_000;

/// Checks that `frame` is a picture: both sides non-zero, no larger than [`MAX_PIXELS`], one
/// grey level per pixel, a positive finite pixel size and a finite origin.
pub fn check_frame(frame: &Frame) -> Result<(), PerceptionError> {
    let (width, height) = (frame.width, frame.height);
    if width == 0 || height == 0 {
        return Err(PerceptionError::Empty { width, height });
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_PIXELS {
        return Err(PerceptionError::TooLarge {
            pixels,
            max: MAX_PIXELS,
        });
    }
    if frame.pixels.len() as u64 != pixels {
        return Err(PerceptionError::PixelCount {
            width,
            height,
            got: frame.pixels.len(),
        });
    }
    if !(frame.pixel_size.is_finite() && frame.pixel_size > 0.0) {
        return Err(PerceptionError::PixelSize(frame.pixel_size));
    }
    if !(frame.origin[0].is_finite() && frame.origin[1].is_finite()) {
        return Err(PerceptionError::Origin(frame.origin));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32, n: usize) -> Frame {
        Frame {
            width,
            height,
            pixel_size: 0.002,
            origin: [0.0, 0.8],
            pixels: vec![80; n],
        }
    }

    #[test]
    fn a_whole_picture_passes() {
        assert_eq!(check_frame(&frame(6, 4, 24)), Ok(()));
    }

    #[test]
    fn bad_frames_are_errors_not_panics() {
        assert!(matches!(
            check_frame(&frame(0, 4, 0)),
            Err(PerceptionError::Empty { .. })
        ));
        assert!(matches!(
            check_frame(&frame(6, 4, 23)),
            Err(PerceptionError::PixelCount { got: 23, .. })
        ));
        assert!(matches!(
            check_frame(&frame(u32::MAX, u32::MAX, 0)),
            Err(PerceptionError::TooLarge { .. })
        ));
        for s in [0.0, -0.002, f64::NAN, f64::INFINITY] {
            let f = Frame {
                pixel_size: s,
                ..frame(6, 4, 24)
            };
            assert!(matches!(
                check_frame(&f),
                Err(PerceptionError::PixelSize(_))
            ));
        }
        let f = Frame {
            origin: [f64::NAN, 0.0],
            ..frame(6, 4, 24)
        };
        assert!(matches!(check_frame(&f), Err(PerceptionError::Origin(_))));
    }
}
