//! Splitting a blob of touching objects with their known footprints: the members' footprints
//! are placed, starting from their last-seen poses, so that together they cover the blob's
//! mask as exactly as they can (a local pattern search on the poses), and the split is accepted
//! only when verified — the footprints' union matches the mask to within about a pixel along
//! its outline, and each footprint lies almost wholly inside it.

use crate::blobs::Region;
use crate::footprint::Footprint;
use crate::heading::nearest_turn;
use taskspace_domain::{Frame, Pose, Shape};

/// Pixels of table kept around the blob in the fitting window.
const MARGIN: i64 = 6;
/// Pixels kept around a blob cut by the picture's edge: room for its members' parts beyond
/// the edge, which count neither for nor against a fit.
const MARGIN_CLIPPED: i64 = 48;
/// Least share of each footprint inside the picture for a verified fit of a blob cut by the
/// picture's edge: enough of its outline must be seen to pin it.
const LEAST_IN_PICTURE: f64 = 0.6;
/// First translation step of the search (pixels).
const FIRST_STEP: f64 = 4.0;
/// Last translation step of the search (pixels).
const LAST_STEP: f64 = 0.1;
/// Most evaluations of the fit in one search.
const MOST_EVALUATIONS: usize = 1500;
/// Least intersection over union of the footprints' union and the mask for a verified split.
const LEAST_IOU: f64 = 0.9;
/// Most mismatched area per pixel of outline (pixels): the footprints' outlines lie within
/// about this of the mask's.
const MOST_MISMATCH: f64 = 1.0;
/// Least share of each footprint inside the mask.
const LEAST_INSIDE: f64 = 0.95;
/// Most share of the smallest footprint that two footprints may overlap.
const MOST_OVERLAP: f64 = 0.03;
/// Farthest a member's heading may turn from its last-seen heading in a verified split.
const MOST_TURN: f64 = std::f64::consts::FRAC_PI_3;

/// One candidate member of a merged blob.
pub(crate) struct Member<'a> {
    /// Its footprint.
    pub shape: &'a Shape,
    /// Its look.
    pub look: &'a Footprint,
    /// Its last-seen pose, where the search starts.
    pub prior: Pose,
}

/// The blob's window: its mask over its bounding box and a margin of table.
struct Window<'a> {
    frame: &'a Frame,
    /// The window's top-left pixel.
    col0: i64,
    row0: i64,
    /// Its size.
    cols: usize,
    rows: usize,
    /// The mask over the window, row-major.
    mask: Vec<bool>,
    /// Mask pixels in the window.
    mask_count: f64,
    /// The blob's outline length (pixels).
    outline: f64,
}

/// Per-pixel sums of the footprints' coverage over the window, and what each footprint covers.
struct Cover {
    sum: Vec<f64>,
    touched: Vec<usize>,
    /// Per footprint: covered pixels in the window and the picture, of them inside the mask,
    /// its area in pixels outside the window and the picture, and its area in pixels beyond
    /// the picture's edge (unseen: neither for nor against the fit).
    own: Vec<[f64; 4]>,
}

