//! "Each object was represented by a bounding box aligned with its long axis": the box of one
//! closed contour, its centre the region's centroid and its angle from horizontal.
//!
//! The axis of an elongated region comes from its second moments (every pixel votes, so noise
//! on the outline averages out); a near-square region's moments have no preferred axis, and its
//! axis is the side of the minimum-area rectangle around its convex hull (rotating calipers).

use crate::blobs::Region;
use imageproc::geometry::convex_hull;
use imageproc::point::Point;
use std::f64::consts::{FRAC_PI_2, PI};
use taskspace_domain::Frame;

/// Above this ratio of its second moments' eigenvalues a region is elongated and its moments
/// give its axis (a rectangle's ratio is its aspect ratio squared: 1.3 is an aspect of 1.14).
pub const ELONGATED: f64 = 1.3;

/// The long-axis box of one region, in the table frame (meters, radians).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct AxisBox {
    /// The region's centroid.
    pub centroid: [f64; 2],
    /// The long axis' angle from +x, in [0, π).
    pub axis: f64,
    /// Extent along the axis.
    pub length: f64,
    /// Extent across it.
    pub width: f64,
    /// The region's area (m²).
    pub area: f64,
    /// The box's corners, counter-clockwise.
    pub corners: [[f64; 2]; 4],
    /// Ratio of the second moments' eigenvalues (≥ 1).
    pub elongation: f64,
}

/// The long-axis box of `region` of `frame`.
pub(crate) fn axis_box(frame: &Frame, region: &Region) -> AxisBox {
    let s = frame.pixel_size;
    let points: Vec<[f64; 2]> = region
        .pixels
        .iter()
        .map(|p| frame.to_table(f64::from(p[0]), f64::from(p[1])))
        .collect();
    let (centroid, moments_axis, elongation) = moments(&points, s);
    let hull = hull(frame, &region.contour);
    let axis = if elongation > ELONGATED {
        moments_axis
    } else {
        calipers(&hull).unwrap_or(moments_axis)
    };
    let (lo, hi) = extents(&hull, axis);
    let (length, width) = (hi[0] - lo[0] + s, hi[1] - lo[1] + s);
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let (u, v) = ([axis.cos(), axis.sin()], [-axis.sin(), axis.cos()]);
    let at = |a: f64, b: f64| {
        [
            u[0] * (mid[0] + a) + v[0] * (mid[1] + b),
            u[1] * (mid[0] + a) + v[1] * (mid[1] + b),
        ]
    };
    let (l, w) = (length / 2.0, width / 2.0);
    AxisBox {
        centroid,
        axis,
        length,
        width,
        area: points.len() as f64 * s * s,
        corners: [at(-l, -w), at(l, -w), at(l, w), at(-l, w)],
        elongation,
    }
}

/// The centroid, the major axis' angle in [0, π) and the eigenvalue ratio of the points'
/// second moments (each point a uniform pixel of side `s`).
fn moments(points: &[[f64; 2]], s: f64) -> ([f64; 2], f64, f64) {
    let n = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let (mut xx, mut xy, mut yy) = (s * s / 12.0, 0.0, s * s / 12.0);
    for p in points {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        xx += dx * dx / n;
        xy += dx * dy / n;
        yy += dy * dy / n;
    }
    let half = (xx - yy) / 2.0;
    let root = half.hypot(xy);
    let (major, minor) = ((xx + yy) / 2.0 + root, (xx + yy) / 2.0 - root);
    let axis = (0.5 * (2.0 * xy).atan2(xx - yy)).rem_euclid(PI);
    let elongation = if minor > 0.0 {
        major / minor
    } else {
        f64::INFINITY
    };
    (c, axis % PI, elongation)
}

/// The convex hull of a contour (pixel coordinates), in the table frame.
fn hull(frame: &Frame, contour: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let points: Vec<Point<i32>> = contour
        .iter()
        .map(|p| Point::new(p[0] as i32, p[1] as i32))
        .collect();
    convex_hull(points)
        .iter()
        .map(|p| frame.to_table(f64::from(p.x), f64::from(p.y)))
        .collect()
}

/// The extents `(min, max)` of `points` along the axis at angle `axis` and across it.
fn extents(points: &[[f64; 2]], axis: f64) -> ([f64; 2], [f64; 2]) {
    let (s, c) = axis.sin_cos();
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            let (a, b) = (c * p[0] + s * p[1], -s * p[0] + c * p[1]);
            ([lo[0].min(a), lo[1].min(b)], [hi[0].max(a), hi[1].max(b)])
        },
    )
}

