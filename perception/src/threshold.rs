//! The paper's "simple threshold-based segmentation scheme": one global threshold on the
//! flattened picture, chosen from the picture itself by Otsu's method, splitting the table
//! from the objects' top faces. A second Otsu pass over what the first left out catches
//! objects whose grey is close to the table's ("low contrast"), which one split between the
//! table and the brightest objects would miss.

use crate::flatten::Flat;
use image::GrayImage;
use imageproc::distance_transform::Norm;
use imageproc::morphology::dilate;

/// Width of one histogram bin, grey levels.
const BIN: f64 = 0.25;
/// Bins of the deviation histogram (0–256 grey levels).
const BINS: usize = 1024;
/// No threshold lies closer to the table than this many noise deviations: bare table never
/// becomes an object.
const NOISE_FLOOR: f64 = 4.5;
/// Pixels this many noise deviations from the table surely belong to an object.
const SURE: f64 = 6.0;
/// Share of the smallest object's area that must lie between the noise and the first
/// threshold, away from any bright object's edge, for a second, lower threshold.
const LOW_CONTRAST_SHARE: f64 = 0.25;
/// Pixels around what the first threshold found that are its edges' blur, not new objects.
const EDGE_BAND: u8 = 3;

/// The mask image of the paper: which pixels are objects.
pub(crate) struct Segmentation {
    /// The global threshold on the deviation from the table's grey (grey levels).
    pub threshold: f64,
    /// 255 for object pixels, 0 for table.
    pub mask: GrayImage,
}

/// Thresholds the flattened picture (`w` × `h`) on each pixel's distance from the table's grey;
/// `smallest` is the smallest object's area in pixels, the size below which a group of
/// low-contrast pixels is not worth a threshold of its own.
pub(crate) fn segment(flat: &Flat, w: u32, h: u32, smallest: f64) -> Segmentation {
    let noise = noise(flat, w as usize);
    let floor = NOISE_FLOOR * noise;
    let all = histogram(flat.deviation.iter().map(|d| d.abs()));
    // One grey everywhere: nothing stands out of the table.
    let first = otsu(&all).unwrap_or(floor).max(floor);
    let strong = mask_at(flat, w, h, first);
    let near = dilate(&strong, Norm::LInf, EDGE_BAND);
    let rest = histogram(
        flat.deviation
            .iter()
            .zip(near.as_raw())
            .filter(|(_, n)| **n == 0)
            .map(|(d, _)| d.abs()),
    );
    let sure = count_from(&rest, SURE * noise) as f64;
    let mut threshold = first;
    if sure >= LOW_CONTRAST_SHARE * smallest {
        let second = otsu(&rest).unwrap_or(first);
        threshold = second.min(first);
    }
    threshold = threshold.max(floor);
    Segmentation {
        threshold,
        mask: mask_at(flat, w, h, threshold),
    }
}

/// The mask of pixels deviating from the table by `t` or more.
fn mask_at(flat: &Flat, w: u32, h: u32, t: f64) -> GrayImage {
    let raw = flat
        .deviation
        .iter()
        .map(|d| if f64::from(d.abs()) >= t { 255 } else { 0 })
        .collect();
    GrayImage::from_raw(w, h, raw).unwrap_or_else(|| GrayImage::new(w, h))
}

/// A histogram of values in bins of [`BIN`] grey levels; values past the last bin go in it.
fn histogram(values: impl Iterator<Item = f32>) -> Vec<u64> {
    let mut hist = vec![0u64; BINS];
    for v in values {
        let b = (f64::from(v) / BIN).clamp(0.0, (BINS - 1) as f64) as usize;
        hist[b] += 1;
    }
    hist
}

