//! The overhead camera's picture: an orthographic top-down grey image of the table with the
//! objects' top faces on it, and the defects a real camera has — uneven lighting, slight blur,
//! sensor noise — reproducibly from a seed. What the paper's robot segmented (Sect. IV).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use taskspace_domain::{Frame, Pose, Shape, Table};

use crate::noise::standard_normal;

/// Grey of a movable object's top face under even light when its scene gives none.
pub const DEFAULT_BRIGHTNESS: f64 = 200.0;
/// Grey of a fixed obstacle's top face under even light when its scene gives none.
pub const DEFAULT_OBSTACLE_BRIGHTNESS: f64 = 160.0;
/// Finest pixel the camera renders, meters.
pub const MIN_PIXEL_SIZE: f64 = 0.0005;
/// Coarsest pixel the camera renders, meters.
pub const MAX_PIXEL_SIZE: f64 = 0.02;
/// Most pixels in one frame (a 4000 × 4000 picture): the bridge's memory bound per call.
pub const MAX_PIXELS: u64 = 16_000_000;
/// Subsamples per side of a pixel that an edge crosses (anti-aliasing).
const SUBSAMPLES: usize = 4;

/// The light and sensor of the overhead camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lighting {
    /// Grey of the bare table under even light (0–255).
    pub table_brightness: f64,
    /// Uneven light: the largest relative change of brightness across the table (0: even,
    /// 0.3: about 30 % brighter on one side than the middle), a gradient along `direction`
    /// and a vignette.
    pub unevenness: f64,
    /// Direction the light's gradient rises toward, radians from the table's +x.
    pub direction: f64,
    /// Sensor noise: standard deviation of each pixel's grey level.
    pub noise: f64,
    /// Lens blur: standard deviation of a Gaussian, in pixels (0: sharp).
    pub blur: f64,
}

impl Default for Lighting {
    /// A real camera over a table: grey table, 25 % uneven light, noise of 3 grey levels, a
    /// blur of 0.7 px.
    fn default() -> Self {
        Self {
            table_brightness: 80.0,
            unevenness: 0.25,
            direction: 0.6,
            noise: 3.0,
            blur: 0.7,
        }
    }
}

impl Lighting {
    /// Checks every setting (fields named under `settings.camera`): greys within 0–255,
    /// unevenness within 0–0.9, noise within 0–100 grey levels, blur within 0–10 px, a
    /// finite direction.
    pub fn validate(&self) -> crate::Result<()> {
        for (name, v, hi) in [
            ("table_brightness", self.table_brightness, 255.0),
            ("unevenness", self.unevenness, 0.9),
            ("noise", self.noise, 100.0),
            ("blur", self.blur, 10.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(crate::PhysicsError::invalid(
                    format!("settings.camera.{name}"),
                    format!("must be within 0-{hi}, got {v}"),
                ));
            }
        }
        if !self.direction.is_finite() {
            return Err(crate::PhysicsError::invalid(
                "settings.camera.direction",
                format!("must be finite, got {}", self.direction),
            ));
        }
        Ok(())
    }

    /// The default camera under even light.
    pub fn even() -> Self {
        Self {
            unevenness: 0.0,
            ..Self::default()
        }
    }
}

/// One object as the camera paints it: its footprint at its true pose, and its top face's
/// grey under even light.
#[derive(Debug, Clone, Copy)]
pub struct Painted<'a> {
    /// Footprint in the object's frame.
    pub shape: &'a Shape,
    /// True pose.
    pub pose: Pose,
    /// Grey of the top face (0–255).
    pub brightness: f64,
}

/// The frame's size for a table and a pixel: `(width, height)`.
pub fn frame_size(table: &Table, pixel_size: f64) -> (u32, u32) {
    let w = ((table.x_max - table.x_min) / pixel_size).ceil().max(1.0);
    let h = ((table.y_max - table.y_min) / pixel_size).ceil().max(1.0);
    (w as u32, h as u32)
}