/// The minimum-area rectangle around a convex hull by rotating calipers (one of its sides lies
/// on a hull edge): the angle in [0, π) of its longer side. None for fewer than three points.
pub(crate) fn calipers(hull: &[[f64; 2]]) -> Option<f64> {
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, f64)> = None;
    for (i, a) in hull.iter().enumerate() {
        let b = hull[(i + 1) % hull.len()];
        if a == &b {
            continue;
        }
        let edge = (b[1] - a[1]).atan2(b[0] - a[0]).rem_euclid(FRAC_PI_2);
        let (lo, hi) = extents(hull, edge);
        let (along, across) = (hi[0] - lo[0], hi[1] - lo[1]);
        let area = along * across;
        let long = if along >= across {
            edge
        } else {
            edge + FRAC_PI_2
        };
        if best.is_none_or(|(a, _)| area < a) {
            best = Some((area, long % PI));
        }
    }
    best.map(|(_, angle)| angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of 2 mm pixels, 300 × 300, for geometry only.
    fn frame() -> Frame {
        Frame {
            width: 300,
            height: 300,
            pixel_size: 0.002,
            origin: [0.0, 0.6],
            pixels: vec![0; 300 * 300],
        }
    }

    /// The region of pixels whose centres lie in a `length` × `width` box at `centre`, `angle`.
    fn box_region(f: &Frame, centre: [f64; 2], angle: f64, length: f64, width: f64) -> Region {
        let (s, c) = angle.sin_cos();
        let inside = |col: u32, row: u32| {
            let p = f.to_table(f64::from(col), f64::from(row));
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            (c * dx + s * dy).abs() <= length / 2.0 && (-s * dx + c * dy).abs() <= width / 2.0
        };
        let mut pixels = Vec::new();
        let mut contour = Vec::new();
        for row in 0..f.height {
            for col in 0..f.width {
                if inside(col, row) {
                    pixels.push([col, row]);
                    let edge = !(inside(col - 1, row)
                        && inside(col + 1, row)
                        && inside(col, row - 1)
                        && inside(col, row + 1));
                    if edge {
                        contour.push([f64::from(col), f64::from(row)]);
                    }
                }
            }
        }
        Region {
            pixels,
            contour,
            touches_border: false,
        }
    }

    fn degrees(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(PI);
        d.min(PI - d).to_degrees()
    }

    #[test]
    fn an_elongated_box_at_a_known_angle() {
        let f = frame();
        for angle in [0.0, 0.3, 1.2, 2.0, 2.9] {
            let r = box_region(&f, [0.3, 0.3], angle, 0.3, 0.12);
            let b = axis_box(&f, &r);
            assert!(degrees(b.axis, angle) < 0.5, "{angle}: {}", b.axis);
            assert!(
                (b.length - 0.3).abs() < 0.004,
                "{angle}: length {}",
                b.length
            );
            assert!((b.width - 0.12).abs() < 0.004, "{angle}: width {}", b.width);
            assert!((b.centroid[0] - 0.3).abs() < 0.001 && (b.centroid[1] - 0.3).abs() < 0.001);
            assert!((b.area - 0.036).abs() < 0.036 * 0.03);
        }
    }

    #[test]
    fn a_near_square_box_takes_its_axis_from_the_calipers() {
        let f = frame();
        for angle in [0.2, 0.7, 1.3] {
            let r = box_region(&f, [0.3, 0.3], angle, 0.2, 0.19);
            let b = axis_box(&f, &r);
            assert!(b.elongation < ELONGATED);
            let quarter = (b.axis - angle).rem_euclid(FRAC_PI_2);
            let err = quarter.min(FRAC_PI_2 - quarter).to_degrees();
            assert!(err < 1.0, "{angle}: {}", b.axis);
            assert!((b.length - 0.2).abs() < 0.004 && (b.width - 0.19).abs() < 0.004);
        }
    }

    #[test]
    fn corners_span_the_box() {
        let f = frame();
        let r = box_region(&f, [0.3, 0.3], 0.0, 0.2, 0.1);
        let b = axis_box(&f, &r);
        let xs: Vec<f64> = b.corners.iter().map(|c| c[0]).collect();
        let ys: Vec<f64> = b.corners.iter().map(|c| c[1]).collect();
        let span = |v: &[f64]| {
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        };
        assert!((span(&xs) - 0.2).abs() < 0.003 && (span(&ys) - 0.1).abs() < 0.003);
    }
}
