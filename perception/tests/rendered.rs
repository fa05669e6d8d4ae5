//! Perception against the sim camera's pictures: known scenes rendered with uneven light,
//! noise and blur, read back, and the poses compared with the truth.

use std::f64::consts::PI;
use taskspace_domain::{Pose, Shape, Table, wrap_angle};
use taskspace_perception::{Known, Perception, Seen, perceive};
use taskspace_physics::render::{Lighting, Painted, render};

const TABLE: Table = Table {
    x_min: 0.0,
    x_max: 1.2,
    y_min: 0.0,
    y_max: 0.8,
};
const PIXEL: f64 = 0.002;

/// One object of a test scene: what the scene knows, where it truly is, how bright it is.
struct Truth {
    known: Known,
    pose: Pose,
    brightness: f64,
}

fn object(id: &str, class: &str, shape: Shape, pose: Pose, prior: Pose) -> Truth {
    Truth {
        known: Known {
            id: id.into(),
            class: class.into(),
            shape,
            prior,
            movable: true,
        },
        pose,
        brightness: 200.0,
    }
}

fn plate() -> Shape {
    Shape::Disk { radius: 0.11 }
}

fn platter() -> Shape {
    Shape::Box {
        length: 0.4,
        width: 0.26,
    }
}

fn look(scene: &[Truth], lighting: &Lighting, seed: u64) -> Perception {
    let painted: Vec<Painted<'_>> = scene
        .iter()
        .map(|t| Painted {
            shape: &t.known.shape,
            pose: t.pose,
            brightness: t.brightness,
        })
        .collect();
    let frame = render(&TABLE, &painted, PIXEL, lighting, seed);
    let known: Vec<Known> = scene.iter().map(|t| t.known.clone()).collect();
    perceive(&frame, &known).expect("a rendered frame reads")
}

/// The position error (m) and, for a box, the heading error (rad, modulo the box's symmetry
/// a full turn) of each object, or a panic naming the object not seen.
fn errors(scene: &[Truth], p: &Perception) -> Vec<(f64, Option<f64>)> {
    scene
        .iter()
        .zip(&p.objects)
        .map(|(t, o)| {
            let Seen::At(got) = o.seen else {
                panic!("{} not seen: {:?}", t.known.id, o.seen);
            };
            let position = got.distance(&t.pose);
            let heading = matches!(t.known.shape, Shape::Box { .. })
                .then(|| wrap_angle(got.theta - t.pose.theta).abs());
            (position, heading)
        })
        .collect()
}

