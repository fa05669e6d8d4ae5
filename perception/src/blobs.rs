//! "Objects were extracted by finding closed contours in a mask image": the mask's connected
//! regions, each with its outer closed contour (Suzuki–Abe border following, from
//! `imageproc`), small holes filled and noise specks dropped.

use image::{GrayImage, Luma};
use imageproc::contours::{BorderType, find_contours};
use imageproc::definitions::Image;
use imageproc::region_labelling::{Connectivity, connected_components};

/// One closed contour of the mask and the pixels it encloses, in pixel coordinates.
pub(crate) struct Region {
    /// Its pixels, `[col, row]`.
    pub pixels: Vec<[u32; 2]>,
    /// Its outer closed contour: the centres of its border pixels, `[col, row]`.
    pub contour: Vec<[f64; 2]>,
    /// True when it reaches the picture's edge, so that part of it may lie outside.
    pub touches_border: bool,
}

/// The closed contours of `mask`, largest region first: regions of fewer than `speck` pixels
/// are noise and dropped; holes of fewer than `max_hole` pixels inside a region are noise and
/// filled.
pub(crate) fn regions(mask: &GrayImage, speck: f64, max_hole: f64) -> Vec<Region> {
    let filled = fill_holes(mask, max_hole);
    let labels = components(&filled, Connectivity::Eight);
    let mut regions = collect_pixels(&labels);
    for c in find_contours::<i32>(&filled) {
        if c.border_type != BorderType::Outer {
            continue;
        }
        let Some(first) = c.points.first() else {
            continue;
        };
        let label = labels.get_pixel(first.x as u32, first.y as u32)[0];
        // Labels run from 1 in the order the regions were collected.
        if let Some(r) = regions.get_mut((label as usize).wrapping_sub(1)) {
            r.contour = c
                .points
                .iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect();
        }
    }
    regions.retain(|r| r.pixels.len() as f64 >= speck && !r.contour.is_empty());
    regions.sort_by_key(|r| std::cmp::Reverse(r.pixels.len()));
    regions
}

/// The connected components of the non-zero pixels of `image`, labelled from 1 (0: none).
/// The image is labelled inside a ring of zeros: `imageproc` overruns its label forest when
/// every pixel is a component of its own (a one-pixel or a checkered picture).
fn components(image: &GrayImage, conn: Connectivity) -> Image<Luma<u32>> {
    let (w, h) = image.dimensions();
    let mut padded = GrayImage::new(w + 2, h + 2);
    for (col, row, p) in image.enumerate_pixels() {
        padded.put_pixel(col + 1, row + 1, *p);
    }
    let labels = connected_components(&padded, conn, Luma([0u8]));
    image::imageops::crop_imm(&labels, 1, 1, w, h).to_image()
}

/// The pixels of every labelled region, and whether each reaches the picture's edge.
fn collect_pixels(labels: &Image<Luma<u32>>) -> Vec<Region> {
    let (w, h) = labels.dimensions();
    let count = labels.as_raw().iter().copied().max().unwrap_or(0) as usize;
    let mut regions: Vec<Region> = (1..=count as u32)
        .map(|_| Region {
            pixels: Vec::new(),
            contour: Vec::new(),
            touches_border: false,
        })
        .collect();
    for (col, row, l) in labels.enumerate_pixels() {
        if l[0] == 0 {
            continue;
        }
        let r = &mut regions[l[0] as usize - 1];
        r.pixels.push([col, row]);
        r.touches_border |= col == 0 || row == 0 || col + 1 == w || row + 1 == h;
    }
    regions
}

/// The mask with its small holes filled: pockets of table, not reaching the picture's edge,
/// smaller than `max_hole` pixels, are noise inside an object's face.
fn fill_holes(mask: &GrayImage, max_hole: f64) -> GrayImage {
    let (w, h) = mask.dimensions();
    let mut table = mask.clone();
    for p in table.pixels_mut() {
        p[0] = if p[0] == 0 { 255 } else { 0 };
    }
    let pockets = components(&table, Connectivity::Four);
    let count = pockets.as_raw().iter().copied().max().unwrap_or(0) as usize;
    let mut size = vec![0usize; count + 1];
    let mut open = vec![false; count + 1];
    for (col, row, l) in pockets.enumerate_pixels() {
        size[l[0] as usize] += 1;
        open[l[0] as usize] |= col == 0 || row == 0 || col + 1 == w || row + 1 == h;
    }
    let mut filled = mask.clone();
    for (p, l) in filled.pixels_mut().zip(pockets.pixels()) {
        let l = l[0] as usize;
        if l != 0 && !open[l] && (size[l] as f64) < max_hole {
            p[0] = 255;
        }
    }
    filled
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_mask() -> GrayImage {
        let mut m = GrayImage::new(60, 40);
        for row in 10..30 {
            for col in 10..30 {
                m.put_pixel(col, row, Luma([255]));
            }
        }
        // A one-pixel hole inside, a speck elsewhere, and a region cut by the edge.
        m.put_pixel(20, 20, Luma([0]));
        m.put_pixel(45, 5, Luma([255]));
        for row in 15..25 {
            for col in 52..60 {
                m.put_pixel(col, row, Luma([255]));
            }
        }
        m
    }

    #[test]
    fn contours_enclose_regions_with_holes_filled_and_specks_dropped() {
        let r = regions(&square_mask(), 5.0, 10.0);
        assert_eq!(r.len(), 2, "the speck is dropped");
        let square = &r[0];
        assert_eq!(square.pixels.len(), 400, "the hole is filled");
        assert!(!square.touches_border);
        assert!(square.contour.contains(&[10.0, 10.0]) && square.contour.contains(&[29.0, 29.0]));
        assert!(
            square
                .contour
                .iter()
                .all(|p| p[0] == 10.0 || p[0] == 29.0 || p[1] == 10.0 || p[1] == 29.0)
        );
        assert!(r[1].touches_border);
        assert!(square.pixels.contains(&[20, 20]));
    }

    #[test]
    fn a_large_enclosed_pocket_stays_table() {
        let mut m = GrayImage::new(40, 40);
        for row in 5..35 {
            for col in 5..35 {
                let ring = !(10..30).contains(&row) || !(10..30).contains(&col);
                m.put_pixel(col, row, Luma([if ring { 255 } else { 0 }]));
            }
        }
        let r = regions(&m, 5.0, 100.0);
        assert_eq!(r[0].pixels.len(), 900 - 400);
    }
}
