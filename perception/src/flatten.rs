//! Flattening the uneven light before the threshold: the paper's "simple threshold-based
//! segmentation" needs one grey for the table everywhere, and a real lamp gives a gradient and
//! a vignette. The table's light field is fitted as a smooth surface to the bare-table parts of
//! the picture and divided out.

use taskspace_domain::Frame;

/// The picture with the light divided out: each pixel's deviation from the bare table, in grey
/// levels of the table at the light's mean.
pub(crate) struct Flat {
    /// Deviation from the table's grey, row-major like the frame (objects brighter than the
    /// table are positive, darker ones negative).
    pub deviation: Vec<f32>,
}

/// Terms of the light field: a quadratic in the picture's normalised coordinates, which holds a
/// linear gradient and a vignette.
const TERMS: usize = 6;
/// The first round's bound on a block's distance from the median grey, as a share of it: more
/// than the light's unevenness (±30 %), less than a bright object's contrast.
const FIRST_BOUND: f64 = 0.45;
/// Rounds of fitting and dropping the blocks that do not look like bare table.
const ROUNDS: usize = 8;
/// Blocks farther from a round's fit than this many robust spreads of the kept blocks'
/// residuals are dropped in the next round.
const SPREADS: f64 = 3.0;
/// A block whose median lies within this many grey levels of a fitted surface lies on it:
/// far more than a bare block's median varies (noise over some 250 pixels), far less than the
/// dimmest object's contrast.
const ON_SURFACE: f64 = 3.0;
/// How many blocks one block on the picture's rim counts for in choosing the table's surface:
/// objects stand on the table, so its edge is mostly bare.
const RIM_WEIGHT: usize = 4;

/// One block of the picture: its centre (normalised) and its median grey.
struct Sample {
    u: f64,
    v: f64,
    grey: f64,
}

/// Divides the light out of `frame`: fits the table's light field and returns every pixel's
/// deviation from it.
pub(crate) fn flatten(frame: &Frame) -> Flat {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let samples = block_medians(frame);
    let field = fit_field(&samples);
    let mut deviation = Vec::with_capacity(w * h);
    let mut sum = 0.0;
    let background: Vec<f64> = (0..w * h)
        .map(|i| {
            let [u, v] = normalised((i % w) as f64 + 0.5, (i / w) as f64 + 0.5, w, h);
            let b = eval(&field, u, v).max(1.0);
            sum += b;
            b
        })
        .collect();
    let table_grey = sum / (w * h) as f64;
    for (g, b) in frame.pixels.iter().zip(&background) {
        deviation.push(((f64::from(*g) - b) * table_grey / b) as f32);
    }
    Flat { deviation }
}

/// A point of the picture, `x` columns and `y` rows from its top-left corner, in coordinates
/// running from −1 to 1 across it.
fn normalised(x: f64, y: f64, w: usize, h: usize) -> [f64; 2] {
    [x / w as f64 * 2.0 - 1.0, y / h as f64 * 2.0 - 1.0]
}

/// The side of a block: some 16 pixels, fewer on a small picture.
fn block_side(w: usize, h: usize) -> usize {
    (w.min(h) / 6).clamp(1, 16)
}

/// The median grey of each block of the picture, a statistic an object covering part of the
/// block barely moves.
fn block_medians(frame: &Frame) -> Vec<Sample> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let side = block_side(w, h);
    let mut out = Vec::new();
    for r0 in (0..h).step_by(side) {
        for c0 in (0..w).step_by(side) {
            let (r1, c1) = ((r0 + side).min(h), (c0 + side).min(w));
            let mut hist = [0u32; 256];
            for row in r0..r1 {
                for g in &frame.pixels[row * w + c0..row * w + c1] {
                    hist[usize::from(*g)] += 1;
                }
            }
            let n = ((r1 - r0) * (c1 - c0)) as u32;
            let [u, v] = normalised((c0 + c1) as f64 / 2.0, (r0 + r1) as f64 / 2.0, w, h);
            out.push(Sample {
                u,
                v,
                grey: hist_median(&hist, n),
            });
        }
    }
    out
}

/// The median of `n` values given as a 256-bin histogram.
fn hist_median(hist: &[u32; 256], n: u32) -> f64 {
    let mut seen = 0;
    for (g, c) in hist.iter().enumerate() {
        seen += c;
        if 2 * seen >= n {
            return g as f64;
        }
    }
    255.0
}

/// The quadratic's terms at `(u, v)`.
fn terms(u: f64, v: f64) -> [f64; TERMS] {
    [1.0, u, v, u * u, u * v, v * v]
}

/// The light field at `(u, v)`.
fn eval(field: &[f64; TERMS], u: f64, v: f64) -> f64 {
    terms(u, v).iter().zip(field).map(|(t, c)| t * c).sum()
}