/// A tset3-like scene: two plates and a platter, moved a little from their priors.
fn tset3(shift: f64, turn: f64) -> Vec<Truth> {
    let moved = |p: Pose| Pose::new(p.x + shift, p.y - shift / 2.0, p.theta + turn);
    let (a, b, c) = (
        Pose::new(0.28, 0.56, 0.0),
        Pose::new(0.9, 0.22, 0.0),
        Pose::new(0.68, 0.5, 0.45),
    );
    vec![
        object("plate-1", "plate", plate(), moved(a), a),
        object("plate-2", "plate", plate(), moved(b), b),
        object("platter", "platter", platter(), moved(c), c),
    ]
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn a_tset3_scene_reads_to_a_millimetre_and_a_degree() {
    let (mut positions, mut headings) = (Vec::new(), Vec::new());
    for (seed, (shift, turn)) in [(0.0, 0.0), (0.02, 0.1), (-0.03, -0.3), (0.01, 1.0)]
        .into_iter()
        .enumerate()
    {
        let scene = tset3(shift, turn);
        let p = look(&scene, &Lighting::default(), seed as u64);
        for (t, o) in scene.iter().zip(&p.objects) {
            let b = &p.blobs[o.blob.expect("seen in a blob")];
            assert_eq!(b.class.as_deref(), Some(t.known.class.as_str()));
            assert!(!b.ambiguous);
        }
        for (position, heading) in errors(&scene, &p) {
            assert!(position < 0.002, "position error {position} m");
            positions.push(position);
            if let Some(h) = heading {
                assert!(h < 1f64.to_radians(), "heading error {}°", h.to_degrees());
                headings.push(h);
            }
        }
    }
    println!(
        "position error median {:.2} mm, p90 {:.2} mm; box heading error median {:.3}°, p90 {:.3}°",
        quantile(positions.clone(), 0.5) * 1e3,
        quantile(positions, 0.9) * 1e3,
        quantile(headings.clone(), 0.5).to_degrees(),
        quantile(headings, 0.9).to_degrees(),
    );
}

#[test]
fn a_low_contrast_object_under_uneven_light_is_found() {
    let mut scene = tset3(0.0, 0.0);
    scene[1].brightness = 105.0;
    let lighting = Lighting {
        unevenness: 0.3,
        ..Lighting::default()
    };
    let p = look(&scene, &lighting, 11);
    for (position, heading) in errors(&scene, &p) {
        assert!(position < 0.003, "position error {position} m");
        if let Some(h) = heading {
            assert!(h < 1f64.to_radians());
        }
    }
    assert_eq!(p.blobs.len(), 3, "no noise blobs: {:?}", p.blobs);
}

#[test]
fn a_platter_turned_by_175_degrees_reads_on_its_priors_side() {
    let prior = Pose::new(0.6, 0.4, 0.2);
    let truth = Pose::new(0.6, 0.4, 0.2 + 175f64.to_radians());
    let scene = [object("platter", "platter", platter(), truth, prior)];
    let p = look(&scene, &Lighting::default(), 3);
    let Seen::At(got) = p.objects[0].seen else {
        panic!("not seen");
    };
    // The box looks the same turned by half a turn: it reads −5° from the prior, not +175°.
    assert!(
        (got.theta - (0.2 - 5f64.to_radians())).abs() < 1f64.to_radians(),
        "{}",
        got.theta
    );
}

#[test]
fn two_plates_that_each_moved_3_cm_keep_their_ids() {
    let (a, b) = (Pose::new(0.4, 0.4, 0.0), Pose::new(0.7, 0.4, 0.0));
    // Each moved 3 cm towards the other's side of the table and a little up or down.
    let scene = [
        object("left", "plate", plate(), Pose::new(0.43, 0.42, 0.0), a),
        object("right", "plate", plate(), Pose::new(0.73, 0.38, 0.0), b),
    ];
    let p = look(&scene, &Lighting::default(), 5);
    for (position, _) in errors(&scene, &p) {
        assert!(position < 0.002, "{position}");
    }
}

#[test]
fn an_object_off_the_picture_is_missing() {
    let mut scene = tset3(0.0, 0.0);
    scene[1].pose = Pose::new(5.0, 5.0, 0.0);
    let p = look(&scene, &Lighting::default(), 2);
    assert_eq!(p.objects[1].seen, Seen::Missing);
    assert!(matches!(p.objects[0].seen, Seen::At(_)));
    assert!(matches!(p.objects[2].seen, Seen::At(_)));
}

#[test]
fn touching_plates_split_right_or_are_ambiguous() {
    // Two plates pushed into contact, each 2 cm from where it was last seen.
    let (a, b) = (Pose::new(0.45, 0.4, 0.0), Pose::new(0.69, 0.41, 0.0));
    let scene = [
        object("left", "plate", plate(), Pose::new(0.47, 0.4, 0.0), a),
        object("right", "plate", plate(), Pose::new(0.69, 0.4, 0.0), b),
    ];
    let p = look(&scene, &Lighting::default(), 9);
    let j = p.objects[0].blob.expect("in a blob");
    assert_eq!(p.objects[1].blob, Some(j), "one merged blob");
    assert_eq!(p.blobs[j].class, None);
    match (p.objects[0].seen, p.objects[1].seen) {
        (Seen::At(_), Seen::At(_)) => {
            for (position, _) in errors(&scene, &p) {
                assert!(position < 0.003, "split off by {position} m");
            }
        }
        (Seen::Ambiguous, Seen::Ambiguous) => assert!(p.blobs[j].ambiguous),
        other => panic!("a merged blob gave {other:?}"),
    }
    println!(
        "touching plates: {:?}",
        (p.objects[0].seen, p.objects[1].seen)
    );
}

#[test]
fn a_plate_touching_the_platter_is_split_right_or_ambiguous() {
    let platter_at = Pose::new(0.6, 0.4, 0.0);
    let plate_at = Pose::new(0.6 + 0.2 + 0.11, 0.45, 0.0);
    let scene = [
        object(
            "plate",
            "plate",
            plate(),
            plate_at,
            Pose::new(0.93, 0.46, 0.0),
        ),
        object(
            "platter",
            "platter",
            platter(),
            platter_at,
            Pose::new(0.59, 0.4, 0.05),
        ),
    ];
    let p = look(&scene, &Lighting::default(), 4);
    match (p.objects[0].seen, p.objects[1].seen) {
        (Seen::At(_), Seen::At(_)) => {
            for (position, heading) in errors(&scene, &p) {
                assert!(position < 0.003, "split off by {position} m");
                assert!(heading.is_none_or(|h| h < 2f64.to_radians()));
            }
        }
        (Seen::Ambiguous, Seen::Ambiguous) => {}
        other => panic!("a merged blob gave {other:?}"),
    }
    println!(
        "plate on platter: {:?}",
        (p.objects[0].seen, p.objects[1].seen)
    );
}

#[test]
fn a_merged_blob_of_unknown_makeup_is_ambiguous_not_a_pose() {
    // The scene thinks two plates are here, but a platter lies across them: the blob fits no
    // class and no split with the plates' footprints verifies.
    let scene = [
        object(
            "left",
            "plate",
            plate(),
            Pose::new(0.45, 0.4, 0.0),
            Pose::new(0.45, 0.4, 0.0),
        ),
        object(
            "right",
            "plate",
            plate(),
            Pose::new(0.67, 0.4, 0.0),
            Pose::new(0.67, 0.4, 0.0),
        ),
    ];
    let bar = Shape::Box {
        length: 0.5,
        width: 0.06,
    };
    let mut painted: Vec<Painted<'_>> = scene
        .iter()
        .map(|t| Painted {
            shape: &t.known.shape,
            pose: t.pose,
            brightness: 200.0,
        })
        .collect();
    painted.push(Painted {
        shape: &bar,
        pose: Pose::new(0.56, 0.4, PI / 2.0),
        brightness: 200.0,
    });
    let frame = render(&TABLE, &painted, PIXEL, &Lighting::default(), 6);
    let known: Vec<Known> = scene.iter().map(|t| t.known.clone()).collect();
    let p = perceive(&frame, &known).unwrap();
    assert_eq!(p.objects[0].seen, Seen::Ambiguous);
    assert_eq!(p.objects[1].seen, Seen::Ambiguous);
    let j = p.objects[0].blob.unwrap();
    assert!(p.blobs[j].ambiguous && p.blobs[j].members.len() == 2);
}

#[test]
fn a_square_tile_an_ell_a_dark_tray_and_a_fixed_obstacle_read_right() {
    let tile = Shape::Box {
        length: 0.2,
        width: 0.19,
    };
    let ell = Shape::Polygon {
        points: vec![
            [0.0, 0.0],
            [0.2, 0.0],
            [0.2, 0.05],
            [0.05, 0.05],
            [0.05, 0.2],
            [0.0, 0.2],
        ],
    };
    let tray = Shape::Box {
        length: 0.3,
        width: 0.12,
    };
    let post = Shape::Disk { radius: 0.04 };
    let (t, e, d, p) = (
        Pose::new(0.25, 0.6, 0.35),
        Pose::new(0.55, 0.2, 2.2),
        Pose::new(0.85, 0.55, -0.6),
        Pose::new(1.05, 0.15, 0.0),
    );
    let nudge = |p: Pose, dtheta: f64| Pose::new(p.x - 0.015, p.y + 0.01, p.theta + dtheta);
    let mut scene = vec![
        object("tile", "tile", tile, t, nudge(t, 0.5)),
        object("ell", "ell", ell, e, nudge(e, -0.3)),
        object("tray", "tray", tray, d, nudge(d, 0.2)),
        object("post", "post", post, p, p),
    ];
    scene[0].brightness = 105.0;
    scene[2].brightness = 30.0;
    scene[3].known.movable = false;
    scene[3].brightness = 160.0;
    let p = look(&scene, &Lighting::default(), 21);
    for (t, o) in scene.iter().zip(&p.objects) {
        let b = &p.blobs[o.blob.expect("seen in a blob")];
        assert_eq!(b.class.as_deref(), Some(t.known.class.as_str()));
    }
    for (i, o) in p.objects.iter().enumerate() {
        let Seen::At(got) = o.seen else {
            panic!("{} not seen", o.id);
        };
        let truth = scene[i].pose;
        assert!(got.distance(&truth) < 0.002, "{}: {got:?}", o.id);
        if i < 3 {
            // The tile's quarter turn and the boxes' half turn are read by continuity.
            let err = wrap_angle(got.theta - truth.theta).abs();
            assert!(
                err < 1f64.to_radians(),
                "{}: heading off by {}°",
                o.id,
                err.to_degrees()
            );
        }
    }
}

#[test]
fn an_object_hanging_over_the_edge_is_not_given_a_cut_pose() {
    // The platter's centre is 5 cm inside the picture's right edge: most of it is outside.
    let truth = Pose::new(1.15, 0.4, 0.0);
    let scene = [object(
        "platter",
        "platter",
        platter(),
        truth,
        Pose::new(1.1, 0.4, 0.0),
    )];
    let p = look(&scene, &Lighting::default(), 8);
    match p.objects[0].seen {
        Seen::Ambiguous => {
            let b = &p.blobs[p.objects[0].blob.unwrap()];
            assert!(b.clipped && b.ambiguous && b.class.is_none());
        }
        Seen::At(got) => assert!(got.distance(&truth) < 0.003, "a cut pose {got:?}"),
        Seen::Missing => panic!("the platter is in the picture"),
    }
}
