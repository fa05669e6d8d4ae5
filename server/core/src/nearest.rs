//! Nearest-neighbour search under ρ (Eq. 11) that does not slow down as the tree grows.
//!
//! A k-d tree over the configurations' coordinates — every object's x, y and, where ρ weighs
//! it, its heading — with buckets of points at the leaves (their configurations copied beside
//! their ids, so a leaf is scanned from one place in memory) and, at every cell, the box its
//! points span. A cell's bound is ρ from the query to its box (per object, `w_p·‖gap in x, y‖ +
//! w_θ·gap in heading`, the heading's gap taken the short way round the circle), a true lower
//! bound of ρ to anything in it. A query goes down its own side of every split to a leaf, as
//! best-bin-first k-d trees do, filing the far side of each split it passes with the parent's
//! bound widened to the split plane — one object's term changed, O(1) a split — then goes down
//! again from the filed cell of least bound, and so on; it is exact once the least bound left
//! reaches the best distance found. In many dimensions (thirty objects are ninety) proving
//! that can mean scanning most of the tree, so a query does at most [`QUERY_WORK`] per-object
//! terms of work and returns the nearest among the leaves it scanned: a near one, as
//! approximate k-d trees give sampling planners, at a cost that stays the same however large
//! the tree grows.
//!
//! Insertion puts a point in its leaf, widening the boxes on the way, and splits a full leaf at
//! the median of its widest coordinate. An RRT grows outward, which would chain splits along
//! the frontier; a cell whose larger side holds more than [`BALANCE`] of its points is rebuilt
//! at medians once it has doubled since it was built (a scapegoat rule), so the depth stays
//! logarithmic at an amortised O(log² n) per insertion.

use crate::metric::Metric;
use crate::ordered::Ordered;
use crate::pose::{Pose, wrap_angle};
use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Points a leaf holds before it splits. A leaf is scanned from contiguous copies, so a larger
/// one costs little to scan and keeps the tree shallow: 8 grew the planner's tree a fifth
/// slower, 32 no faster than 16.
const LEAF: usize = 16;

/// The largest share of a split cell's points one side may hold before the cell is rebuilt.
const BALANCE: f64 = 0.8;

/// The work a query may do, in per-object terms of ρ: a point's distance costs one term per
/// object and one more, a filed cell's box one per object and [`CELL_COST`] more for the heap,
/// a split passed on the way down [`SPLIT_COST`]. The query's own leaf is always scanned, then
/// the filed cells of least bound until the work is spent: on one object two or three leaves,
/// on thirty the query's own. Set by the planner's throughput at equal plan quality: 600 found
/// the exact nearest more often and grew the tree a quarter to a third slower.
pub const QUERY_WORK: usize = 150;

/// What visiting a cell costs beyond its per-object terms (the heap's push and pop), in terms.
const CELL_COST: usize = 6;

/// What passing a split on the way down costs, in terms: one object's term, updated.
const SPLIT_COST: usize = 2;

/// Smallest cell the balance rule rebuilds: below it, a chain is short anyway.
const REBUILD_FROM: usize = 8 * LEAF;

/// One coordinate of a configuration: an object's x (0), y (1) or wrapped heading (2).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Axis {
    object: u32,
    coord: u8,
}

impl Axis {
    fn of(&self, config: &[Pose]) -> f64 {
        coordinate(&config[self.object as usize], self.coord)
    }
}

/// Coordinate `coord` of a pose; headings wrapped to [−π, π).
#[inline]
fn coordinate(p: &Pose, coord: u8) -> f64 {
    match coord {
        0 => p.x,
        1 => p.y,
        _ => wrap_angle(p.theta),
    }
}

/// Per object, the least and greatest x, y and heading of a cell's points.
type Span = [(f64, f64); 3];

/// An empty span, which every value widens.
const EMPTY: Span = [(f64::INFINITY, f64::NEG_INFINITY); 3];

#[derive(Clone, Debug)]
enum Cell {
    /// Points with the coordinate below `at` are in `below`, the rest in `above`.
    Split {
        axis: Axis,
        at: f64,
        below: u32,
        above: u32,
        size: u32,
        /// Points it held when it was built: a cell is rebuilt only once it has doubled, so
        /// a split that many equal coordinates leave lopsided is not rebuilt on every insertion.
        built: u32,
    },
    Leaf(Bucket),
}