/// The members' poses that split `region` of `frame`, if the fit is verified; `None` when it is
/// not (the members' poses cannot be told with certainty).
pub(crate) fn fit(frame: &Frame, region: &Region, members: &[Member<'_>]) -> Option<Vec<Pose>> {
    if members.is_empty() {
        return None;
    }
    let window = Window::of(frame, region)?;
    let start: Vec<Pose> = members.iter().map(|m| m.prior).collect();
    let shifted = shift_to_centroid(&window, members, &start);
    let mut best: Option<(f64, Vec<Pose>)> = None;
    for init in [shifted, start] {
        let (score, poses) = search(&window, members, init);
        if best.as_ref().is_none_or(|(s, _)| score < *s) {
            best = Some((score, poses));
        }
    }
    let (_, poses) = best?;
    verified(&window, members, &poses).then(|| {
        poses
            .iter()
            .zip(members)
            .map(|(p, m)| match m.look.period {
                None => Pose::new(p.x, p.y, m.prior.theta),
                Some(period) => Pose::new(p.x, p.y, nearest_turn(p.theta, period, m.prior.theta)),
            })
            .collect()
    })
}

impl<'a> Window<'a> {
    /// The window around `region`; none for an empty region.
    fn of(frame: &'a Frame, region: &Region) -> Option<Self> {
        let cols = region.pixels.iter().map(|p| i64::from(p[0]));
        let rows = region.pixels.iter().map(|p| i64::from(p[1]));
        let (c0, c1) = (cols.clone().min()?, cols.max()?);
        let (r0, r1) = (rows.clone().min()?, rows.max()?);
        let margin = if region.touches_border {
            MARGIN_CLIPPED
        } else {
            MARGIN
        };
        let (col0, row0) = (c0 - margin, r0 - margin);
        let (ncols, nrows) = (
            (c1 - c0 + 1 + 2 * margin) as usize,
            (r1 - r0 + 1 + 2 * margin) as usize,
        );
        let mut mask = vec![false; ncols * nrows];
        for p in &region.pixels {
            let (c, r) = (i64::from(p[0]) - col0, i64::from(p[1]) - row0);
            mask[r as usize * ncols + c as usize] = true;
        }
        Some(Self {
            frame,
            col0,
            row0,
            cols: ncols,
            rows: nrows,
            mask,
            mask_count: region.pixels.len() as f64,
            // The outline the objects make: not the picture's edge where the region is cut.
            outline: region
                .contour
                .iter()
                .filter(|p| {
                    p[0] > 0.0
                        && p[1] > 0.0
                        && p[0] < f64::from(frame.width) - 1.0
                        && p[1] < f64::from(frame.height) - 1.0
                })
                .count()
                .max(1) as f64,
        })
    }

    /// Each footprint's coverage of each window pixel, soft over the pixel its outline
    /// crosses.
    fn cover(&self, members: &[Member<'_>], poses: &[Pose]) -> Cover {
        let s = self.frame.pixel_size;
        let mut cover = Cover {
            sum: vec![0.0; self.cols * self.rows],
            touched: Vec::new(),
            own: Vec::new(),
        };
        for (m, pose) in members.iter().zip(poses) {
            let aabb = m.shape.aabb(pose);
            let lo = self.frame.to_pixel([aabb[0], aabb[3]]);
            let hi = self.frame.to_pixel([aabb[1], aabb[2]]);
            let clamp =
                |v: f64, origin: i64, n: usize| ((v as i64 - origin).clamp(0, n as i64)) as usize;
            let (c0, c1) = (
                clamp(lo[0].floor() - 1.0, self.col0, self.cols),
                clamp(hi[0].ceil() + 2.0, self.col0, self.cols),
            );
            let (r0, r1) = (
                clamp(lo[1].floor() - 1.0, self.row0, self.rows),
                clamp(hi[1].ceil() + 2.0, self.row0, self.rows),
            );
            let (sin, cos) = pose.theta.sin_cos();
            let (mut covered, mut inside, mut beyond) = (0.0, 0.0, 0.0);
            for r in r0..r1 {
                for c in c0..c1 {
                    let (col, row) = (c as i64 + self.col0, r as i64 + self.row0);
                    let p = self.frame.to_table(col as f64, row as f64);
                    let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
                    let local = [cos * dx + sin * dy, -sin * dx + cos * dy];
                    let k = (0.5 - m.shape.signed_distance(local) / s).clamp(0.0, 1.0);
                    if k <= 0.0 {
                        continue;
                    }
                    if !self.in_picture(col, row) {
                        beyond += k;
                        continue;
                    }
                    let at = r * self.cols + c;
                    if cover.sum[at] == 0.0 {
                        cover.touched.push(at);
                    }
                    cover.sum[at] += k;
                    covered += k;
                    if self.mask[at] {
                        inside += k;
                    }
                }
            }
            let outside = (m.look.area / (s * s) - covered - beyond).max(0.0);
            cover.own.push([covered, inside, outside, beyond]);
        }
        cover
    }

    /// Whether pixel (`col`, `row`) lies in the picture.
    fn in_picture(&self, col: i64, row: i64) -> bool {
        (0..i64::from(self.frame.width)).contains(&col)
            && (0..i64::from(self.frame.height)).contains(&row)
    }

    /// How badly the footprints at `poses` cover the mask: mask pixels left bare, table
    /// pixels covered, overlaps between footprints and footprint area outside the window, all
    /// in pixels.
    fn misfit(&self, members: &[Member<'_>], poses: &[Pose]) -> f64 {
        let cover = self.cover(members, poses);
        let mut bad = self.mask_count;
        for &at in &cover.touched {
            let s = cover.sum[at];
            bad += if self.mask[at] {
                (1.0 - s).abs() - 1.0
            } else {
                s
            };
        }
        bad + cover.own.iter().map(|o| o[2]).sum::<f64>()
    }
}

/// The priors moved together so that the members' combined area centroid lands on the blob's:
/// objects pushed as a group keep their arrangement.
fn shift_to_centroid(window: &Window<'_>, members: &[Member<'_>], start: &[Pose]) -> Vec<Pose> {
    let (mut mx, mut my, mut n) = (0.0, 0.0, 0.0f64);
    for (r, row) in window.mask.chunks(window.cols).enumerate() {
        for (c, m) in row.iter().enumerate() {
            if *m {
                let p = window.frame.to_table(
                    (c as i64 + window.col0) as f64,
                    (r as i64 + window.row0) as f64,
                );
                mx += p[0];
                my += p[1];
                n += 1.0;
            }
        }
    }
    let total: f64 = members.iter().map(|m| m.look.area).sum();
    let (mut px, mut py) = (0.0, 0.0);
    for (m, p) in members.iter().zip(start) {
        let c = p.to_world(m.look.centroid);
        px += c[0] * m.look.area / total;
        py += c[1] * m.look.area / total;
    }
    let (dx, dy) = (mx / n.max(1.0) - px, my / n.max(1.0) - py);
    start
        .iter()
        .map(|p| Pose::new(p.x + dx, p.y + dy, p.theta))
        .collect()
}

/// A pattern search on the members' poses from `init`, halving its steps until they are a tenth
/// of a pixel: the least misfit found and its poses.
fn search(window: &Window<'_>, members: &[Member<'_>], init: Vec<Pose>) -> (f64, Vec<Pose>) {
    let s = window.frame.pixel_size;
    let mut poses = init;
    let mut best = window.misfit(members, &poses);
    let mut step = FIRST_STEP;
    let mut evaluations = 1;
    while step >= LAST_STEP && evaluations < MOST_EVALUATIONS {
        let mut improved = false;
        for k in 0..members.len() {
            let turn = step * s / members[k].shape.bounding_radius().max(s);
            let dims = if members[k].look.period.is_some() {
                3
            } else {
                2
            };
            for d in 0..dims {
                for sign in [1.0, -1.0] {
                    let mut trial = poses.clone();
                    match d {
                        0 => trial[k].x += sign * step * s,
                        1 => trial[k].y += sign * step * s,
                        _ => trial[k].theta += sign * turn,
                    }
                    let score = window.misfit(members, &trial);
                    evaluations += 1;
                    if score < best {
                        (best, poses, improved) = (score, trial, true);
                        break;
                    }
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    (best, poses)
}

/// True when the footprints at `poses` account for the blob: their union matches the mask to
/// within [`MOST_MISMATCH`] pixels along its outline, each lies almost wholly inside it (and
/// mostly inside the picture), they barely overlap, and none has turned implausibly far from
/// its last-seen heading. Parts beyond the picture's edge are unseen and not counted.
fn verified(window: &Window<'_>, members: &[Member<'_>], poses: &[Pose]) -> bool {
    let cover = window.cover(members, poses);
    let (mut inter, mut union) = (0.0, window.mask_count);
    let mut overlap = 0.0;
    for &at in &cover.touched {
        let s = cover.sum[at];
        let u = s.min(1.0);
        if window.mask[at] {
            inter += u;
        } else {
            union += u;
        }
        overlap += (s - 1.0).max(0.0);
    }
    let outside: f64 = cover.own.iter().map(|o| o[2]).sum();
    union += outside;
    let mismatch = union - inter;
    let smallest = cover
        .own
        .iter()
        .map(|o| o[0] + o[2])
        .fold(f64::INFINITY, f64::min);
    let inside = cover
        .own
        .iter()
        .all(|o| o[1] >= LEAST_INSIDE * (o[0] + o[2]));
    let seen = cover
        .own
        .iter()
        .all(|o| o[0] + o[2] >= LEAST_IN_PICTURE * (o[0] + o[2] + o[3]));
    let turned = members.iter().zip(poses).all(|(m, p)| match m.look.period {
        None => true,
        Some(period) => {
            (nearest_turn(p.theta, period, m.prior.theta) - m.prior.theta).abs() <= MOST_TURN
        }
    });
    inter / union >= LEAST_IOU
        && mismatch / window.outline <= MOST_MISMATCH
        && inside
        && seen
        && overlap <= MOST_OVERLAP * smallest
        && turned
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footprint::footprint;

    /// A 2 mm frame of 300 × 200 pixels (geometry only).
    fn frame() -> Frame {
        Frame {
            width: 300,
            height: 200,
            pixel_size: 0.002,
            origin: [0.0, 0.4],
            pixels: vec![0; 300 * 200],
        }
    }

    /// The region of pixels whose centres any of `parts` covers.
    fn region(f: &Frame, parts: &[(&Shape, Pose)]) -> Region {
        let inside = |col: i64, row: i64| {
            let p = f.to_table(col as f64, row as f64);
            parts.iter().any(|(s, pose)| {
                let (sin, cos) = pose.theta.sin_cos();
                let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
                s.signed_distance([cos * dx + sin * dy, -sin * dx + cos * dy]) < 0.0
            })
        };
        let (mut pixels, mut contour) = (Vec::new(), Vec::new());
        for row in 0..i64::from(f.height) {
            for col in 0..i64::from(f.width) {
                if inside(col, row) {
                    pixels.push([col as u32, row as u32]);
                    let n = [(-1, 0), (1, 0), (0, -1), (0, 1)];
                    if n.iter().any(|(dc, dr)| !inside(col + dc, row + dr)) {
                        contour.push([col as f64, row as f64]);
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

    #[test]
    fn two_touching_disks_split_where_they_are() {
        let f = frame();
        let disk = Shape::Disk { radius: 0.1 };
        let look = footprint(&disk).unwrap();
        let (a, b) = (Pose::new(0.2, 0.2, 0.0), Pose::new(0.4, 0.2, 0.0));
        let r = region(&f, &[(&disk, a), (&disk, b)]);
        // Last seen 2 cm and 1.5 cm away.
        let members = [
            Member {
                shape: &disk,
                look: &look,
                prior: Pose::new(0.18, 0.21, 0.7),
            },
            Member {
                shape: &disk,
                look: &look,
                prior: Pose::new(0.41, 0.185, -0.2),
            },
        ];
        let poses = fit(&f, &r, &members).expect("a verified split");
        assert!(poses[0].distance(&a) < 0.001, "{:?}", poses[0]);
        assert!(poses[1].distance(&b) < 0.001, "{:?}", poses[1]);
        // Disks have no heading: the priors' are kept.
        assert_eq!((poses[0].theta, poses[1].theta), (0.7, -0.2));
    }

    #[test]
    fn a_box_beside_a_disk_splits_with_its_heading() {
        let f = frame();
        let disk = Shape::Disk { radius: 0.08 };
        let bar = Shape::Box {
            length: 0.3,
            width: 0.1,
        };
        let (dl, bl) = (footprint(&disk).unwrap(), footprint(&bar).unwrap());
        let (a, b) = (Pose::new(0.13, 0.2, 0.0), Pose::new(0.35, 0.2, 1.4));
        let r = region(&f, &[(&disk, a), (&bar, b)]);
        let members = [
            Member {
                shape: &disk,
                look: &dl,
                prior: Pose::new(0.12, 0.2, 0.0),
            },
            Member {
                shape: &bar,
                look: &bl,
                prior: Pose::new(0.36, 0.21, 1.3 + std::f64::consts::PI),
            },
        ];
        let poses = fit(&f, &r, &members).expect("a verified split");
        assert!(
            poses[0].distance(&a) < 0.001 && poses[1].distance(&b) < 0.001,
            "{poses:?}"
        );
        // The bar's heading stays on its prior's side of the half turn.
        assert!((poses[1].theta - (1.4 + std::f64::consts::PI)).abs() < 0.5f64.to_radians());
    }

    #[test]
    fn footprints_that_cannot_make_the_blob_are_not_a_split() {
        let f = frame();
        let disk = Shape::Disk { radius: 0.1 };
        let look = footprint(&disk).unwrap();
        // A slab of the two disks' area: no placement of two disks covers it.
        let slab = Shape::Box {
            length: 0.4,
            width: std::f64::consts::PI * 0.05,
        };
        let r = region(&f, &[(&slab, Pose::new(0.3, 0.2, 0.0))]);
        let members = [
            Member {
                shape: &disk,
                look: &look,
                prior: Pose::new(0.2, 0.2, 0.0),
            },
            Member {
                shape: &disk,
                look: &look,
                prior: Pose::new(0.4, 0.2, 0.0),
            },
        ];
        assert_eq!(fit(&f, &r, &members), None);
        assert_eq!(fit(&f, &r, &[]), None);
    }
}
