//! The kinds of layout without walls: table settings (of any size, and small and tight),
//! clutter among fixed obstacles, dense boxes of one class, and a start clustered in one part
//! of the table.

use super::place::{Rect, place, uniform_in};
use super::{
    Draft, Layout, START_GAP, Table, fixed, footprint_area, round_mm, table_of_area, term,
};
use anyhow::bail;
use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use taskspace_core::Pose;

/// Box classes of the templates (clean, clean30), smallest first.
pub(super) const BOXES: [&str; 4] = ["eraser", "remote", "scale", "book"];

/// Least gap at the start for the dense kind (m): boxes on a grid at up to 45 % coverage.
const DENSE_GAP: f64 = 0.008;

/// The whole table as a [`Rect`].
pub(super) fn whole(t: &Table) -> Rect {
    [t.x_min, t.x_max, t.y_min, t.y_max]
}

/// A share to the percent.
fn percent(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// The layout's `--objects` and `--coverage`, each drawn from its range where not given (the
/// count first, so a seed draws the same layout whichever is given).
fn size_of(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    objects: std::ops::RangeInclusive<usize>,
    coverage: std::ops::Range<f64>,
) -> (usize, f64) {
    let objects = layout
        .objects
        .unwrap_or_else(|| choices.random_range(objects));
    let coverage = layout
        .coverage
        .unwrap_or_else(|| percent(choices.random_range(coverage)));
    (objects, coverage)
}

/// `setting`: tset6's plates and platters, 3 to 9 of them (or `--objects`) covering 20 to 40 %
/// (or `--coverage`) of a 3 : 2 table.
pub(super) fn setting(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let (objects, coverage) = size_of(layout, choices, 3..=9, 0.2..0.4);
    let mut d = table_setting(objects, coverage, poses)?;
    d.name = format!(
        "gen-{objects}-{:02}-{}",
        (coverage * 100.0).round(),
        layout.seed
    );
    Ok(d)
}

/// `small`: 3 or 4 plates and platters (or `--objects`) covering 34 to 42 % (or `--coverage`)
/// of a small table.
pub(super) fn small(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let (objects, coverage) = size_of(layout, choices, 3..=4, 0.34..0.42);
    let mut d = table_setting(objects, coverage, poses)?;
    d.name = format!("gen-small-{}", layout.seed);
    Ok(d)
}

/// Plates and platters, two plates to a platter, on a 3 : 2 table sized so that they cover
/// `coverage` of it, drawn uniformly; tset6's objective (plates spread, platters to the centre
/// and squared).
fn table_setting(objects: usize, coverage: f64, poses: &mut ChaCha8Rng) -> anyhow::Result<Draft> {
    if objects < 3 {
        bail!("--objects must be at least 3 (two plates and a platter), got {objects}");
    }
    if !(coverage > 0.0 && coverage <= 0.5) {
        bail!("--coverage must be in (0, 0.5], got {coverage}");
    }
    let platters = (objects / 3).max(1);
    let mut d = Draft::new();
    d.add("platter", platters)?;
    d.add("plate", objects - platters)?;
    d.table = table_of_area(d.movable.iter().map(footprint_area).sum::<f64>() / coverage);
    d.summary = format!(
        "Generated: {} plates and {platters} platters covering {:.0} % of the table.",
        objects - platters,
        coverage * 100.0
    );
    d.objective = vec![
        term("spread", &["class:plate"], 1.0, None),
        term("distance", &["class:platter"], 4.0, None),
        term("align", &["class:platter"], 0.5, None),
    ];
    let r = whole(&d.table);
    place(&mut d, START_GAP, poses, "lower --coverage", |_, rng| {
        uniform_in(&r, rng)
    })?;
    Ok(d)
}

/// `clutter`: 3 to 6 objects (or `--objects`) of mixed classes — boxes of four sizes, plates
/// and mugs — covering 12 to 20 % (or `--coverage`) of the table, among 2 to 4 fixed blocks;
/// their centroid drawn to the centre, the boxes squared.
pub(super) fn clutter(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let (objects, coverage) = size_of(layout, choices, 3..=6, 0.12..0.2);
    if objects < 2 || !(coverage > 0.0 && coverage <= 0.35) {
        bail!("clutter needs --objects of at least 2 and --coverage in (0, 0.35]");
    }
    let classes = ["eraser", "remote", "scale", "book", "plate", "mug"];
    let mut d = Draft::new();
    for _ in 0..objects {
        let class = classes.choose(choices).copied().unwrap_or("eraser");
        d.add(class, 1)?;
    }
    d.table = table_of_area(d.movable.iter().map(footprint_area).sum::<f64>() / coverage);
    d.fixed = blocks(&d.table, choices.random_range(2..=4), choices);
    let boxes: Vec<String> = BOXES
        .iter()
        .filter(|b| d.movable.iter().any(|o| o.class == **b))
        .map(|b| format!("class:{b}"))
        .collect();
    let boxes: Vec<&str> = boxes.iter().map(String::as_str).collect();
    d.objective = vec![term("centroid", &["*"], 4.0, None)];
    if !boxes.is_empty() {
        d.objective.push(term("align", &boxes, 0.5, None));
    }
    d.name = format!("gen-clutter-{}", layout.seed);
    d.summary = format!(
        "Generated: {objects} objects of mixed classes among {} fixed blocks, gathered to the centre and squared.",
        d.fixed.len()
    );
    let r = whole(&d.table);
    place(
        &mut d,
        START_GAP,
        poses,
        "lower --coverage or --objects",
        |_, rng| uniform_in(&r, rng),
    )?;
    Ok(d)
}

/// Up to `n` fixed blocks (4 to 12 cm by 4 to 10 cm) on `table`, away from its edges, each at
/// least 20 cm (beyond their bounding circles) from the others so that objects pass between.
fn blocks(table: &Table, n: usize, rng: &mut ChaCha8Rng) -> Vec<crate::scenario::ObjectSpec> {
    let mut out: Vec<(crate::scenario::ObjectSpec, f64)> = Vec::new();
    let (w, h) = (table.x_max - table.x_min, table.y_max - table.y_min);
    for k in 0..n {
        for _ in 0..1000 {
            let (l, b) = (
                round_mm(rng.random_range(0.04..0.12)),
                round_mm(rng.random_range(0.04..0.1)),
            );
            let radius = 0.5 * f64::hypot(l, b);
            let x = round_mm(table.x_min + rng.random_range(0.15..0.85) * w);
            let y = round_mm(table.y_min + rng.random_range(0.15..0.85) * h);
            let far = out
                .iter()
                .all(|(o, r)| f64::hypot(o.pose.x - x, o.pose.y - y) > r + radius + 0.2);
            if far {
                let theta = (rng.random_range(-PI..PI) * 1e4).round() / 1e4;
                let pose = crate::scenario::Pose { x, y, theta };
                out.push((
                    fixed(format!("block-{}", k + 1), "block", l, b, pose),
                    radius,
                ));
                break;
            }
        }
    }
    out.into_iter().map(|(o, _)| o).collect()
}

/// `dense`: 4 to 9 boxes of one class (or `--objects`) covering 30 to 45 % (or `--coverage`)
/// of the table, on a jittered grid; their centroid drawn to the centre, all squared.
pub(super) fn dense(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let (objects, coverage) = size_of(layout, choices, 4..=9, 0.3..0.45);
    if objects < 2 || !(coverage > 0.0 && coverage <= 0.45) {
        bail!("dense needs --objects of at least 2 and --coverage in (0, 0.45]");
    }
    let class = BOXES.choose(choices).copied().unwrap_or("scale");
    let mut d = Draft::new();
    d.add(class, objects)?;
    let (l, b) = match d.movable[0].shape {
        crate::scenario::Shape::Box { length, width } => (length, width),
        _ => bail!("{class} is not a box"),
    };
    let (cols, rows) = grid(objects, l / b);
    // Cells of the box's proportions, scaled so the boxes cover `coverage` of the grid.
    let k = (objects as f64 / (coverage * (cols * rows) as f64)).sqrt();
    let (cw, ch) = (l * k, b * k);
    d.table = Table {
        x_min: 0.0,
        x_max: round_mm(cols as f64 * cw + 2.0 * DENSE_GAP),
        y_min: 0.0,
        y_max: round_mm(rows as f64 * ch + 2.0 * DENSE_GAP),
    };
    d.objective = vec![
        term("centroid", &["*"], 4.0, None),
        term("align", &["*"], 0.5, None),
    ];
    d.name = format!("gen-dense-{}", layout.seed);
    d.summary = format!(
        "Generated: {objects} {class}s covering {:.0} % of the table, gathered to the centre and squared.",
        coverage * 100.0
    );
    if (k - 1.0) * b < DENSE_GAP {
        bail!("{objects} {class}s leave no room between them: lower --coverage");
    }
    // Cells in a seeded order; each box stays inside its cell less half the gap, turned and
    // moved by a jitter that halves every 20 tries.
    let mut cells: Vec<usize> = (0..cols * rows).collect();
    rand::seq::SliceRandom::shuffle(cells.as_mut_slice(), choices);
    let mut tries: (usize, u32) = (usize::MAX, 0);
    place(&mut d, DENSE_GAP, poses, "lower --coverage", |i, rng| {
        tries = if tries.0 == i {
            (i, tries.1 + 1)
        } else {
            (i, 0)
        };
        let jitter = 0.5f64.powf(f64::from(tries.1 / 20));
        let (c, r) = (cells[i] % cols, cells[i] / cols);
        let x = DENSE_GAP + (c as f64 + 0.5) * cw;
        let y = DENSE_GAP + (r as f64 + 0.5) * ch;
        let room = |turn: f64| {
            let (cos, sin) = (turn.cos().abs(), turn.sin().abs());
            let rx = 0.5 * (cw - DENSE_GAP - cos * l - sin * b);
            let ry = 0.5 * (ch - DENSE_GAP - sin * l - cos * b);
            (rx.max(0.0), ry.max(0.0), rx >= 0.0 && ry >= 0.0)
        };
        let turn = jitter * rng.random_range(-0.35..0.35);
        let (turn, (rx, ry, _)) = match room(turn) {
            fits @ (_, _, true) => (turn, fits),
            _ => (0.0, room(0.0)),
        };
        let dx = jitter * rx * rng.random_range(-1.0..1.0);
        let dy = jitter * ry * rng.random_range(-1.0..1.0);
        let way = if rng.random_bool(0.5) { PI } else { 0.0 };
        Pose::new(x + dx, y + dy, way + turn)
    })?;
    Ok(d)
}

/// Columns and rows of a grid of at least `n` cells of aspect `aspect` (width over height)
/// whose whole is nearest 3 : 2, with fewer than a row's worth of cells left over.
fn grid(n: usize, aspect: f64) -> (usize, usize) {
    (1..=n)
        .map(|rows| (n.div_ceil(rows), rows))
        .filter(|&(cols, rows)| cols * rows - n < cols)
        .min_by(|a, b| {
            let off = |(c, r): (usize, usize)| (c as f64 * aspect / (r as f64 * 1.5)).ln().abs();
            off(*a).total_cmp(&off(*b))
        })
        .unwrap_or((n, 1))
}

/// `cluster`: 2 to 4 plates and 1 or 2 boxes started in one half or one corner of the table,
/// covering 25 to 35 % of it (or `--coverage` of the whole table); the plates spread, the
/// boxes drawn to the middle of the opposite part and squared.
pub(super) fn cluster(
    layout: &Layout,
    choices: &mut ChaCha8Rng,
    poses: &mut ChaCha8Rng,
) -> anyhow::Result<Draft> {
    let boxes = choices.random_range(1..=2);
    let objects = layout
        .objects
        .unwrap_or_else(|| boxes + choices.random_range(2..=4));
    if objects < boxes + 2 {
        bail!("cluster needs --objects of at least {}", boxes + 2);
    }
    // 0-3: the left, right, lower or upper half; 4-7: a corner.
    let part = choices.random_range(0..8);
    let share = if part < 4 { 0.5 } else { 0.25 };
    let coverage = layout
        .coverage
        .unwrap_or_else(|| percent(share * choices.random_range(0.25..0.35)));
    if !(coverage > 0.0 && coverage / share <= 0.5) {
        bail!(
            "--coverage must be in (0, {}] for this cluster, got {coverage}",
            0.5 * share
        );
    }
    let mut d = Draft::new();
    let class = BOXES.choose(choices).copied().unwrap_or("eraser");
    d.add(class, boxes)?;
    d.add("plate", objects - boxes)?;
    d.table = table_of_area(d.movable.iter().map(footprint_area).sum::<f64>() / coverage);
    let (w, h) = (d.table.x_max, d.table.y_max);
    let region: Rect = match part {
        0 => [0.0, 0.5 * w, 0.0, h],
        1 => [0.5 * w, w, 0.0, h],
        2 => [0.0, w, 0.0, 0.5 * h],
        3 => [0.0, w, 0.5 * h, h],
        p => {
            let (x0, y0) = (
                if p % 2 == 0 { 0.0 } else { 0.5 * w },
                if p < 6 { 0.0 } else { 0.5 * h },
            );
            [x0, x0 + 0.5 * w, y0, y0 + 0.5 * h]
        }
    };
    // The middle of the opposite part: the region's centre mirrored through the table's.
    let target = [
        w - 0.5 * (region[0] + region[1]),
        h - 0.5 * (region[2] + region[3]),
    ];
    let select = format!("class:{class}");
    d.objective = vec![
        term("spread", &["class:plate"], 1.0, None),
        term("distance", &[select.as_str()], 4.0, Some(target)),
        term("align", &[select.as_str()], 0.5, None),
    ];
    d.name = format!("gen-cluster-{}", layout.seed);
    d.summary = format!(
        "Generated: {} plates and {boxes} {class}(s) started in {} of the table; plates spread, the {class}(s) to the opposite part and squared.",
        objects - boxes,
        if part < 4 { "one half" } else { "one corner" }
    );
    place(
        &mut d,
        START_GAP,
        poses,
        "lower --coverage or --objects",
        |_, rng| uniform_in(&region, rng),
    )?;
    Ok(d)
}
