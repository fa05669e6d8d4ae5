//! The overhead camera's reading, as the paper's robot did it (Scholz & Stilman 2010, Sect. IV):
//! "The robot identified objects in its workspace using a simple threshold-based segmentation
//! scheme with an overhead camera. Objects were extracted by finding closed contours in a mask
//! image. Each object was represented by a bounding box aligned with its long axis and then
//! classified based on the size and aspect ratio of the bounding box. The position and
//! orientation parameters were taken as the centroid and the angle of the box from horizontal."
//!
//! [`perceive`] does that to one [`Frame`], in this order: the uneven light is divided out and
//! one global threshold (Otsu's) splits objects from the table; the mask's closed contours
//! become [`Blob`]s with their long-axis boxes; each box is classified against the scene's
//! classes; each known object is matched to a blob of its class nearest its last-seen pose;
//! blobs that fit no class but the sum of several (touching objects) are split by fitting the
//! members' footprints, or reported [`Seen::Ambiguous`] — never as a silent wrong pose; and each
//! matched object's pose is read off its box, the heading's half-turn (a square's quarter-turn)
//! resolved by continuity with the last-seen heading. A blob cut by the picture's edge has a
//! box and centroid of its visible part only: its object's footprint is fitted to what is seen
//! instead, and the object is ambiguous when too little is seen to pin it.
//!
//! Pure: no async runtime, no RPC.

mod blobs;
mod classify;
pub mod error;
mod flatten;
mod footprint;
pub mod frame_check;
mod heading;
mod identity;
mod long_axis;
mod merged;
mod split;
mod threshold;

pub use error::PerceptionError;

use classify::{Class, classify};
use footprint::{Footprint, footprint};
use long_axis::AxisBox;
use taskspace_domain::{Frame, Pose, Shape};

/// Regions smaller than this share of the smallest known object's area are noise specks.
const SPECK: f64 = 0.2;
/// Holes in a region smaller than this share of the smallest object's area are noise.
const HOLE: f64 = 0.5;
/// The smallest object's area (m²) assumed when the scene knows of none.
const NO_OBJECT_AREA: f64 = 0.0025;

/// What the scene says of one object: who it is, its class and footprint, and where it was
/// last seen (the prior for identity and heading continuity).
#[derive(Debug, Clone, PartialEq)]
pub struct Known {
    /// The object's id.
    pub id: String,
    /// Its class: objects of one class share a footprint, and the camera tells classes apart
    /// "based on the size and aspect ratio of the bounding box".
    pub class: String,
    /// Its footprint in its own frame.
    pub shape: Shape,
    /// Where it was last seen: the pose it is matched against and whose heading resolves the
    /// box's half-turn.
    pub prior: Pose,
    /// False for a fixed obstacle, which is not expected to move between frames.
    pub movable: bool,
}

/// One closed contour of the mask and its long-axis box, in table coordinates: "a bounding box
/// aligned with its long axis".
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// The region's centroid (m): "the position ... taken as the centroid".
    pub centre: [f64; 2],
    /// The long axis' angle from horizontal (+x), in [0, π): "the angle of the box from
    /// horizontal".
    pub axis: f64,
    /// The box's extent along the axis (m).
    pub length: f64,
    /// The box's extent across the axis (m).
    pub width: f64,
    /// The region's area (m²).
    pub area: f64,
    /// The box's corners in the table frame, counter-clockwise, for drawing.
    pub corners: [[f64; 2]; 4],
    /// The class the box was classified as; none when it fits no class (e.g. merged objects).
    pub class: Option<String>,
    /// The ids of the objects this blob was assigned to: one for a classified blob, several for
    /// touching objects.
    pub members: Vec<String>,
    /// True when the blob holds several objects (or part of one) whose poses could not be read
    /// with certainty.
    pub ambiguous: bool,
    /// True when the region reaches the picture's edge, so part of it may lie outside.
    pub clipped: bool,
}