/// Renders the table and `objects` at `pixel_size` (m) under `lighting`; `seed` draws the
/// sensor noise. The caller keeps `pixel_size` within
/// [`MIN_PIXEL_SIZE`]–[`MAX_PIXEL_SIZE`] and the frame within [`MAX_PIXELS`].
pub fn render(
    table: &Table,
    objects: &[Painted<'_>],
    pixel_size: f64,
    lighting: &Lighting,
    seed: u64,
) -> Frame {
    let (width, height) = frame_size(table, pixel_size);
    let mut frame = Frame {
        width,
        height,
        pixel_size,
        origin: [table.x_min, table.y_max],
        pixels: Vec::new(),
    };
    let mut grey = vec![lighting.table_brightness; (width * height) as usize];
    for o in objects {
        paint(&frame, &mut grey, o);
    }
    light(&frame, &mut grey, table, lighting);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    blur(&mut grey, width as usize, height as usize, lighting.blur);
    frame.pixels = grey
        .iter()
        .map(|g| {
            (g + lighting.noise * standard_normal(&mut rng))
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    frame
}

/// The share of pixel `(col, row)` the footprint covers: 0 or 1 away from its outline,
/// subsampled on it.
fn coverage(frame: &Frame, o: &Painted<'_>, col: usize, row: usize) -> f64 {
    let (s, c) = o.pose.theta.sin_cos();
    let local = |p: [f64; 2]| {
        let d = [p[0] - o.pose.x, p[1] - o.pose.y];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    };
    let centre = frame.to_table(col as f64, row as f64);
    let d = o.shape.signed_distance(local(centre));
    if d.abs() > frame.pixel_size * std::f64::consts::FRAC_1_SQRT_2 {
        return if d < 0.0 { 1.0 } else { 0.0 };
    }
    let step = 1.0 / SUBSAMPLES as f64;
    let mut hits = 0;
    for i in 0..SUBSAMPLES {
        for j in 0..SUBSAMPLES {
            let p = frame.to_table(
                col as f64 - 0.5 + (i as f64 + 0.5) * step,
                row as f64 - 0.5 + (j as f64 + 0.5) * step,
            );
            if o.shape.signed_distance(local(p)) < 0.0 {
                hits += 1;
            }
        }
    }
    hits as f64 / (SUBSAMPLES * SUBSAMPLES) as f64
}

/// Paints one top face over the table's grey, blending the pixels its outline crosses.
fn paint(frame: &Frame, grey: &mut [f64], o: &Painted<'_>) {
    let aabb = o.shape.aabb(&o.pose);
    let lo = frame.to_pixel([aabb[0], aabb[3]]);
    let hi = frame.to_pixel([aabb[1], aabb[2]]);
    let clamp = |v: f64, n: u32| (v.max(0.0) as usize).min(n as usize - 1);
    let (c0, c1) = (
        clamp(lo[0].floor(), frame.width),
        clamp(hi[0].ceil(), frame.width),
    );
    let (r0, r1) = (
        clamp(lo[1].floor(), frame.height),
        clamp(hi[1].ceil(), frame.height),
    );
    if aabb[1] < frame.origin[0] || aabb[2] > frame.origin[1] {
        return;
    }
    for row in r0..=r1 {
        for col in c0..=c1 {
            let k = coverage(frame, o, col, row);
            if k > 0.0 {
                let g = &mut grey[row * frame.width as usize + col];
                *g = *g * (1.0 - k) + o.brightness * k;
            }
        }
    }
}

/// Multiplies the picture by a smooth light field: a gradient in a seeded direction and a
/// vignette, together changing the brightness by at most `unevenness` from the middle.
fn light(frame: &Frame, grey: &mut [f64], table: &Table, lighting: &Lighting) {
    let unevenness = lighting.unevenness;
    if unevenness <= 0.0 {
        return;
    }
    let dir = [lighting.direction.cos(), lighting.direction.sin()];
    let [cx, cy] = table.centre();
    let half = [
        (table.x_max - table.x_min) / 2.0,
        (table.y_max - table.y_min) / 2.0,
    ];
    for row in 0..frame.height as usize {
        for col in 0..frame.width as usize {
            let p = frame.to_table(col as f64, row as f64);
            let u = [(p[0] - cx) / half[0], (p[1] - cy) / half[1]];
            let gradient = (u[0] * dir[0] + u[1] * dir[1]) / std::f64::consts::SQRT_2;
            let vignette = (u[0] * u[0] + u[1] * u[1]) / 2.0;
            grey[row * frame.width as usize + col] *=
                1.0 + unevenness * (0.7 * gradient - 0.3 * vignette);
        }
    }
}

/// A separable Gaussian blur of standard deviation `sigma` pixels, edges clamped.
fn blur(grey: &mut [f64], width: usize, height: usize, sigma: f64) {
    if sigma <= 0.0 {
        return;
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let kernel: Vec<f64> = kernel.iter().map(|k| k / total).collect();
    let pass = |grey: &mut [f64], along_rows: bool| {
        let src = grey.to_vec();
        let (n, m) = if along_rows {
            (height, width)
        } else {
            (width, height)
        };
        for a in 0..n {
            for b in 0..m {
                let mut acc = 0.0;
                for (k, w) in kernel.iter().enumerate() {
                    let t = (b as isize + k as isize - radius).clamp(0, m as isize - 1) as usize;
                    acc += w * if along_rows {
                        src[a * width + t]
                    } else {
                        src[t * width + a]
                    };
                }
                let at = if along_rows {
                    a * width + b
                } else {
                    b * width + a
                };
                grey[at] = acc;
            }
        }
    };
    pass(grey, true);
    pass(grey, false);
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: Table = Table {
        x_min: 0.0,
        x_max: 1.2,
        y_min: 0.0,
        y_max: 0.8,
    };

    fn sharp() -> Lighting {
        Lighting {
            noise: 0.0,
            blur: 0.0,
            ..Lighting::even()
        }
    }

    #[test]
    fn a_disk_covers_its_area_and_sits_where_its_pose_says() {
        let disk = Shape::Disk { radius: 0.1 };
        let f = render(
            &TABLE,
            &[Painted {
                shape: &disk,
                pose: Pose::new(0.3, 0.5, 0.0),
                brightness: 200.0,
            }],
            0.002,
            &sharp(),
            1,
        );
        assert_eq!((f.width, f.height), (600, 400));
        let (mut area, mut mx, mut my) = (0.0, 0.0, 0.0);
        for row in 0..f.height {
            for col in 0..f.width {
                let k = (f.at(col, row) as f64 - 80.0) / 120.0;
                let p = f.to_table(col as f64, row as f64);
                area += k;
                mx += k * p[0];
                my += k * p[1];
            }
        }
        let area_m2 = area * 0.002 * 0.002;
        assert!(
            (area_m2 - std::f64::consts::PI * 0.01).abs() < 2e-4,
            "{area_m2}"
        );
        assert!((mx / area - 0.3).abs() < 1e-4 && (my / area - 0.5).abs() < 1e-4);
        // The top of the picture is the far edge: the disk (y = 0.5) is in the upper half.
        assert!(f.at(150, 150) > 190 && f.at(150, 300) < 90);
    }

    #[test]
    fn a_box_turns_with_its_heading() {
        let b = Shape::Box {
            length: 0.4,
            width: 0.1,
        };
        let at = |theta: f64, p: [f64; 2]| {
            let f = render(
                &TABLE,
                &[Painted {
                    shape: &b,
                    pose: Pose::new(0.6, 0.4, theta),
                    brightness: 200.0,
                }],
                0.002,
                &sharp(),
                1,
            );
            let [c, r] = f.to_pixel(p);
            f.at(c.round() as u32, r.round() as u32)
        };
        // 15 cm out along x: inside when the box lies along x, outside when it is turned.
        assert!(at(0.0, [0.75, 0.4]) > 190);
        assert!(at(std::f64::consts::FRAC_PI_2, [0.75, 0.4]) < 90);
        assert!(at(std::f64::consts::FRAC_PI_2, [0.6, 0.55]) > 190);
    }

    #[test]
    fn light_noise_and_blur_are_seeded_and_bounded() {
        let disk = Shape::Disk { radius: 0.05 };
        let objects = [Painted {
            shape: &disk,
            pose: Pose::new(0.6, 0.4, 0.0),
            brightness: 200.0,
        }];
        let l = Lighting::default();
        let a = render(&TABLE, &objects, 0.004, &l, 7);
        assert_eq!(a, render(&TABLE, &objects, 0.004, &l, 7));
        assert_ne!(a.pixels, render(&TABLE, &objects, 0.004, &l, 8).pixels);
        // The bare table stays within the light's unevenness (and a few sigmas of noise).
        let corners = [
            (0, 0),
            (a.width - 1, 0),
            (0, a.height - 1),
            (a.width - 1, a.height - 1),
        ];
        for (c, r) in corners {
            let g = a.at(c, r) as f64;
            assert!((g - 80.0).abs() <= 80.0 * 0.25 + 12.0, "{g}");
        }
        let lit: Vec<f64> = corners.iter().map(|&(c, r)| a.at(c, r) as f64).collect();
        let spread = lit.iter().cloned().fold(f64::MIN, f64::max)
            - lit.iter().cloned().fold(f64::MAX, f64::min);
        assert!(
            spread > 8.0,
            "uneven light shows across the table: {spread}"
        );
    }

    #[test]
    fn polygons_are_painted_by_their_outline() {
        let l = Shape::Polygon {
            points: vec![
                [0.0, 0.0],
                [0.2, 0.0],
                [0.2, 0.05],
                [0.05, 0.05],
                [0.05, 0.2],
                [0.0, 0.2],
            ],
        };
        let f = render(
            &TABLE,
            &[Painted {
                shape: &l,
                pose: Pose::new(0.5, 0.3, 0.0),
                brightness: 200.0,
            }],
            0.002,
            &sharp(),
            1,
        );
        let grey = |p: [f64; 2]| {
            let [c, r] = f.to_pixel(p);
            f.at(c.round() as u32, r.round() as u32)
        };
        assert!(grey([0.52, 0.45]) > 190, "the L's upright arm");
        assert!(grey([0.6, 0.45]) < 90, "the L's notch");
    }
}
