//! The kinds of layout with walls — thin fixed boxes — around one box: a slotted wall
//! between the box and its target (`slot`), a U whose mouth faces away from the target
//! (`trap`), and that U inside a second U whose mouth faces the target (`maze`). Each is built
//! with the target on the left, then mirrored left to right on a coin flip of the seed.

use super::place::{Rect, place};
use super::{Draft, Layout, START_GAP, Table, fixed, round_mm, term};
use crate::scenario::{ObjectSpec, Pose as FilePose};
use anyhow::bail;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI};
use taskspace_core::Pose;

/// Box classes a wall kind may hold: slim enough for its slot or U.
const SLIM_BOXES: [&str; 2] = ["eraser", "remote"];

/// How much wider than the box the slot is (m): drawn in this range.
pub(super) const SLOT_EXTRA: [f64; 2] = [0.025, 0.04];

/// A fixed wall covering the axis-aligned rectangle `r`, its length along its longer side.
fn wall(id: &str, r: Rect) -> ObjectSpec {
    let (dx, dy) = (r[1] - r[0], r[3] - r[2]);
    let centre = FilePose {
        x: 0.5 * (r[0] + r[1]),
        y: 0.5 * (r[2] + r[3]),
        theta: if dy > dx { FRAC_PI_2 } else { 0.0 },
    };
    fixed(id.to_string(), "wall", dx.max(dy), dx.min(dy), centre)
}

/// The one box of a wall kind (`--objects` must be 1 or absent, `--coverage` absent): its
/// class, length and width.
fn one_box(layout: &Layout, d: &mut Draft, choices: &mut ChaCha8Rng) -> anyhow::Result<(f64, f64)> {
    if layout.objects.is_some_and(|n| n != 1) || layout.coverage.is_some() {
        bail!(
            "--kind {} holds exactly one box: drop --objects and --coverage",
            layout.kind.name()
        );
    }
    let class = SLIM_BOXES[choices.random_range(0..SLIM_BOXES.len())];
    d.add(class, 1)?;
    match d.movable[0].shape {
        crate::scenario::Shape::Box { length, width } => Ok((length, width)),
        _ => bail!("{class} is not a box"),
    }
}

/// The objective of a wall kind: the box to `target` (weight 4) and squared (0.5).
fn to_target(d: &mut Draft, target: [f64; 2]) {
    let id = format!("id:{}", d.movable[0].id);
    d.objective = vec![
        term("distance", &[id.as_str()], 4.0, Some(target)),
        term("align", &[id.as_str()], 0.5, None),
    ];
}

/// Mirrors the draft's walls and target left to right (the box is placed afterwards).
fn mirror(d: &mut Draft) {
    let w = d.table.x_max;
    for o in &mut d.fixed {
        o.pose.x = round_mm(w - o.pose.x);
    }
    for t in &mut d.objective {
        if let Some(p) = &mut t.target {
            p.x = round_mm(w - p.x);
        }
    }
}

/// A rectangle mirrored left to right on a table `w` wide when `flip`.
fn mirrored(r: Rect, w: f64, flip: bool) -> Rect {
    if flip {
        [w - r[1], w - r[0], r[2], r[3]]
    } else {
        r
    }
}

/// `slot`: an eraser or a remote right of a wall across the whole table with one slot 2.5 to
/// 4 cm wider than the box; to be pushed to a point left of the wall and squared.
pub(super) fn slot(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let mut d = Draft::new();
    let (_, width) = one_box(layout, &mut d, choices)?;
    let (w, h) = (
        round_mm(choices.random_range(0.9..1.1)),
        round_mm(choices.random_range(0.6..0.7)),
    );
    d.table = Table {
        x_min: 0.0,
        x_max: w,
        y_min: 0.0,
        y_max: h,
    };
    let x = choices.random_range(0.4..0.5) * w;
    let t = choices.random_range(0.02..0.04);
    let gap = round_mm(width + choices.random_range(SLOT_EXTRA[0]..SLOT_EXTRA[1]));
    let y = round_mm(choices.random_range(0.3..0.7) * h);
    let (x0, x1) = (round_mm(x - 0.5 * t), round_mm(x + 0.5 * t));
    d.fixed = vec![
        wall("wall-low", [x0, x1, 0.0, y - 0.5 * gap]),
        wall("wall-high", [x0, x1, y + 0.5 * gap, h]),
    ];
    let target = [
        choices.random_range(0.1 * w..x0 - 0.15),
        choices.random_range(0.25..0.75) * h,
    ];
    to_target(&mut d, target);
    let flip = choices.random_bool(0.5);
    if flip {
        mirror(&mut d);
    }
    d.name = format!("gen-slot-{}", layout.seed);
    d.summary = format!(
        "Generated: one {} behind a wall with a {:.0} mm slot, to a point beyond the wall, squared.",
        d.movable[0].class,
        gap * 1000.0
    );
    let start = mirrored([x1 + 0.05, w - 0.05, 0.05, h - 0.05], w, flip);
    place(&mut d, START_GAP, poses, "try another --seed", |_, rng| {
        super::place::uniform_in(&start, rng)
    })?;
    Ok(d)
}