/// A leaf's points: their ids and, beside them, copies of their configurations, so that a
/// query scans a leaf from one place in memory rather than fetching each point from the tree.
#[derive(Clone, Debug, Default)]
struct Bucket {
    ids: Vec<u32>,
    /// `ids.len()` configurations, one after another.
    poses: Vec<Pose>,
}

impl Bucket {
    /// A bucket of `ids`, their configurations copied from `config`.
    fn of<'a>(ids: Vec<u32>, config: &impl Fn(usize) -> &'a [Pose]) -> Bucket {
        let poses = ids
            .iter()
            .flat_map(|&id| config(id as usize))
            .copied()
            .collect();
        Bucket { ids, poses }
    }
}

/// The index: ids of configurations, which the caller stores (`config(id)` gives one).
#[derive(Clone, Debug)]
pub struct NearestIndex {
    cells: Vec<Cell>,
    /// Each cell's box: `objects` spans per cell, in cell order.
    boxes: Vec<Span>,
    objects: usize,
    len: usize,
    /// The work a query may do ([`QUERY_WORK`]); `None`: unbounded, always exact.
    work: Option<usize>,
    /// A query's gaps and heap, kept so a query allocates nothing.
    scratch: RefCell<Scratch>,
    /// An insertion's way down, kept likewise.
    path: Vec<u32>,
}

/// What a query works in: per object, the gaps to the cell being descended, and the cells
/// filed for later, least bound first.
#[derive(Clone, Debug, Default)]
struct Scratch {
    gaps: Vec<[f64; 3]>,
    open: BinaryHeap<Reverse<(Ordered, u32)>>,
}

impl Default for NearestIndex {
    fn default() -> Self {
        Self::new()
    }
}

impl NearestIndex {
    /// An empty index whose queries do at most [`QUERY_WORK`].
    pub fn new() -> Self {
        NearestIndex {
            cells: vec![Cell::Leaf(Bucket::default())],
            boxes: Vec::new(),
            objects: 0,
            len: 0,
            work: Some(QUERY_WORK),
            scratch: RefCell::default(),
            path: Vec::new(),
        }
    }

