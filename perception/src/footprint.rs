//! What a known footprint should look like to the camera: its area, its long-axis box, where its
//! area centroid sits in its own frame, and how often its outline repeats as it turns. The
//! classes and the poses are read against these.

use crate::long_axis::{ELONGATED, calipers};
use std::f64::consts::{FRAC_PI_2, PI};
use taskspace_domain::Shape;

/// A footprint's look from above, in its own frame (meters, radians).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Footprint {
    /// Area (m²).
    pub area: f64,
    /// The area centroid, in the object's own frame (the camera sees this, not the origin).
    pub centroid: [f64; 2],
    /// The long-axis box's extent along the axis.
    pub length: f64,
    /// Its extent across.
    pub width: f64,
    /// The long axis' angle in the object's own frame.
    pub axis: f64,
    /// The turn after which the outline looks the same: π for an elongated box, π/2 for a
    /// square-ish one, none for a disk (no heading at all).
    pub period: Option<f64>,
}

/// The look of `shape`, or why it cannot be seen (non-finite, empty or degenerate).
pub(crate) fn footprint(shape: &Shape) -> Result<Footprint, &'static str> {
    match shape {
        Shape::Disk { radius } => {
            if !(radius.is_finite() && *radius > 0.0) {
                return Err("a disk's radius must be positive and finite");
            }
            Ok(Footprint {
                area: PI * radius * radius,
                centroid: [0.0, 0.0],
                length: 2.0 * radius,
                width: 2.0 * radius,
                axis: 0.0,
                period: None,
            })
        }
        Shape::Box { length, width } => {
            if !(length.is_finite() && width.is_finite() && *length > 0.0 && *width > 0.0) {
                return Err("a box's sides must be positive and finite");
            }
            let (long, short) = (length.max(*width), length.min(*width));
            Ok(Footprint {
                area: length * width,
                centroid: [0.0, 0.0],
                length: long,
                width: short,
                axis: if length >= width { 0.0 } else { FRAC_PI_2 },
                period: Some(period((long / short).powi(2))),
            })
        }
        Shape::Polygon { points } => polygon(points),
    }
}

/// The turn after which an outline with this moment ratio looks the same to the camera.
fn period(elongation: f64) -> f64 {
    if elongation > ELONGATED {
        PI
    } else {
        FRAC_PI_2
    }
}

/// The look of a polygon outline: area, centroid and second moments by the shoelace sums.
fn polygon(points: &[[f64; 2]]) -> Result<Footprint, &'static str> {
    if points.len() < 3 || points.iter().flatten().any(|v| !v.is_finite()) {
        return Err("a polygon needs three or more finite points");
    }
    let (mut a, mut cx, mut cy, mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, p) in points.iter().enumerate() {
        let q = points[(i + 1) % points.len()];
        let cross = p[0] * q[1] - q[0] * p[1];
        a += cross / 2.0;
        cx += (p[0] + q[0]) * cross / 6.0;
        cy += (p[1] + q[1]) * cross / 6.0;
        xx += (p[0] * p[0] + p[0] * q[0] + q[0] * q[0]) * cross / 12.0;
        yy += (p[1] * p[1] + p[1] * q[1] + q[1] * q[1]) * cross / 12.0;
        xy += (p[0] * q[1] + 2.0 * p[0] * p[1] + 2.0 * q[0] * q[1] + q[0] * p[1]) * cross / 24.0;
    }
    if a.abs() < 1e-12 {
        return Err("a polygon must enclose an area");
    }
    let centroid = [cx / a, cy / a];
    // Central second moments per unit area (the sign of `a` cancels for either winding).
    let xx = xx / a - centroid[0] * centroid[0];
    let yy = yy / a - centroid[1] * centroid[1];
    let xy = xy / a - centroid[0] * centroid[1];
    let root = ((xx - yy) / 2.0).hypot(xy);
    let (major, minor) = ((xx + yy) / 2.0 + root, (xx + yy) / 2.0 - root);
    let elongation = if minor > 0.0 {
        major / minor
    } else {
        f64::INFINITY
    };
    let axis = if elongation > ELONGATED {
        (0.5 * (2.0 * xy).atan2(xx - yy)).rem_euclid(PI)
    } else {
        calipers(points).unwrap_or(0.0)
    };
    let (s, c) = axis.sin_cos();
    let along = points.iter().map(|p| c * p[0] + s * p[1]);
    let across = points.iter().map(|p| -s * p[0] + c * p[1]);
    let span = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
        hi - lo
    };
    Ok(Footprint {
        area: a.abs(),
        centroid,
        length: span(&mut along.clone()),
        width: span(&mut across.clone()),
        axis,
        period: Some(period(elongation)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_disks_look_as_their_sizes_say() {
        let d = footprint(&Shape::Disk { radius: 0.11 }).unwrap();
        assert_eq!((d.length, d.width, d.period), (0.22, 0.22, None));
        let b = footprint(&Shape::Box {
            length: 0.4,
            width: 0.26,
        })
        .unwrap();
        assert_eq!(
            (b.length, b.width, b.axis, b.period),
            (0.4, 0.26, 0.0, Some(PI))
        );
        let sq = footprint(&Shape::Box {
            length: 0.2,
            width: 0.19,
        })
        .unwrap();
        assert_eq!(sq.period, Some(FRAC_PI_2));
        let tall = footprint(&Shape::Box {
            length: 0.1,
            width: 0.3,
        })
        .unwrap();
        assert_eq!((tall.length, tall.axis), (0.3, FRAC_PI_2));
        assert!(footprint(&Shape::Disk { radius: f64::NAN }).is_err());
        assert!(
            footprint(&Shape::Box {
                length: 0.0,
                width: 0.1
            })
            .is_err()
        );
    }

    #[test]
    fn a_polygon_knows_its_centroid_and_axis() {
        // A 0.3 × 0.1 rectangle with its origin at one corner, wound clockwise.
        let p = Shape::Polygon {
            points: vec![[0.0, 0.0], [0.0, 0.1], [0.3, 0.1], [0.3, 0.0]],
        };
        let f = footprint(&p).unwrap();
        assert!((f.area - 0.03).abs() < 1e-12);
        assert!((f.centroid[0] - 0.15).abs() < 1e-12 && (f.centroid[1] - 0.05).abs() < 1e-12);
        assert!(
            f.axis.abs() < 1e-9 || (f.axis - PI).abs() < 1e-9,
            "{}",
            f.axis
        );
        assert!((f.length - 0.3).abs() < 1e-9 && (f.width - 0.1).abs() < 1e-9);
        assert!(p.signed_distance([0.15, 0.05]) < -0.049);
        assert!((p.signed_distance([0.4, 0.05]) - 0.1).abs() < 1e-12);
        assert!(
            footprint(&Shape::Polygon {
                points: vec![[0.0, 0.0], [1.0, 1.0]]
            })
            .is_err()
        );
    }
}