/// The pixel noise (standard deviation, grey levels) from the differences of neighbouring
/// pixels along rows: their median is 0.6745·√2 σ for white noise, and the few differences
/// across an object's outline barely move it. At least half a grey level (quantisation).
fn noise(flat: &Flat, w: usize) -> f64 {
    let diffs = flat
        .deviation
        .chunks(w.max(1))
        .flat_map(|row| row.windows(2).map(|p| (p[1] - p[0]).abs()));
    let hist = histogram(diffs);
    let n: u64 = hist.iter().sum();
    let mut seen = 0;
    let mut median = 0.0;
    for (b, c) in hist.iter().enumerate() {
        seen += c;
        if 2 * seen >= n && seen > 0 {
            // The middle of the bin: integer grey levels put whole bins at the median.
            median = (b as f64 + 0.5) * BIN;
            break;
        }
    }
    (median / (0.6745 * std::f64::consts::SQRT_2)).max(0.5)
}

/// How many values lie at `t` or above.
fn count_from(hist: &[u64], t: f64) -> u64 {
    let first = ((t / BIN).ceil().max(0.0) as usize).min(BINS);
    hist[first..].iter().sum()
}

/// Otsu's threshold: the bin edge that splits the histogram into two classes of greatest
/// between-class variance. None when every value falls in one bin.
pub(crate) fn otsu(hist: &[u64]) -> Option<f64> {
    let n: f64 = hist.iter().sum::<u64>() as f64;
    let total: f64 = hist
        .iter()
        .enumerate()
        .map(|(b, c)| b as f64 * *c as f64)
        .sum();
    let (mut w0, mut s0) = (0.0, 0.0);
    let mut best: Option<(f64, usize)> = None;
    for (b, c) in hist.iter().enumerate().take(hist.len().saturating_sub(1)) {
        w0 += *c as f64;
        s0 += b as f64 * *c as f64;
        let w1 = n - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = s0 / w0 - (total - s0) / w1;
        let between = w0 * w1 * d * d;
        if best.is_none_or(|(v, _)| between > v) {
            best = Some((between, b));
        }
    }
    best.map(|(_, b)| (b + 1) as f64 * BIN)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flattened picture of `w` × `h` with noise-like table values and a square object.
    fn flat(w: u32, h: u32, object: f32, square: std::ops::Range<u32>) -> Flat {
        let mut deviation = Vec::new();
        for row in 0..h {
            for col in 0..w {
                // A deterministic spread of ±3 grey levels on the table.
                let hash = (col.wrapping_mul(2_654_435_761) ^ row.wrapping_mul(40_503)) >> 7;
                let noise = (hash % 7) as f32 - 3.0;
                let inside = square.contains(&col) && square.contains(&row);
                deviation.push(if inside { object + noise } else { noise });
            }
        }
        Flat { deviation }
    }

    #[test]
    fn otsu_splits_between_the_two_greys() {
        let mut hist = vec![0u64; BINS];
        hist[(80.0 / BIN) as usize] = 900;
        hist[(200.0 / BIN) as usize] = 100;
        let t = otsu(&hist).unwrap();
        assert!(t > 80.0 && t <= 200.0, "{t}");
        assert_eq!(otsu(&[5, 0, 0]), None);
    }

    #[test]
    fn the_threshold_lies_between_table_and_object() {
        let f = flat(100, 100, 120.0, 30..60);
        let s = segment(&f, 100, 100, 900.0);
        assert!(s.threshold > 10.0 && s.threshold < 110.0, "{}", s.threshold);
        let objects = s.mask.as_raw().iter().filter(|m| **m > 0).count();
        assert_eq!(objects, 900);
    }

    #[test]
    fn a_low_contrast_object_beside_a_bright_one_is_kept() {
        let mut f = flat(200, 100, 120.0, 10..50);
        for row in 20..70 {
            for col in 120..170 {
                f.deviation[row * 200 + col] += 25.0;
            }
        }
        let s = segment(&f, 200, 100, 1600.0);
        assert!(s.threshold < 20.0, "{}", s.threshold);
        assert_eq!(s.mask.get_pixel(145, 45)[0], 255);
        assert_eq!(s.mask.get_pixel(100, 90)[0], 0);
    }

    #[test]
    fn a_bare_table_gives_no_object() {
        let f = flat(100, 100, 0.0, 0..0);
        let s = segment(&f, 100, 100, 400.0);
        assert!(s.mask.as_raw().iter().all(|m| *m == 0), "{}", s.threshold);
    }
}
