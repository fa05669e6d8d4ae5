//! Touching objects: "Objects were extracted by finding closed contours in a mask image", and
//! two objects that touch share one contour. Such a blob fits no class but its area is about the
//! sum of several; the objects last seen near it are its candidate members. A set of them
//! whose areas add up to the blob's is tried by fitting their footprints to the blob's mask
//! ([`crate::split`]); only a verified fit gives poses, otherwise every candidate is reported
//! [`Seen::Ambiguous`] in the blob — never a silent wrong pose.

use crate::footprint::Footprint;
use crate::split::{Member, fit};
use crate::{Options, Reading, Seen};
use taskspace_domain::Frame;

/// Most candidate members of one blob considered (the nearest ones).
const MOST_CANDIDATES: usize = 8;
/// Most sets of candidates fitted to one blob.
const MOST_TRIES: usize = 4;
/// Most fits in one frame: a picture full of unexplained blobs is not searched for ever.
const MOST_FITS: usize = 16;
/// Relative slack on the sum of the members' areas.
const AREA_SLACK: f64 = 0.12;
/// Slack in pixels around the members' outlines on that sum.
const PIXEL_SLACK: f64 = 2.5;
/// Least share of its members' areas a blob cut by the picture's edge holds.
const LEAST_CLIPPED: f64 = 0.6;

/// What fitting members to a blob needs, and how many more fits the frame allows.
struct Fitting<'a> {
    frame: &'a Frame,
    looks: &'a [Footprint],
    budget: usize,
}

/// Resolves the blobs no single object was matched to: splits the merged ones whose members
/// fit, flags the rest's candidates as ambiguous.
pub(crate) fn resolve(
    reading: &mut Reading<'_>,
    frame: &Frame,
    looks: &[Footprint],
    options: &Options,
) {
    let mut fitting = Fitting {
        frame,
        looks,
        budget: MOST_FITS,
    };
    for j in 0..reading.blobs.len() {
        if !reading.blobs[j].members.is_empty() {
            continue;
        }
        let classified = reading.blobs[j].class.is_some();
        let candidates = candidates(reading, j, looks, options);
        if candidates.is_empty() {
            continue;
        }
        let least = if classified { 2 } else { 1 };
        if try_sets(reading, &mut fitting, j, &candidates, least) || classified {
            continue;
        }
        for i in candidates {
            reading.see(i, j, Seen::Ambiguous);
        }
    }
}

/// Objects not yet seen whose last-seen footprint lies within reach of blob `j`'s box, nearest
/// first.
fn candidates(
    reading: &Reading<'_>,
    j: usize,
    looks: &[Footprint],
    options: &Options,
) -> Vec<usize> {
    let corners = &reading.blobs[j].corners;
    let mut near: Vec<(f64, usize)> = reading
        .known
        .iter()
        .enumerate()
        .filter(|(i, _)| reading.objects[*i].seen == Seen::Missing)
        .filter_map(|(i, k)| {
            let d = distance_to_box(corners, [k.prior.x, k.prior.y]);
            let reach = k.shape.bounding_radius() + options.merge_reach;
            (d <= reach && looks[i].area > 0.0).then_some((d, i))
        })
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    near.truncate(MOST_CANDIDATES);
    near.into_iter().map(|(_, i)| i).collect()
}

/// Fits the sets of `least` or more candidates whose areas add up to blob `j`'s, best sum
/// first, while the frame's `budget` of fits lasts; records the first verified fit and says
/// whether there was one.
fn try_sets(
    reading: &mut Reading<'_>,
    fitting: &mut Fitting<'_>,
    j: usize,
    candidates: &[usize],
    least: usize,
) -> bool {
    let (frame, looks) = (fitting.frame, fitting.looks);
    let (area, clipped) = (reading.blobs[j].area, reading.blobs[j].clipped);
    let mut sets: Vec<(f64, Vec<usize>)> = Vec::new();
    for bits in 1u32..(1 << candidates.len()) {
        let set: Vec<usize> = (0..candidates.len())
            .filter(|b| bits & (1 << b) != 0)
            .map(|b| candidates[b])
            .collect();
        if set.len() < least {
            continue;
        }
        let sum: f64 = set.iter().map(|i| looks[*i].area).sum();
        let rim: f64 = set
            .iter()
            .map(|i| 2.0 * (looks[*i].length + looks[*i].width))
            .sum::<f64>()
            * PIXEL_SLACK
            * frame.pixel_size;
        // A blob cut by the picture's edge may hold less than its members' areas.
        let error = if clipped {
            (area - sum).max(0.0) + (LEAST_CLIPPED * sum - area).max(0.0)
        } else {
            (sum - area).abs()
        };
        if error <= AREA_SLACK * sum + rim {
            sets.push((error / sum, set));
        }
    }
    sets.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, set) in sets.into_iter().take(MOST_TRIES) {
        if fitting.budget == 0 {
            return false;
        }
        fitting.budget -= 1;
        let members: Vec<Member<'_>> = set
            .iter()
            .map(|i| Member {
                shape: &reading.known[*i].shape,
                look: &looks[*i],
                prior: reading.known[*i].prior,
            })
            .collect();
        let region = &reading.regions[j];
        let Some(poses) = fit(frame, region, &members) else {
            continue;
        };
        if let [i] = set[..] {
            // One object's footprint fits the blob (cut by the picture's edge, which is why
            // its box fit no class): the blob is of its class.
            reading.blobs[j].class = Some(reading.known[i].class.clone());
        }
        for (i, pose) in set.iter().zip(poses) {
            reading.see(*i, j, Seen::At(pose));
        }
        return true;
    }
    false
}

/// Distance from `p` to the convex quadrilateral `corners` (zero inside).
fn distance_to_box(corners: &[[f64; 2]; 4], p: [f64; 2]) -> f64 {
    let mut inside = true;
    let mut nearest = f64::INFINITY;
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let cross = ex * (p[1] - a[1]) - ey * (p[0] - a[0]);
        inside &= cross >= 0.0;
        let len2 = ex * ex + ey * ey;
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        nearest = nearest.min((p[0] - a[0] - t * ex).hypot(p[1] - a[1] - t * ey));
    }
    if inside { 0.0 } else { nearest }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_box_is_zero_inside() {
        let c = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]];
        assert_eq!(distance_to_box(&c, [1.0, 0.5]), 0.0);
        assert!((distance_to_box(&c, [3.0, 0.5]) - 1.0).abs() < 1e-12);
        assert!((distance_to_box(&c, [3.0, 2.0]) - 2f64.sqrt()).abs() < 1e-12);
    }
}