/// What the camera says of one known object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seen {
    /// Seen at this pose. A disk has no heading: its pose carries the prior's heading. A box's
    /// heading is the turn of its long axis nearest the prior's (not wrapped).
    At(Pose),
    /// In a blob of merged objects that could not be split with certainty (or cut by the
    /// picture's edge): somewhere in it, pose unknown.
    Ambiguous,
    /// Not in the picture (e.g. fell off the table), or nowhere it could have moved to.
    Missing,
}

/// The camera's reading of one known object.
#[derive(Debug, Clone, PartialEq)]
pub struct Percept {
    /// The object's id.
    pub id: String,
    /// Where it was seen.
    pub seen: Seen,
    /// The index in [`Perception::blobs`] of the blob it was found in.
    pub blob: Option<usize>,
}

/// One frame's reading: the threshold chosen, the blobs found and each known object's fate.
#[derive(Debug, Clone, PartialEq)]
pub struct Perception {
    /// The global threshold: the least deviation from the table's grey, in grey levels of the
    /// table under the light's mean once the uneven light is divided out, that counts as an
    /// object.
    pub threshold: f64,
    /// The mask's closed contours (noise specks dropped), largest first.
    pub blobs: Vec<Blob>,
    /// One per known object, in the order given.
    pub objects: Vec<Percept>,
}

/// How far objects may have moved since their last-seen poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The farthest (m) a movable object is matched from its last-seen pose.
    pub max_move: f64,
    /// The farthest (m) a fixed obstacle is matched from its last-seen pose.
    pub max_move_fixed: f64,
    /// The farthest (m) beyond a merged blob's box an object's last-seen footprint may lie for
    /// it to be a candidate member of the blob.
    pub merge_reach: f64,
}

impl Default for Options {
    /// Half a meter for movable objects (many pushes between frames), 5 cm for fixed obstacles,
    /// 15 cm around a merged blob.
    fn default() -> Self {
        Self {
            max_move: 0.5,
            max_move_fixed: 0.05,
            merge_reach: 0.15,
        }
    }
}

/// Reads one frame against the scene's known objects with the default [`Options`].
pub fn perceive(frame: &Frame, known: &[Known]) -> Result<Perception, PerceptionError> {
    perceive_with(frame, known, &Options::default())
}

/// Reads one frame against the scene's known objects: segments it, boxes and classifies each
/// closed contour, keeps each object's identity from its last-seen pose, and splits or flags
/// merged blobs. Errors only for a frame or a known object that cannot be read.
pub fn perceive_with(
    frame: &Frame,
    known: &[Known],
    options: &Options,
) -> Result<Perception, PerceptionError> {
    frame_check::check_frame(frame)?;
    let looks = looks_of(known)?;
    let classes = classes_of(known, &looks);
    let pixel_area = frame.pixel_size * frame.pixel_size;
    // The smallest object's area in pixels: the scale of noise specks and of holes.
    let smallest = looks
        .iter()
        .map(|l| l.area)
        .reduce(f64::min)
        .unwrap_or(NO_OBJECT_AREA)
        / pixel_area;

    let flat = flatten::flatten(frame);
    let seg = threshold::segment(&flat, frame.width, frame.height, smallest);
    let regions = blobs::regions(&seg.mask, SPECK * smallest, HOLE * smallest);
    let boxes: Vec<AxisBox> = regions
        .iter()
        .map(|r| long_axis::axis_box(frame, r))
        .collect();
    let class_of: Vec<Option<usize>> = boxes
        .iter()
        .map(|b| classify(b, &classes, frame.pixel_size))
        .collect();

    let mut reading = Reading::new(known, &boxes, &regions, &class_of, &classes);
    reading.match_classified(frame, &looks, options);
    merged::resolve(&mut reading, frame, &looks, options);
    Ok(reading.finish(seg.threshold))
}