/// Fits the light field to the blocks: from each of a few starting guesses of which blocks are
/// bare table, rounds of fitting and dropping the blocks that lie far from the fit (objects,
/// and blocks an object's edge crosses); of the surfaces found, the one that the most blocks
/// lie on is the table's (the rim's blocks, mostly bare, counting extra). One start keeps the blocks near the median block's grey (bright
/// objects never pull it), one the darker half, one the brighter half and one the picture's
/// rim: when low-contrast objects cover much of the table, the median block's neighbourhood
/// holds objects as well as table, and only a start on one side of it finds the table alone.
fn fit_field(samples: &[Sample]) -> [f64; TERMS] {
    let constant = constant_field(samples);
    let grey = constant[0];
    let first = FIRST_BOUND * grey.abs();
    let rim = rim_of(samples);
    let starts: [Vec<bool>; 4] = [
        samples
            .iter()
            .map(|s| (s.grey - grey).abs() <= first)
            .collect(),
        samples.iter().map(|s| s.grey <= grey).collect(),
        samples.iter().map(|s| s.grey >= grey).collect(),
        rim.clone(),
    ];
    let mut best = (0usize, constant);
    for (k, keep) in starts.into_iter().enumerate() {
        let field = refine(samples, keep, constant);
        let on: usize = samples
            .iter()
            .zip(&rim)
            .filter(|(s, _)| (s.grey - eval(&field, s.u, s.v)).abs() <= ON_SURFACE)
            .map(|(_, r)| if *r { RIM_WEIGHT } else { 1 })
            .sum();
        if k == 0 || on > best.0 {
            best = (on, field);
        }
    }
    best.1
}

/// The blocks on the picture's rim (its outermost ring of blocks), where a table's edge is
/// mostly bare.
fn rim_of(samples: &[Sample]) -> Vec<bool> {
    let (lo_u, hi_u, lo_v, hi_v) = samples.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), s| (a.min(s.u), b.max(s.u), c.min(s.v), d.max(s.v)),
    );
    samples
        .iter()
        .map(|s| s.u == lo_u || s.u == hi_u || s.v == lo_v || s.v == hi_v)
        .collect()
}

/// Rounds of fitting the surface to the kept blocks and keeping only the blocks near it,
/// from `keep`; `fallback` when too few blocks are left for a surface.
fn refine(samples: &[Sample], mut keep: Vec<bool>, fallback: [f64; TERMS]) -> [f64; TERMS] {
    let mut field = fallback;
    for _ in 0..ROUNDS {
        match least_squares(samples, &keep) {
            Some(f) => field = f,
            None => return field,
        }
        let residuals: Vec<f64> = samples
            .iter()
            .map(|s| (s.grey - eval(&field, s.u, s.v)).abs())
            .collect();
        let kept: Vec<f64> = residuals
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| *r)
            .collect();
        let spread = 1.4826 * median(kept).unwrap_or(0.0);
        let bound = (SPREADS * spread).max(1.5);
        keep = residuals.iter().map(|r| *r <= bound).collect();
    }
    field
}

/// The field of one grey everywhere: the median block, the fallback when too few blocks are
/// left for a surface.
fn constant_field(samples: &[Sample]) -> [f64; TERMS] {
    let grey = median(samples.iter().map(|s| s.grey).collect()).unwrap_or(0.0);
    let mut f = [0.0; TERMS];
    f[0] = grey;
    f
}

/// The median of `values` (none for no values).
fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// The least-squares quadratic through the kept blocks, none when they are too few or too
/// bunched to fix it.
fn least_squares(samples: &[Sample], keep: &[bool]) -> Option<[f64; TERMS]> {
    let mut a = [[0.0; TERMS]; TERMS];
    let mut b = [0.0; TERMS];
    let mut n = 0;
    for (s, _) in samples.iter().zip(keep).filter(|(_, k)| **k) {
        let t = terms(s.u, s.v);
        for i in 0..TERMS {
            for j in 0..TERMS {
                a[i][j] += t[i] * t[j];
            }
            b[i] += t[i] * s.grey;
        }
        n += 1;
    }
    if n < 3 * TERMS {
        return None;
    }
    solve(a, b)
}

