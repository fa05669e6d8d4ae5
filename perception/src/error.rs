//! What can make a camera frame unreadable: the frame itself, never the scene in it.

use thiserror::Error;

/// Why a frame could not be read. A scene the robot cannot make sense of (merged or missing
/// objects) is not an error: it is reported per object as [`crate::Seen`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PerceptionError {
    /// The picture has no pixels along one side.
    #[error("the frame is empty: {width} × {height} pixels")]
    Empty {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// The picture is larger than perception reads in one call.
    #[error("the frame has {pixels} pixels, more than the {max} perception reads")]
    TooLarge {
        /// `width × height`.
        pixels: u64,
        /// The bound (16 000 000, the frame check's `MAX_PIXELS`).
        max: u64,
    },
    /// The grey levels do not fill the picture.
    #[error("the frame holds {got} grey levels for {width} × {height} pixels")]
    PixelCount {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
        /// Grey levels given.
        got: usize,
    },
    /// A pixel's side on the table is not a positive finite length.
    #[error("the pixel size {0} m is not a positive finite length")]
    PixelSize(f64),
    /// The table point at the picture's corner is not finite.
    #[error("the frame's origin {0:?} is not a finite table point")]
    Origin([f64; 2]),
    /// A known object's footprint or prior pose cannot be used (non-finite, empty, degenerate).
    #[error("known object {id:?}: {why}")]
    Known {
        /// The object's id.
        id: String,
        /// What is wrong with it.
        why: &'static str,
    },
}