/// Each known object's look, or the first one that cannot be seen.
fn looks_of(known: &[Known]) -> Result<Vec<Footprint>, PerceptionError> {
    known
        .iter()
        .map(|k| {
            if !k.prior.is_finite() {
                return Err(PerceptionError::Known {
                    id: k.id.clone(),
                    why: "its last-seen pose is not finite",
                });
            }
            footprint(&k.shape).map_err(|why| PerceptionError::Known {
                id: k.id.clone(),
                why,
            })
        })
        .collect()
}

/// The scene's classes: one per class name and footprint.
fn classes_of(known: &[Known], looks: &[Footprint]) -> Vec<Class> {
    let mut classes: Vec<Class> = Vec::new();
    for (k, look) in known.iter().zip(looks) {
        if !classes.iter().any(|c| c.name == k.class && c.look == *look) {
            classes.push(Class {
                name: k.class.clone(),
                look: look.clone(),
            });
        }
    }
    classes
}

/// A frame's reading while it is being made: the blobs and what is known of each object so far.
pub(crate) struct Reading<'a> {
    /// The scene's objects.
    pub known: &'a [Known],
    /// The blobs' long-axis boxes.
    pub boxes: &'a [AxisBox],
    /// The mask's regions (the blobs' pixels).
    pub regions: &'a [blobs::Region],
    /// The blobs as reported.
    pub blobs: Vec<Blob>,
    /// Each object's reading so far.
    pub objects: Vec<Percept>,
}

impl<'a> Reading<'a> {
    /// Every blob boxed and classified, every object not yet seen.
    fn new(
        known: &'a [Known],
        boxes: &'a [AxisBox],
        regions: &'a [blobs::Region],
        class_of: &[Option<usize>],
        classes: &[Class],
    ) -> Self {
        let blobs = boxes
            .iter()
            .zip(regions)
            .zip(class_of)
            .map(|((b, r), c)| Blob {
                centre: b.centroid,
                axis: b.axis,
                length: b.length,
                width: b.width,
                area: b.area,
                corners: b.corners,
                class: c.map(|c| classes[c].name.clone()),
                members: Vec::new(),
                ambiguous: false,
                clipped: r.touches_border,
            })
            .collect();
        let objects = known
            .iter()
            .map(|k| Percept {
                id: k.id.clone(),
                seen: Seen::Missing,
                blob: None,
            })
            .collect();
        Self {
            known,
            boxes,
            regions,
            blobs,
            objects,
        }
    }

    /// Identity: each object matched to a classified blob of its class, least total distance
    /// from the last-seen poses, within how far it can have moved; its pose read off the box,
    /// or, when the blob reaches the picture's edge (the part beyond is missing from the box),
    /// from its footprint fitted to what is seen, ambiguous when that fit is not verified.
    fn match_classified(&mut self, frame: &Frame, looks: &[Footprint], options: &Options) {
        let cost: Vec<Vec<Option<f64>>> = self
            .known
            .iter()
            .map(|k| {
                let reach = if k.movable {
                    options.max_move
                } else {
                    options.max_move_fixed
                };
                self.blobs
                    .iter()
                    .map(|b| {
                        let d = (b.centre[0] - k.prior.x).hypot(b.centre[1] - k.prior.y);
                        (b.class.as_deref() == Some(k.class.as_str()) && d <= reach).then_some(d)
                    })
                    .collect()
            })
            .collect();
        let matched = identity::assign(&cost, self.blobs.len());
        for (i, m) in matched.into_iter().enumerate() {
            let Some(j) = m else { continue };
            if self.blobs[j].clipped {
                // Cut by the picture's edge: the box and its centroid are of the part inside,
                // so the footprint is fitted to what is seen, or the object is ambiguous.
                let member = split::Member {
                    shape: &self.known[i].shape,
                    look: &looks[i],
                    prior: self.known[i].prior,
                };
                let seen = match split::fit(frame, &self.regions[j], &[member]) {
                    Some(poses) => Seen::At(poses[0]),
                    None => Seen::Ambiguous,
                };
                self.see(i, j, seen);
                continue;
            }
            let b = &self.boxes[j];
            let pose = heading::pose_from(b.centroid, b.axis, &looks[i], &self.known[i].prior);
            self.see(i, j, Seen::At(pose));
        }
    }

