//! One overhead camera frame: an orthographic top-down 8-bit grey image of the table, with the
//! geometry that ties its pixels to the table frame. The sim renders it; perception reads it.

use serde::{Deserialize, Serialize};

/// An orthographic top-down grey image of the table.
///
/// Pixel `(col, row)` is `pixels[row * width + col]`; row 0 is the table's far edge (`y_max`,
/// the top of the picture), column 0 its left edge (`x_min`). The pixel covers
/// `x ∈ [x0 + col·s, x0 + (col+1)·s]`, `y ∈ [y0 − (row+1)·s, y0 − row·s]` with
/// `(x0, y0) = origin` and `s = pixel_size`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Side of one (square) pixel on the table, meters.
    pub pixel_size: f64,
    /// The table point at the image's top-left corner: `[x_min, y_max]` of the table.
    pub origin: [f64; 2],
    /// Grey levels, row-major, `width × height` of them.
    pub pixels: Vec<u8>,
}

impl Frame {
    /// The table point at the centre of pixel `(col, row)`; fractional indices give points
    /// inside a pixel.
    #[inline]
    pub fn to_table(&self, col: f64, row: f64) -> [f64; 2] {
        [
            self.origin[0] + (col + 0.5) * self.pixel_size,
            self.origin[1] - (row + 0.5) * self.pixel_size,
        ]
    }

    /// The (fractional) pixel `(col, row)` whose centre is the table point `p`: the inverse
    /// of [`Frame::to_table`].
    #[inline]
    pub fn to_pixel(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] - self.origin[0]) / self.pixel_size - 0.5,
            (self.origin[1] - p[1]) / self.pixel_size - 0.5,
        ]
    }

    /// The grey level at `(col, row)`.
    #[inline]
    pub fn at(&self, col: u32, row: u32) -> u8 {
        self.pixels[(row * self.width + col) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_and_table_coordinates_invert_each_other() {
        let f = Frame {
            width: 600,
            height: 400,
            pixel_size: 0.002,
            origin: [0.0, 0.8],
            pixels: vec![0; 600 * 400],
        };
        assert_eq!(f.to_table(0.0, 0.0), [0.001, 0.799]);
        let p = f.to_table(123.25, 45.5);
        let back = f.to_pixel(p);
        assert!((back[0] - 123.25).abs() < 1e-9 && (back[1] - 45.5).abs() < 1e-9);
        // The bottom-right pixel's centre lies half a pixel inside the table's corner.
        let q = f.to_table(599.0, 399.0);
        assert!((q[0] - 1.199).abs() < 1e-12 && (q[1] - 0.001).abs() < 1e-12);
    }
}