    /// An empty index whose queries always find the exact nearest, however long it takes.
    pub fn exact() -> Self {
        NearestIndex {
            work: None,
            ..Self::new()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds configuration `id`; `config(k)` gives configuration `k` (for every `k` added so
    /// far and `id` itself), `metric` the weights the splits follow.
    pub fn insert<'a>(&mut self, id: usize, metric: &Metric, config: impl Fn(usize) -> &'a [Pose]) {
        let me = config(id);
        if self.len == 0 {
            self.objects = me.len();
            self.boxes = vec![EMPTY; self.objects];
        }
        self.len += 1;
        let mut path = std::mem::take(&mut self.path);
        path.clear();
        let mut at = 0u32;
        loop {
            self.widen(at, me);
            let Cell::Split {
                axis,
                at: split,
                below,
                above,
                size,
                ..
            } = &mut self.cells[at as usize]
            else {
                break;
            };
            *size += 1;
            path.push(at);
            at = if axis.of(me) < *split { *below } else { *above };
        }
        let Cell::Leaf(bucket) = &mut self.cells[at as usize] else {
            unreachable!("the descent ends at a leaf")
        };
        bucket.ids.push(id as u32);
        bucket.poses.extend_from_slice(me);
        let held = bucket.ids.len();
        if held > LEAF && held % LEAF == 1 {
            let ids = std::mem::take(&mut bucket.ids);
            self.cells[at as usize] = self.build(ids, metric, &config);
        }
        if let Some(top) = self.unbalanced(&path) {
            self.rebuild(top, metric, &config);
        }
        self.path = path;
    }

    /// The nearest configuration to `q` under `metric` found within the query's work, and its
    /// distance. `None` when empty.
    pub fn nearest(&self, q: &[Pose], metric: &Metric) -> Option<(usize, f64)> {
        if self.len == 0 {
            return None;
        }
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { gaps, open } = &mut *scratch;
        gaps.clear();
        gaps.resize(self.objects, [0.0; 3]);
        open.clear();
        let mut search = Query {
            q,
            metric,
            best: (usize::MAX, f64::INFINITY),
            work: self.work.unwrap_or(usize::MAX),
            gaps,
        };
        // Down the query's own side from the root to its leaf, then from the most promising
        // cell passed on the way, and so on. Each descent files the far side of every split it
        // passes with a bound from the split alone; a filed cell's own box is read only when
        // it comes out of the heap.
        self.descend(0, &mut search, open);
        while let Some(Reverse((Ordered(filed), cell))) = open.pop() {
            if filed >= search.best.1 || search.work == 0 {
                break;
            }
            self.descend(cell, &mut search, open);
        }
        let best = search.best;
        (best.0 != usize::MAX).then_some(best)
    }

    /// From `cell` down the query's side of each split to a leaf, which it scans. The far side
    /// of each split goes into `open` with a lower bound of ρ to it: the cell's box gap to the
    /// query, per object, widened on the split's coordinate to the split plane (its points all
    /// lie beyond it), which changes one object's term of the sum — O(1) a split, not O(n).
    fn descend(
        &self,
        mut cell: u32,
        search: &mut Query,
        open: &mut BinaryHeap<Reverse<(Ordered, u32)>>,
    ) {
        search.work = search.work.saturating_sub(self.objects + CELL_COST);
        let bound = self.gaps_to(cell, search);
        if bound >= search.best.1 {
            return;
        }
        while let Cell::Split {
            axis,
            at,
            below,
            above,
            ..
        } = &self.cells[cell as usize]
        {
            let v = axis.of(search.q);
            let (near, far) = if v < *at {
                (*below, *above)
            } else {
                (*above, *below)
            };
            search.work = search.work.saturating_sub(SPLIT_COST);
            let o = axis.object as usize;
            let mut gaps = search.gaps[o];
            let k = axis.coord as usize;
            gaps[k] = gaps[k].max(plane_gap(v, *at, axis.coord));
            let b = bound - term(search.metric, o, &search.gaps[o]) + term(search.metric, o, &gaps);
            if b < search.best.1 {
                open.push(Reverse((Ordered(b), far)));
            }
            cell = near;
        }
        self.scan(cell, search);
    }

    /// The query's gaps to cell `cell`'s box, per object and coordinate, into `search.gaps`;
    /// returns their ρ, a lower bound of ρ to anything in the cell.
    fn gaps_to(&self, cell: u32, search: &mut Query) -> f64 {
        let spans = &self.boxes[cell as usize * self.objects..][..self.objects];
        let mut sum = 0.0;
        for (o, ((span, p), g)) in spans
            .iter()
            .zip(search.q)
            .zip(search.gaps.iter_mut())
            .enumerate()
        {
            *g = [
                gap(p.x, span[0]),
                gap(p.y, span[1]),
                heading_gap(wrap_angle(p.theta), span[2]),
            ];
            sum += term(search.metric, o, g);
        }
        sum
    }

    /// Takes the nearest point of leaf `cell` into the search's best.
    fn scan(&self, cell: u32, search: &mut Query) {
        let Cell::Leaf(bucket) = &self.cells[cell as usize] else {
            return;
        };
        search.work = search
            .work
            .saturating_sub((self.objects + 1) * bucket.ids.len());
        for (&id, poses) in bucket
            .ids
            .iter()
            .zip(bucket.poses.chunks_exact(self.objects))
        {
            let limit = search.best.1;
            if let Some(d) = distance_below(search.metric, poses, search.q, limit) {
                search.best = (id as usize, d);
            }
        }
    }

    /// Widens cell `cell`'s box to hold `config`.
    fn widen(&mut self, cell: u32, config: &[Pose]) {
        let spans = &mut self.boxes[cell as usize * self.objects..][..self.objects];
        for (span, pose) in spans.iter_mut().zip(config) {
            for (c, (lo, hi)) in span.iter_mut().enumerate() {
                let v = coordinate(pose, c as u8);
                *lo = lo.min(v);
                *hi = hi.max(v);
            }
        }
    }

    /// The topmost cell on `path` (split cells, root first) whose larger side holds more than
    /// [`BALANCE`] of its points and which has doubled since it was built.
    fn unbalanced(&self, path: &[u32]) -> Option<u32> {
        path.iter().copied().find(|&c| {
            let Cell::Split {
                below,
                above,
                size,
                built,
                ..
            } = &self.cells[c as usize]
            else {
                return false;
            };
            let size = *size as usize;
            let larger = self.size(*below).max(self.size(*above));
            size >= REBUILD_FROM
                && size >= 2 * *built as usize
                && larger as f64 > BALANCE * size as f64
        })
    }

    fn size(&self, cell: u32) -> usize {
        match &self.cells[cell as usize] {
            Cell::Split { size, .. } => *size as usize,
            Cell::Leaf(bucket) => bucket.ids.len(),
        }
    }

    /// Rebuilds the subtree at `cell` at medians.
    fn rebuild<'a>(&mut self, cell: u32, metric: &Metric, config: &impl Fn(usize) -> &'a [Pose]) {
        let mut ids = Vec::with_capacity(self.size(cell));
        self.drain(cell, &mut ids);
        self.cells[cell as usize] = self.build(ids, metric, config);
    }

    /// Moves the ids under `cell` into `out`, leaving its cells empty leaves.
    fn drain(&mut self, cell: u32, out: &mut Vec<u32>) {
        match std::mem::replace(
            &mut self.cells[cell as usize],
            Cell::Leaf(Bucket::default()),
        ) {
            Cell::Leaf(bucket) => out.extend(bucket.ids),
            Cell::Split { below, above, .. } => {
                self.drain(below, out);
                self.drain(above, out);
            }
        }
    }

    /// A balanced subtree over `ids`, its children appended to the cells with their boxes;
    /// returns its root cell, for the caller to place where the points' box already is.
    fn build<'a>(
        &mut self,
        mut ids: Vec<u32>,
        metric: &Metric,
        config: &impl Fn(usize) -> &'a [Pose],
    ) -> Cell {
        if ids.len() <= LEAF {
            return Cell::Leaf(Bucket::of(ids, config));
        }
        let Some((axis, at)) = median_split(&ids, metric, config) else {
            return Cell::Leaf(Bucket::of(ids, config));
        };
        let size = ids.len() as u32;
        let (lower, upper): (Vec<u32>, Vec<u32>) = ids
            .drain(..)
            .partition(|&id| axis.of(config(id as usize)) < at);
        let below = self.place(lower, metric, config);
        let above = self.place(upper, metric, config);
        Cell::Split {
            axis,
            at,
            below,
            above,
            size,
            built: size,
        }
    }