/// Solves `a x = b` by Gaussian elimination with partial pivoting; none when `a` is singular.
fn solve(mut a: [[f64; TERMS]; TERMS], mut b: [f64; TERMS]) -> Option<[f64; TERMS]> {
    for col in 0..TERMS {
        let pivot = (col..TERMS).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-9 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let (top, below) = a.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for (r, row) in below.iter_mut().enumerate() {
            let f = row[col] / pivot_row[col];
            for (x, p) in row.iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
            b[col + 1 + r] -= f * b[col];
        }
    }
    let mut x = [0.0; TERMS];
    for row in (0..TERMS).rev() {
        let tail: f64 = (row + 1..TERMS).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - tail) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 200 × 100 table lit 30 % unevenly (a gradient and a vignette) with a bright square on
    /// it.
    fn lit_frame() -> Frame {
        let (w, h) = (200usize, 100usize);
        let mut pixels = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                let [u, v] = normalised(col as f64 + 0.5, row as f64 + 0.5, w, h);
                let light = 1.0 + 0.3 * (0.7 * u - 0.3 * (u * u + v * v) / 2.0);
                let object = (40..80).contains(&col) && (30..70).contains(&row);
                let grey = if object { 200.0 } else { 80.0 };
                pixels.push((grey * light).round() as u8);
            }
        }
        Frame {
            width: w as u32,
            height: h as u32,
            pixel_size: 0.002,
            origin: [0.0, 0.2],
            pixels,
        }
    }

    #[test]
    fn the_light_is_divided_out_and_the_object_kept() {
        let frame = lit_frame();
        let flat = flatten(&frame);
        let w = frame.width as usize;
        // Bare table at both ends of the gradient reads the same after flattening...
        for (col, row) in [(2, 50), (197, 50), (100, 2), (150, 95)] {
            let d = flat.deviation[row * w + col];
            assert!(d.abs() < 1.5, "table at ({col}, {row}) deviates {d}");
        }
        // ...while before it differed by tens of grey levels.
        assert!(frame.pixels[50 * w + 197] as i32 - frame.pixels[50 * w + 2] as i32 > 30);
        let inside = flat.deviation[50 * w + 60] as f64;
        assert!((inside - 120.0).abs() < 6.0, "object deviates {inside}");
    }

    #[test]
    fn many_dim_objects_covering_much_of_the_table_are_not_taken_for_it() {
        // A 240 × 160 table lit 25 % unevenly with noise, two fifths of it under objects only
        // 25 grey levels brighter than the table: the median block's neighbourhood holds both.
        let (w, h) = (240usize, 160usize);
        let object = |col: usize, row: usize| {
            let disk = |cx: f64, cy: f64| (col as f64 - cx).hypot(row as f64 - cy) < 38.0;
            disk(50.0, 50.0)
                || disk(190.0, 50.0)
                || disk(120.0, 112.0)
                || disk(50.0, 115.0)
                || ((85..155).contains(&col) && (15..70).contains(&row))
        };
        let mut state = 7u32;
        let mut pixels = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                let [u, v] = normalised(col as f64 + 0.5, row as f64 + 0.5, w, h);
                let gradient = (u + v) / 2f64.sqrt();
                let light = 1.0 + 0.25 * (0.7 * gradient - 0.3 * (u * u + v * v) / 2.0);
                let grey = if object(col, row) { 105.0 } else { 80.0 };
                // Noise of about 3 grey levels: a sum of three uniform draws.
                let noise: f64 = (0..3)
                    .map(|_| {
                        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        f64::from(state >> 8) / f64::from(1u32 << 24) * 6.0 - 3.0
                    })
                    .sum();
                pixels.push((grey * light + noise).round() as u8);
            }
        }
        let covered = (0..w * h).filter(|i| object(i % w, i / w)).count();
        assert!(covered * 100 > 38 * w * h, "{covered}");
        let frame = Frame {
            width: w as u32,
            height: h as u32,
            pixel_size: 0.002,
            origin: [0.0, 0.32],
            pixels,
        };
        let flat = flatten(&frame);
        // The mean deviation of the table's and the objects' pixels in each 20 × 20 tile.
        for tile in 0..(w / 20) * (h / 20) {
            let (c0, r0) = ((tile % (w / 20)) * 20, (tile / (w / 20)) * 20);
            let mut sums = [(0.0, 0.0); 2];
            for row in r0..r0 + 20 {
                for col in c0..c0 + 20 {
                    let s = &mut sums[usize::from(object(col, row))];
                    s.0 += f64::from(flat.deviation[row * w + col]);
                    s.1 += 1.0;
                }
            }
            let [(table, nt), (objects, no)] = sums;
            if nt > 100.0 {
                let d = table / nt;
                assert!(d.abs() < 1.5, "table in tile at ({c0}, {r0}) deviates {d}");
            }
            if no > 100.0 {
                let d = objects / no;
                assert!(
                    (d - 25.0).abs() < 3.0,
                    "objects at ({c0}, {r0}) deviate {d}"
                );
            }
        }
    }

    #[test]
    fn a_tiny_picture_falls_back_to_one_grey() {
        let frame = Frame {
            width: 3,
            height: 2,
            pixel_size: 0.01,
            origin: [0.0, 0.02],
            pixels: vec![80, 80, 80, 80, 200, 80],
        };
        let flat = flatten(&frame);
        assert!(flat.deviation[0].abs() < 1e-3);
        assert!((flat.deviation[4] - 120.0).abs() < 1e-3);
    }
}
