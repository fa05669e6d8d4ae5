//! Planar geometry of footprints — the bottom of the crate, importing none of it: the
//! [`Shape`] of a footprint and headings (one definition, in `taskspace-domain`), outlines and their convex decomposition (ear clipping
//! followed by Hertel–Mehlhorn merging), bounding boxes, and the support points ("feet") that
//! spread an object's weight evenly over its footprint.

const EPS: f64 = 1e-12;

pub use taskspace_domain::{Shape, wrap_angle};

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn signed_area(points: &[[f64; 2]]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    ((d1 > EPS && d2 < -EPS) || (d1 < -EPS && d2 > EPS))
        && ((d3 > EPS && d4 < -EPS) || (d3 < -EPS && d4 > EPS))
}

/// A simple polygon, counter-clockwise, without repeated vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    points: Vec<[f64; 2]>,
}

impl Outline {
    /// Normalises an outline (drops a closing point equal to the first and repeated vertices,
    /// orients it counter-clockwise) and checks that it is a simple polygon of non-zero area.
    /// The error says what is wrong, for a field-path message.
    pub fn new(points: &[[f64; 2]]) -> Result<Self, String> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for &p in points {
            if pts
                .last()
                .is_some_and(|q: &[f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]) < 1e-9)
            {
                continue;
            }
            pts.push(p);
        }
        while pts.len() > 1 {
            let (f, l) = (pts[0], pts[pts.len() - 1]);
            if (f[0] - l[0]).hypot(f[1] - l[1]) < 1e-9 {
                pts.pop();
            } else {
                break;
            }
        }
        if pts.len() < 3 {
            return Err(format!(
                "needs at least 3 distinct vertices, got {}",
                pts.len()
            ));
        }
        let area = signed_area(&pts);
        if area.abs() < 1e-10 {
            return Err(format!("encloses no area ({area:e} m²)"));
        }
        if area < 0.0 {
            pts.reverse();
        }
        let n = pts.len();
        for i in 0..n {
            for j in i + 1..n {
                if j == i + 1 || (i == 0 && j == n - 1) {
                    continue;
                }
                if segments_cross(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]) {
                    return Err(format!("edges {i} and {j} cross: not a simple polygon"));
                }
            }
        }
        Ok(Self { points: pts })
    }

    /// The outline of a shape: a box's rectangle, a disk as a regular 32-gon, a polygon's own.
    pub fn of_shape(shape: &Shape) -> Result<Self, String> {
        match shape {
            Shape::Disk { radius } => Self::new(
                &(0..32)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 32.0;
                        [radius * a.cos(), radius * a.sin()]
                    })
                    .collect::<Vec<_>>(),
            ),
            Shape::Box { length, width } => {
                let (hx, hy) = (length / 2.0, width / 2.0);
                Self::new(&[[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
            }
            Shape::Polygon { points } => Self::new(points),
        }
    }

    /// The vertices, counter-clockwise.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The enclosed area, m².
    pub fn area(&self) -> f64 {
        signed_area(&self.points)
    }

    /// Whether every vertex turns left (collinear vertices allowed).
    pub fn is_convex(&self) -> bool {
        is_convex(&self.points)
    }

    /// Whether a point lies inside (even-odd rule).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let mut inside = false;
        let n = self.points.len();
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            if (a[1] > p[1]) != (b[1] > p[1])
                && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
            {
                inside = !inside;
            }
        }
        inside
    }

    /// Distance from a point to the outline's boundary (positive outside and inside alike).
    pub fn boundary_distance(&self, p: [f64; 2]) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.points[i], self.points[(i + 1) % n]);
                let (vx, vy) = (b[0] - a[0], b[1] - a[1]);
                let t = (((p[0] - a[0]) * vx + (p[1] - a[1]) * vy) / (vx * vx + vy * vy))
                    .clamp(0.0, 1.0);
                (p[0] - a[0] - t * vx).hypot(p[1] - a[1] - t * vy)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The outline with vertices dropped while each lies within `tolerance` (meters) of the line
    /// through its neighbours: removes the near-flat runs of finely sampled curves, which make
    /// nearly coplanar prism faces that collision queries handle poorly. Keeps at least three.
    pub fn simplified(&self, tolerance: f64) -> Self {
        let mut pts = self.points.clone();
        loop {
            let n = pts.len();
            if n <= 3 {
                break;
            }
            let (mut best, mut best_dev) = (None, tolerance);
            for i in 0..n {
                let (a, p, b) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                if len < EPS {
                    continue;
                }
                let dev = cross(a, b, p).abs() / len;
                if dev < best_dev {
                    best = Some(i);
                    best_dev = dev;
                }
            }
            match best {
                Some(i) => {
                    pts.remove(i);
                }
                None => break,
            }
        }
        Self { points: pts }
    }

    /// The outline rotated counter-clockwise by `angle` about the origin.
    pub fn rotated(&self, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self {
            points: self
                .points
                .iter()
                .map(|p| [c * p[0] - s * p[1], s * p[0] + c * p[1]])
                .collect(),
        }
    }

    /// Convex pieces whose union is the outline: the outline itself if convex, otherwise an
    /// ear-clipping triangulation whose triangles are merged greedily while the union stays
    /// convex (Hertel–Mehlhorn; at most four times the optimal number of pieces).
    pub fn convex_pieces(&self) -> Vec<Vec<[f64; 2]>> {
        if self.is_convex() {
            return vec![self.points.clone()];
        }
        let pts = &self.points;
        let mut pieces: Vec<Vec<usize>> =
            triangulate(pts).into_iter().map(|t| t.to_vec()).collect();
        'merge: loop {
            for i in 0..pieces.len() {
                for j in i + 1..pieces.len() {
                    if let Some(m) = merge_if_convex(pts, &pieces[i], &pieces[j]) {
                        pieces[i] = m;
                        pieces.swap_remove(j);
                        continue 'merge;
                    }
                }
            }
            break;
        }
        pieces
            .into_iter()
            .map(|p| p.into_iter().map(|k| pts[k]).collect())
            .collect()
    }

    /// Support points spread evenly over the footprint, about `target` of them: centres of a
    /// square grid that fall inside (at least three; falls back to vertices pulled inwards).
    pub fn support_points(&self, target: usize) -> Vec<[f64; 2]> {
        let (lo, hi) = bounds(&self.points);
        let spacing = (self.area() / target.max(3) as f64).sqrt();
        let nx = (((hi[0] - lo[0]) / spacing).round() as usize).max(1);
        let ny = (((hi[1] - lo[1]) / spacing).round() as usize).max(1);
        let (sx, sy) = ((hi[0] - lo[0]) / nx as f64, (hi[1] - lo[1]) / ny as f64);
        let mut out = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let p = [lo[0] + (i as f64 + 0.5) * sx, lo[1] + (j as f64 + 0.5) * sy];
                if self.contains(p) {
                    out.push(p);
                }
            }
        }
        if out.len() < 3 {
            let c = self.centroid();
            out = self
                .points
                .iter()
                .map(|p| [c[0] + 0.7 * (p[0] - c[0]), c[1] + 0.7 * (p[1] - c[1])])
                .collect();
        }
        out
    }

    /// The area centroid.
    pub fn centroid(&self) -> [f64; 2] {
        let n = self.points.len();
        let (mut cx, mut cy) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            let w = a[0] * b[1] - b[0] * a[1];
            cx += (a[0] + b[0]) * w;
            cy += (a[1] + b[1]) * w;
        }
        let a6 = 6.0 * self.area();
        [cx / a6, cy / a6]
    }
}