    /// Records object `i` as seen in blob `j`.
    pub(crate) fn see(&mut self, i: usize, j: usize, seen: Seen) {
        self.objects[i].seen = seen;
        self.objects[i].blob = Some(j);
        self.blobs[j].members.push(self.known[i].id.clone());
        if seen == Seen::Ambiguous {
            self.blobs[j].ambiguous = true;
        }
    }

    /// The finished reading.
    fn finish(self, threshold: f64) -> Perception {
        Perception {
            threshold,
            blobs: self.blobs,
            objects: self.objects,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(prior: Pose) -> Known {
        Known {
            id: "plate".into(),
            class: "plate".into(),
            shape: Shape::Disk { radius: 0.05 },
            prior,
            movable: true,
        }
    }

    fn frame(width: u32, height: u32, pixels: Vec<u8>) -> Frame {
        Frame {
            width,
            height,
            pixel_size: 0.002,
            origin: [0.0, f64::from(height) * 0.002],
            pixels,
        }
    }

    #[test]
    fn bad_frames_and_bad_objects_are_errors() {
        let known = [plate(Pose::new(0.1, 0.1, 0.0))];
        assert!(matches!(
            perceive(&frame(10, 10, vec![80; 99]), &known),
            Err(PerceptionError::PixelCount { .. })
        ));
        assert!(matches!(
            perceive(&frame(0, 10, vec![]), &known),
            Err(PerceptionError::Empty { .. })
        ));
        let f = Frame {
            pixel_size: f64::NAN,
            ..frame(10, 10, vec![80; 100])
        };
        assert!(matches!(
            perceive(&f, &known),
            Err(PerceptionError::PixelSize(_))
        ));
        let lost = [plate(Pose::new(f64::NAN, 0.1, 0.0))];
        let good = frame(10, 10, vec![80; 100]);
        assert!(matches!(
            perceive(&good, &lost),
            Err(PerceptionError::Known { .. })
        ));
        let flat = Known {
            shape: Shape::Box {
                length: 0.1,
                width: -0.1,
            },
            ..plate(Pose::default())
        };
        assert!(matches!(
            perceive(&good, &[flat]),
            Err(PerceptionError::Known { .. })
        ));
    }

    #[test]
    fn odd_pictures_never_panic() {
        let known = [plate(Pose::new(0.05, 0.05, 0.0))];
        let mut state = 1u32;
        let mut noise = |n: usize| -> Vec<u8> {
            (0..n)
                .map(|_| {
                    state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (state >> 24) as u8
                })
                .collect()
        };
        let pictures = [
            frame(1, 1, vec![200]),
            frame(1, 40, vec![80; 40]),
            frame(3, 3, vec![255; 9]),
            frame(50, 50, vec![0; 2500]),
            frame(120, 80, noise(120 * 80)),
            frame(
                64,
                64,
                (0..4096)
                    .map(|i| if (i / 64 + i % 64) % 2 == 0 { 255 } else { 0 })
                    .collect(),
            ),
        ];
        for f in &pictures {
            for known in [&known[..], &[]] {
                let p = perceive(f, known).expect("a well-formed frame reads");
                assert_eq!(p.objects.len(), known.len());
                assert!(p.threshold.is_finite());
            }
        }
    }

    /// 100 × 100 pixels of 2 mm, a grey-200 disk of 5 cm radius centred at (0.1, 0.1) on a
    /// grey-80 table.
    fn disk_frame() -> Frame {
        let mut pixels = vec![80u8; 100 * 100];
        let f = frame(100, 100, vec![]);
        for row in 0..100 {
            for col in 0..100 {
                let p = f.to_table(f64::from(col), f64::from(row));
                if (p[0] - 0.1).hypot(p[1] - 0.1) < 0.05 {
                    pixels[(row * 100 + col) as usize] = 200;
                }
            }
        }
        frame(100, 100, pixels)
    }

    #[test]
    fn a_bright_disk_on_a_grey_table_is_seen_with_its_prior_heading() {
        let f = disk_frame();
        let p = perceive(&f, &[plate(Pose::new(0.11, 0.09, 2.5))]).unwrap();
        assert_eq!(p.blobs.len(), 1);
        assert_eq!(p.blobs[0].class.as_deref(), Some("plate"));
        assert_eq!(p.blobs[0].members, vec!["plate".to_string()]);
        assert!(p.threshold > 0.0 && p.threshold < 120.0);
        let Seen::At(pose) = p.objects[0].seen else {
            panic!("{:?}", p.objects[0].seen);
        };
        assert!(
            pose.distance(&Pose::new(0.1, 0.1, 0.0)) < 0.0005,
            "{pose:?}"
        );
        assert_eq!(
            pose.theta, 2.5,
            "a disk has no heading: the prior's is kept"
        );
    }

    /// A 100 × 100 frame of 2 mm pixels with a bright plate of 5 cm radius at `centre`, cut
    /// by the picture's edge where it reaches past it.
    fn plate_frame(centre: [f64; 2]) -> Frame {
        let f = frame(100, 100, vec![]);
        let mut pixels = vec![80u8; 100 * 100];
        for row in 0..100 {
            for col in 0..100 {
                let p = f.to_table(f64::from(col), f64::from(row));
                if (p[0] - centre[0]).hypot(p[1] - centre[1]) < 0.05 {
                    pixels[(row * 100 + col) as usize] = 200;
                }
            }
        }
        frame(100, 100, pixels)
    }

    #[test]
    fn a_plate_cut_by_the_picture_s_edge_is_read_by_its_footprint_not_its_centroid() {
        // Cut by 1 cm (still classified a plate) and by 3 cm (too small for one).
        for y in [0.04, 0.02] {
            let f = plate_frame([0.1, y]);
            let p = perceive(&f, &[plate(Pose::new(0.104, y + 0.003, 0.0))]).unwrap();
            assert!(p.blobs[0].clipped);
            assert_eq!(p.blobs[0].class.as_deref(), Some("plate"), "cut at {y}");
            let Seen::At(pose) = p.objects[0].seen else {
                panic!("cut at {y}: {:?}", p.objects[0].seen);
            };
            assert!(
                pose.distance(&Pose::new(0.1, y, 0.0)) < 0.001,
                "cut at {y}: {pose:?}"
            );
        }
        // Mostly beyond the edge: too little is seen to pin it.
        let f = plate_frame([0.1, -0.015]);
        let p = perceive(&f, &[plate(Pose::new(0.1, -0.012, 0.0))]).unwrap();
        assert!(
            !matches!(p.objects[0].seen, Seen::At(_)),
            "{:?}",
            p.objects[0].seen
        );
    }

    #[test]
    fn an_object_of_another_class_never_takes_an_id() {
        // The only blob is a plate; the scene's one object is a box last seen there.
        let f = disk_frame();
        let tray = Known {
            id: "tray".into(),
            class: "tray".into(),
            shape: Shape::Box {
                length: 0.12,
                width: 0.04,
            },
            ..plate(Pose::new(0.1, 0.1, 0.0))
        };
        let p = perceive(&f, &[tray]).unwrap();
        assert!(
            !matches!(p.objects[0].seen, Seen::At(_)),
            "{:?}",
            p.objects[0].seen
        );
    }
}
