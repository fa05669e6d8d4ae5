//! "...and then classified based on the size and aspect ratio of the bounding box": each
//! region's long-axis box against the box every class of the scene should show.

use crate::footprint::Footprint;
use crate::long_axis::AxisBox;

/// Relative slack on a class's length and width.
const SIDE_SLACK: f64 = 0.06;
/// Relative slack on its area.
const AREA_SLACK: f64 = 0.08;
/// Slack in pixels on every side (the outline's blur and the threshold's position).
const PIXEL_SLACK: f64 = 2.5;

/// One class of the scene as the camera should see it.
#[derive(Debug, Clone)]
pub(crate) struct Class {
    /// The class's name.
    pub name: String,
    /// What one of its objects looks like.
    pub look: Footprint,
}

/// How far a box is from a class's look, in units of the slack allowed: 1 or less fits. The
/// length and width carry the size and the aspect ratio; the area tells a box from a disk of
/// the same extents.
pub(crate) fn misfit(b: &AxisBox, look: &Footprint, pixel: f64) -> f64 {
    let side = |got: f64, want: f64| (got - want).abs() / (SIDE_SLACK * want + PIXEL_SLACK * pixel);
    let rim = 2.0 * (look.length + look.width) * PIXEL_SLACK * pixel;
    let area = (b.area - look.area).abs() / (AREA_SLACK * look.area + rim);
    side(b.length, look.length)
        .max(side(b.width, look.width))
        .max(area)
}

/// The class whose look `b` fits best, if it fits one at all (a merged blob fits none).
pub(crate) fn classify(b: &AxisBox, classes: &[Class], pixel: f64) -> Option<usize> {
    classes
        .iter()
        .enumerate()
        .map(|(i, c)| (i, misfit(b, &c.look, pixel)))
        .filter(|(_, m)| *m <= 1.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footprint::footprint;
    use taskspace_domain::Shape;

    fn measured(length: f64, width: f64, area: f64) -> AxisBox {
        AxisBox {
            centroid: [0.0, 0.0],
            axis: 0.0,
            length,
            width,
            area,
            corners: [[0.0; 2]; 4],
            elongation: (length / width).powi(2),
        }
    }

    fn class(name: &str, shape: Shape) -> Class {
        Class {
            name: name.into(),
            look: footprint(&shape).unwrap(),
        }
    }

    #[test]
    fn similar_areas_different_aspect_ratios_are_told_apart() {
        // 0.09 m² and 0.0875 m²: the area alone could not tell them apart.
        let classes = [
            class(
                "square",
                Shape::Box {
                    length: 0.3,
                    width: 0.3,
                },
            ),
            class(
                "plank",
                Shape::Box {
                    length: 0.5,
                    width: 0.175,
                },
            ),
        ];
        let s = 0.002;
        assert_eq!(
            classify(&measured(0.302, 0.298, 0.0899), &classes, s),
            Some(0)
        );
        assert_eq!(
            classify(&measured(0.497, 0.178, 0.0874), &classes, s),
            Some(1)
        );
        // Two squares side by side fit neither.
        assert_eq!(classify(&measured(0.6, 0.3, 0.18), &classes, s), None);
    }

    #[test]
    fn a_disk_and_a_square_of_the_same_extent_differ_by_area() {
        let classes = [
            class("plate", Shape::Disk { radius: 0.11 }),
            class(
                "tile",
                Shape::Box {
                    length: 0.22,
                    width: 0.22,
                },
            ),
        ];
        let plate = std::f64::consts::PI * 0.11 * 0.11;
        assert_eq!(
            classify(&measured(0.222, 0.221, plate), &classes, 0.002),
            Some(0)
        );
        assert_eq!(
            classify(&measured(0.222, 0.221, 0.0484), &classes, 0.002),
            Some(1)
        );
    }
}