    /// Builds a subtree over `ids` in a new cell with its box; returns the cell.
    fn place<'a>(
        &mut self,
        ids: Vec<u32>,
        metric: &Metric,
        config: &impl Fn(usize) -> &'a [Pose],
    ) -> u32 {
        let cell = self.cells.len() as u32;
        self.cells.push(Cell::Leaf(Bucket::default()));
        self.boxes.extend(std::iter::repeat_n(EMPTY, self.objects));
        for &id in &ids {
            self.widen(cell, config(id as usize));
        }
        self.cells[cell as usize] = self.build(ids, metric, config);
        cell
    }
}

/// One query: what it asks, the best point so far and the work left.
struct Query<'q> {
    q: &'q [Pose],
    metric: &'q Metric,
    best: (usize, f64),
    work: usize,
    /// Per object, the gaps in x, y and heading from the query to the cell being descended.
    gaps: &'q mut [[f64; 3]],
}

/// Object `o`'s term of ρ for gaps `g` in x, y and heading.
#[inline]
fn term(metric: &Metric, o: usize, g: &[f64; 3]) -> f64 {
    let turn = if metric.counts_orientation(o) {
        metric.orientation_weight(o) * g[2]
    } else {
        0.0
    };
    metric.position_weight() * (g[0] * g[0] + g[1] * g[1]).sqrt() + turn
}

/// How far coordinate value `v` is from the far side of a split at `at` on coordinate
/// `coord`: straight across for x and y; for a heading (wrapped to [−π, π)), the short way
/// round to the other half of the circle the split leaves.
#[inline]
fn plane_gap(v: f64, at: f64, coord: u8) -> f64 {
    use std::f64::consts::PI;
    match (coord, v < at) {
        (0 | 1, _) => (v - at).abs(),
        // The far side is [at, π): forward to `at`, or back past −π to π.
        (_, true) => (at - v).min(v + PI),
        // The far side is [−π, at): back to `at`, or forward past π to −π.
        (_, false) => (v - at).min(PI - v),
    }
}