fn is_convex(points: &[[f64; 2]]) -> bool {
    let n = points.len();
    let scale =
        bounds(points).1[0] - bounds(points).0[0] + bounds(points).1[1] - bounds(points).0[1];
    (0..n).all(|i| {
        cross(points[i], points[(i + 1) % n], points[(i + 2) % n]) >= -1e-9 * scale * scale
    })
}

fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

fn in_triangle(p: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    cross(a, b, p) >= -EPS && cross(b, c, p) >= -EPS && cross(c, a, p) >= -EPS
}

/// Ear clipping of a simple counter-clockwise polygon into triangles of vertex indices.
fn triangulate(pts: &[[f64; 2]]) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..pts.len()).collect();
    let mut tris = Vec::with_capacity(pts.len().saturating_sub(2));
    let mut guard = 0;
    while idx.len() > 3 && guard < 10 * pts.len() * pts.len() {
        guard += 1;
        let n = idx.len();
        let mut clipped = false;
        for i in 0..n {
            let (ia, ib, ic) = (idx[(i + n - 1) % n], idx[i], idx[(i + 1) % n]);
            let (a, b, c) = (pts[ia], pts[ib], pts[ic]);
            if cross(a, b, c) <= EPS {
                continue;
            }
            let blocked = idx
                .iter()
                .any(|&k| k != ia && k != ib && k != ic && in_triangle(pts[k], a, b, c));
            if !blocked {
                tris.push([ia, ib, ic]);
                idx.remove(i);
                clipped = true;
                break;
            }
        }
        if !clipped {
            // Only collinear runs remain: drop a flat vertex.
            let n = idx.len();
            if let Some(i) = (0..n).find(|&i| {
                cross(
                    pts[idx[(i + n - 1) % n]],
                    pts[idx[i]],
                    pts[idx[(i + 1) % n]],
                )
                .abs()
                    <= EPS
            }) {
                idx.remove(i);
            } else {
                break;
            }
        }
    }
    if idx.len() == 3 && cross(pts[idx[0]], pts[idx[1]], pts[idx[2]]) > EPS {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

/// Merges two counter-clockwise pieces that share an edge, if the union is convex.
fn merge_if_convex(pts: &[[f64; 2]], p: &[usize], q: &[usize]) -> Option<Vec<usize>> {
    let (np, nq) = (p.len(), q.len());
    for i in 0..np {
        let (a, b) = (p[i], p[(i + 1) % np]);
        for j in 0..nq {
            if q[j] == b && q[(j + 1) % nq] == a {
                // p: ... a b ...; q: ... b a ... → walk p from b to a, then q from a to b.
                let mut merged = Vec::with_capacity(np + nq - 2);
                for k in 0..np {
                    merged.push(p[(i + 1 + k) % np]);
                }
                for k in 2..nq {
                    merged.push(q[(j + k) % nq]);
                }
                let coords: Vec<[f64; 2]> = merged.iter().map(|&k| pts[k]).collect();
                return is_convex(&coords).then_some(merged);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_shape() -> Vec<[f64; 2]> {
        vec![
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ]
    }

    #[test]
    fn normalises_orientation_and_closing_point() {
        let mut cw = vec![[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
        let o = Outline::new(&cw).unwrap();
        assert_eq!(o.points().len(), 4);
        assert!((o.area() - 1.0).abs() < 1e-12);
        cw.truncate(2);
        assert!(Outline::new(&cw).is_err());
    }

    #[test]
    fn rejects_self_intersecting_outlines() {
        let bowtie = [[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]];
        assert!(Outline::new(&bowtie).unwrap_err().contains("cross"));
    }

    #[test]
    fn concave_outline_decomposes_into_convex_pieces_of_the_same_area() {
        let o = Outline::new(&l_shape()).unwrap();
        assert!(!o.is_convex());
        let pieces = o.convex_pieces();
        assert!(pieces.len() >= 2 && pieces.len() <= 4, "{pieces:?}");
        let total: f64 = pieces.iter().map(|p| signed_area(p)).sum();
        assert!((total - 3.0).abs() < 1e-9, "{total}");
        assert!(pieces.iter().all(|p| is_convex(p) && signed_area(p) > 0.0));
    }

    #[test]
    fn convex_outline_is_one_piece() {
        let o = Outline::of_shape(&Shape::Disk { radius: 0.1 }).unwrap();
        assert!(o.is_convex());
        assert_eq!(o.convex_pieces().len(), 1);
    }

    #[test]
    fn support_points_lie_inside_and_balance_a_box() {
        let o = Outline::of_shape(&Shape::Box {
            length: 0.2,
            width: 0.1,
        })
        .unwrap();
        let feet = o.support_points(20);
        assert!(feet.len() >= 12, "{}", feet.len());
        assert!(feet.iter().all(|&p| o.contains(p)));
        let cx: f64 = feet.iter().map(|p| p[0]).sum::<f64>() / feet.len() as f64;
        let cy: f64 = feet.iter().map(|p| p[1]).sum::<f64>() / feet.len() as f64;
        assert!(cx.abs() < 1e-9 && cy.abs() < 1e-9);
        let l = Outline::new(&l_shape()).unwrap();
        assert!(l.support_points(20).iter().all(|&p| l.contains(p)));
    }
}