/// The sizes of a U: its inner depth (along x, mouth to back) and span (along y), and its
/// walls' thickness (m).
#[derive(Clone, Copy)]
struct U {
    depth: f64,
    span: f64,
    thickness: f64,
}

impl U {
    /// The three walls of the U whose inside is centred on `(cx, cy)` with its mouth toward
    /// +x (`mouth` 1) or −x (−1); the back wall covers the corners.
    fn walls(&self, prefix: &str, cx: f64, cy: f64, mouth: f64) -> Vec<ObjectSpec> {
        let (hd, hs, t) = (0.5 * self.depth, 0.5 * self.span, self.thickness);
        let back = cx - mouth * (hd + 0.5 * t);
        vec![
            wall(
                &format!("{prefix}-back"),
                [back - 0.5 * t, back + 0.5 * t, cy - hs - t, cy + hs + t],
            ),
            wall(
                &format!("{prefix}-low"),
                [cx - hd, cx + hd, cy - hs - t, cy - hs],
            ),
            wall(
                &format!("{prefix}-high"),
                [cx - hd, cx + hd, cy + hs, cy + hs + t],
            ),
        ]
    }
}

/// `trap` (`nested` false): an eraser or a remote inside a U of walls whose mouth faces away
/// from the target, to be pushed out and round to a point on the far side of the U's back and
/// squared. `maze` (`nested`): that U inside a second U whose mouth faces the target, with
/// corridors 22 to 26 cm wide between them.
pub(super) fn trap(
    layout: &Layout,
    nested: bool,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let mut d = Draft::new();
    let (length, width) = one_box(layout, &mut d, choices)?;
    let inner = U {
        depth: round_mm(length + choices.random_range(0.08..0.12)),
        span: round_mm(length + choices.random_range(0.04..0.08)),
        thickness: 0.02,
    };
    let corridor = choices.random_range(0.22..0.26);
    d.table = trap_table(nested, choices);
    let (w, h) = (d.table.x_max, d.table.y_max);
    let cx = round_mm(choices.random_range(0.55..0.62) * w);
    let cy = round_mm(choices.random_range(0.45..0.55) * h);
    d.fixed = inner.walls("u", cx, cy, 1.0);
    if nested {
        let t = inner.thickness;
        let outer = U {
            depth: round_mm(inner.depth + 2.0 * t + 2.0 * corridor),
            span: round_mm(inner.span + 2.0 * t + 2.0 * corridor),
            thickness: t,
        };
        // The outer back wall lies a corridor beyond the inner mouth.
        let ocx = round_mm(cx + 0.5 * inner.depth + corridor - 0.5 * outer.depth);
        d.fixed.extend(outer.walls("outer", ocx, cy, -1.0));
    }
    let target = [choices.random_range(0.08..0.15) * w, cy];
    to_target(&mut d, target);
    let flip = choices.random_bool(0.5);
    if flip {
        mirror(&mut d);
    }
    let kind = if nested { "maze" } else { "trap" };
    d.name = format!("gen-{kind}-{}", layout.seed);
    d.summary = trap_summary(&d.movable[0].class, nested);
    let (hd, hs) = (0.5 * inner.depth, 0.5 * inner.span);
    let inside = mirrored(
        [
            cx - hd + 0.5 * width,
            cx + hd - 0.5 * length,
            cy - hs + 0.5 * width,
            cy + hs - 0.5 * width,
        ],
        w,
        flip,
    );
    place(&mut d, START_GAP, poses, "try another --seed", |_, rng| {
        let x = rng.random_range(inside[0]..inside[1]);
        let y = rng.random_range(inside[2]..inside[3]);
        // Along the U mostly, either way round; now and then across it.
        let way = if rng.random_bool(0.5) { PI } else { 0.0 };
        let across = if rng.random_bool(0.2) { FRAC_PI_2 } else { 0.0 };
        Pose::new(x, y, way + across + rng.random_range(-0.3..0.3))
    })?;
    Ok(d)
}

/// The table of a trap: larger for a maze, whose outer U needs room round the inner one.
fn trap_table(nested: bool, choices: &mut ChaCha8Rng) -> Table {
    let (w, h) = if nested {
        (
            choices.random_range(1.3..1.5),
            choices.random_range(1.05..1.15),
        )
    } else {
        (
            choices.random_range(1.0..1.2),
            choices.random_range(0.7..0.8),
        )
    };
    Table {
        x_min: 0.0,
        x_max: round_mm(w),
        y_min: 0.0,
        y_max: round_mm(h),
    }
}

/// What a trap or maze layout is, in a sentence.
fn trap_summary(class: &str, nested: bool) -> String {
    let outer = if nested {
        " inside a second U facing the other way"
    } else {
        ""
    };
    format!(
        "Generated: one {class} inside a U of walls{outer} whose mouth faces away from the target, to be pushed out, round and squared."
    )
}