/// ρ from `config` to `q` if it is below `limit`, summed only while it can be.
#[inline]
fn distance_below(metric: &Metric, config: &[Pose], q: &[Pose], limit: f64) -> Option<f64> {
    let mut d = 0.0;
    for (i, (p, q)) in config.iter().zip(q).enumerate() {
        d += metric.object(i, p, q);
        if d >= limit {
            return None;
        }
    }
    Some(d)
}

/// The coordinate whose values among `ids` spread widest, weighted as ρ weighs it, and a
/// split value that leaves points on both sides; `None` when every coordinate is constant.
fn median_split<'a>(
    ids: &[u32],
    metric: &Metric,
    config: &impl Fn(usize) -> &'a [Pose],
) -> Option<(Axis, f64)> {
    let objects = config(ids[0] as usize).len();
    let mut widest: Option<(f64, Axis)> = None;
    for object in 0..objects {
        for coord in 0..3u8 {
            let weight = match coord {
                2 if !metric.counts_orientation(object) => continue,
                2 => metric.orientation_weight(object),
                _ => metric.position_weight(),
            };
            let (lo, hi) = ids
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &id| {
                    let v = coordinate(&config(id as usize)[object], coord);
                    (lo.min(v), hi.max(v))
                });
            let spread = weight * (hi - lo);
            if spread > 0.0 && widest.is_none_or(|(w, _)| spread > w) {
                let object = object as u32;
                widest = Some((spread, Axis { object, coord }));
            }
        }
    }
    let (_, axis) = widest?;
    let mut values: Vec<f64> = ids.iter().map(|&id| axis.of(config(id as usize))).collect();
    let mid = values.len() / 2;
    let (_, &mut median, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    let lowest = values.iter().copied().fold(f64::INFINITY, f64::min);
    // Everything below the median goes below; if nothing is, split just above the lowest.
    let at = if median > lowest {
        median
    } else {
        values
            .iter()
            .copied()
            .filter(|&v| v > lowest)
            .fold(f64::INFINITY, f64::min)
    };
    Some((axis, at))
}

/// How far `v` is from the interval `(lo, hi)` (infinite for an empty one).
#[inline]
fn gap(v: f64, (lo, hi): (f64, f64)) -> f64 {
    (lo - v).max(v - hi).max(0.0)
}

/// How far heading `v` is from the headings in `(lo, hi)`, the short way round.
#[inline]
fn heading_gap(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if lo > hi {
        f64::INFINITY
    } else if (lo..=hi).contains(&v) {
        0.0
    } else {
        wrap_angle(v - lo).abs().min(wrap_angle(v - hi).abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use crate::shape::Shape;
    use rand::{Rng, SeedableRng};

    /// ρ for a disk and two boxes (the disk's heading carries no weight).
    fn metric() -> Metric {
        let boxed = Shape::Box {
            length: 0.2,
            width: 0.1,
        };
        let scene = Scene::on_unit_table(&[
            ("d", Shape::Disk { radius: 0.05 }),
            ("a", boxed.clone()),
            ("b", boxed),
        ]);
        Metric::new(&scene, 1.0, 4.0)
    }

    fn random_config(rng: &mut impl Rng) -> Vec<Pose> {
        (0..3)
            .map(|_| {
                // Headings beyond a turn, as integrated pushes leave them.
                Pose::new(rng.random(), rng.random(), rng.random_range(-9.0..9.0))
            })
            .collect()
    }

    fn linear_nearest(points: &[Vec<Pose>], m: &Metric, q: &[Pose]) -> f64 {
        points
            .iter()
            .map(|p| m.distance(p, q))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn agrees_with_a_linear_scan() {
        let m = metric();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let points: Vec<Vec<Pose>> = (0..3000).map(|_| random_config(&mut rng)).collect();
        let mut index = NearestIndex::exact();
        for id in 0..points.len() {
            index.insert(id, &m, |k| &points[k]);
        }
        assert_eq!(index.len(), 3000);
        for _ in 0..300 {
            let q = random_config(&mut rng);
            let (got, d) = index.nearest(&q, &m).unwrap();
            let want = linear_nearest(&points, &m, &q);
            assert!((d - want).abs() < 1e-12, "got {got} at {d}, want {want}");
            assert!((m.distance(&points[got], &q) - d).abs() < 1e-12);
        }
    }

    #[test]
    fn a_tree_grown_outward_in_one_direction_stays_exact_and_shallow() {
        // An RRT's frontier: each point a small step beyond the last, with duplicates.
        let m = metric();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut points: Vec<Vec<Pose>> = Vec::new();
        let mut at = vec![Pose::new(0.0, 0.5, 0.0); 3];
        for step in 0..4000 {
            if step % 3 != 0 {
                at[step % 3].x += 0.0005;
                at[(step + 1) % 3].theta += 0.01;
            }
            points.push(at.clone());
        }
        let mut index = NearestIndex::exact();
        for id in 0..points.len() {
            index.insert(id, &m, |k| &points[k]);
        }
        assert!(index.depth(0) < 40, "depth {}", index.depth(0));
        for _ in 0..200 {
            let q = random_config(&mut rng);
            let (_, d) = index.nearest(&q, &m).unwrap();
            assert!((d - linear_nearest(&points, &m, &q)).abs() < 1e-12);
        }
    }

    #[test]
    fn headings_are_bounded_the_short_way_round() {
        // Points at headings near +π; a query near −π is close to them the short way.
        let m = metric();
        let points: Vec<Vec<Pose>> = (0..200)
            .map(|k| {
                let box_at = Pose::new(0.5, 0.5, if k < 100 { 3.1 } else { 0.0 });
                vec![Pose::new(0.5, 0.5, 0.0), box_at, box_at]
            })
            .collect();
        let mut index = NearestIndex::exact();
        for id in 0..points.len() {
            index.insert(id, &m, |k| &points[k]);
        }
        let q = vec![
            Pose::new(0.5, 0.5, 0.0),
            Pose::new(0.5, 0.5, -3.1),
            Pose::new(0.5, 0.5, -3.1),
        ];
        let (got, d) = index.nearest(&q, &m).unwrap();
        assert!((d - linear_nearest(&points, &m, &q)).abs() < 1e-12);
        assert!(
            got < 100,
            "a point at +3.1 is 0.08 rad from −3.1: got {got}"
        );
    }

    #[test]
    fn within_its_work_a_query_mostly_finds_the_nearest_and_never_far_off() {
        // Uniform points in nine dimensions with headings over several turns: far harder than
        // an RRT's clustered tree. With QUERY_WORK = 150 and LEAF = 16: 80 % exact, 1.03 times
        // the nearest on average, 1.87 at worst. The budget was set by the planner's nodes per
        // second at equal plan quality, not by this test.
        let m = metric();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let points: Vec<Vec<Pose>> = (0..20_000).map(|_| random_config(&mut rng)).collect();
        let mut index = NearestIndex::new();
        for id in 0..points.len() {
            index.insert(id, &m, |k| &points[k]);
        }
        let queries = 1000;
        let mut exact = 0;
        let (mut worst, mut total): (f64, f64) = (1.0, 0.0);
        for _ in 0..queries {
            let q = random_config(&mut rng);
            let (_, d) = index.nearest(&q, &m).unwrap();
            let want = linear_nearest(&points, &m, &q);
            assert!(d >= want - 1e-12, "nothing is nearer than the nearest");
            exact += usize::from(d - want < 1e-12);
            worst = worst.max(d / want);
            total += d / want;
        }
        let mean = total / queries as f64;
        println!(
            "{exact} of {queries} exact, {mean:.4} times the nearest on average, {worst:.3} at worst"
        );
        assert!(exact * 10 >= queries * 7, "{exact} of {queries} exact");
        assert!(
            mean < 1.06,
            "answers are {mean} times the nearest on average"
        );
        assert!(worst < 2.5, "the worst answer is {worst} times the nearest");
    }

    #[test]
    fn empty_index_has_no_nearest() {
        assert!(
            NearestIndex::new()
                .nearest(&[Pose::new(0.0, 0.0, 0.0)], &metric())
                .is_none()
        );
    }

    impl NearestIndex {
        /// The deepest leaf under `cell`.
        fn depth(&self, cell: u32) -> usize {
            match &self.cells[cell as usize] {
                Cell::Leaf(_) => 0,
                Cell::Split { below, above, .. } => 1 + self.depth(*below).max(self.depth(*above)),
            }
        }
    }
}
