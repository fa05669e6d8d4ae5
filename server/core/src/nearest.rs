//! Nearest-neighbour search under ρ (Eq. 11) that does not slow down as the tree grows.
//!
//! A k-d tree over the configurations' coordinates — every object's x, y and, where ρ weighs
//! it, its heading — with buckets of points at the leaves and, at every cell, the box its
//! points span. A query visits cells best first: a cell's bound is ρ from the query to its box
//! (per object, `w_p·‖gap in x, y‖ + w_θ·gap in heading`, the heading's gap taken the short way
//! round the circle), a true lower bound of ρ to anything in it, so the search is exact once
//! the best bound left reaches the best distance found. In many dimensions (thirty objects are
//! ninety) proving that can mean scanning most of the tree, so a query does at most
//! [`QUERY_WORK`] per-object terms of work, the most promising leaves first, and returns the
//! nearest among those it scanned: the
//! exact nearest on small scenes, and on large ones a near one, as approximate k-d trees do for
//! sampling planners; either way a query costs the same however large the tree grows.
//!
//! Insertion puts a point in its leaf, widening the boxes on the way, and splits a full leaf at
//! the median of its widest coordinate. An RRT grows outward, which would chain splits along
//! the frontier; a cell whose larger side holds more than [`BALANCE`] of its points is rebuilt
//! at medians once it has doubled since it was built (a scapegoat rule), so the depth stays
//! logarithmic at an amortised O(log² n) per insertion.

use crate::metric::Metric;
use crate::ordered::Ordered;
use crate::pose::{Pose, wrap_angle};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Points a leaf holds before it splits.
const LEAF: usize = 8;

/// The largest share of a split cell's points one side may hold before the cell is rebuilt.
const BALANCE: f64 = 0.8;

/// The work a query may do, in per-object terms of ρ: a point's distance costs one term per
/// object and one more, a cell's bound one per object and [`CELL_COST`] more for the heap. The
/// query's own leaf is always scanned, then cells best first until the work is spent — about
/// 85 cells for one object, 20 for thirty.
pub const QUERY_WORK: usize = 600;

/// What visiting a cell costs beyond its per-object terms (the heap's push and pop), in terms.
const CELL_COST: usize = 6;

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
    Leaf(Vec<u32>),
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
            cells: vec![Cell::Leaf(Vec::new())],
            boxes: Vec::new(),
            objects: 0,
            len: 0,
            work: Some(QUERY_WORK),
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
        let mut path = Vec::new();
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
        let Cell::Leaf(ids) = &mut self.cells[at as usize] else {
            unreachable!("the descent ends at a leaf")
        };
        ids.push(id as u32);
        if ids.len() > LEAF && ids.len() % LEAF == 1 {
            let ids = std::mem::take(ids);
            self.cells[at as usize] = self.build(ids, metric, &config);
        }
        if let Some(top) = self.unbalanced(&path) {
            self.rebuild(top, metric, &config);
        }
    }

    /// The nearest configuration to `q` under `metric` found within the query's work, and its
    /// distance; `config(k)` gives configuration `k`. `None` when empty.
    pub fn nearest<'a>(
        &self,
        q: &[Pose],
        metric: &Metric,
        config: impl Fn(usize) -> &'a [Pose],
    ) -> Option<(usize, f64)> {
        if self.len == 0 {
            return None;
        }
        let coords: Vec<[f64; 3]> = q.iter().map(|p| [p.x, p.y, wrap_angle(p.theta)]).collect();
        let mut search = Query {
            q,
            metric,
            best: (usize::MAX, f64::INFINITY),
            work: self.work.unwrap_or(usize::MAX),
        };
        // The query's own leaf first, found by the split planes alone: a candidate to prune
        // by before any bound is computed.
        let home = self.leaf_of(q);
        self.scan(home, &mut search, &config);
        let mut open = BinaryHeap::with_capacity(64);
        open.push(Reverse((Ordered(self.bound(0, &coords, metric)), 0u32)));
        while let Some(Reverse((Ordered(bound), cell))) = open.pop() {
            if bound >= search.best.1 || search.work == 0 {
                break;
            }
            match &self.cells[cell as usize] {
                Cell::Leaf(_) if cell == home => {}
                Cell::Leaf(_) => self.scan(cell, &mut search, &config),
                Cell::Split { below, above, .. } => {
                    for child in [*below, *above] {
                        search.work = search.work.saturating_sub(self.objects + CELL_COST);
                        let b = self.bound(child, &coords, metric);
                        if b < search.best.1 {
                            open.push(Reverse((Ordered(b), child)));
                        }
                    }
                }
            }
        }
        let best = search.best;
        (best.0 != usize::MAX).then_some(best)
    }

    /// The leaf whose cell holds `q`.
    fn leaf_of(&self, q: &[Pose]) -> u32 {
        let mut at = 0u32;
        while let Cell::Split {
            axis,
            at: split,
            below,
            above,
            ..
        } = &self.cells[at as usize]
        {
            at = if axis.of(q) < *split { *below } else { *above };
        }
        at
    }

    /// Takes the nearest point of leaf `cell` into the search's best.
    fn scan<'a>(&self, cell: u32, search: &mut Query, config: &impl Fn(usize) -> &'a [Pose]) {
        let Cell::Leaf(ids) = &self.cells[cell as usize] else {
            return;
        };
        search.work = search.work.saturating_sub((self.objects + 1) * ids.len());
        for &id in ids {
            let limit = search.best.1;
            if let Some(d) = distance_below(search.metric, config(id as usize), search.q, limit) {
                search.best = (id as usize, d);
            }
        }
    }

    /// ρ from the query's coordinates to cell `cell`'s box: no point in it is nearer.
    fn bound(&self, cell: u32, q: &[[f64; 3]], metric: &Metric) -> f64 {
        let spans = &self.boxes[cell as usize * self.objects..][..self.objects];
        let w = metric.position_weight();
        let mut sum = 0.0;
        for (o, (span, v)) in spans.iter().zip(q).enumerate() {
            let gx = gap(v[0], span[0]);
            let gy = gap(v[1], span[1]);
            sum += w * (gx * gx + gy * gy).sqrt();
            if metric.counts_orientation(o) {
                sum += metric.orientation_weight(o) * heading_gap(v[2], span[2]);
            }
        }
        sum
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
            Cell::Leaf(ids) => ids.len(),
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
        match std::mem::replace(&mut self.cells[cell as usize], Cell::Leaf(Vec::new())) {
            Cell::Leaf(ids) => out.extend(ids),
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
            return Cell::Leaf(ids);
        }
        let Some((axis, at)) = median_split(&ids, metric, config) else {
            return Cell::Leaf(ids);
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
        self.cells.push(Cell::Leaf(Vec::new()));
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
            let (got, d) = index.nearest(&q, &m, |k| &points[k]).unwrap();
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
            let (_, d) = index.nearest(&q, &m, |k| &points[k]).unwrap();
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
        let (got, d) = index.nearest(&q, &m, |k| &points[k]).unwrap();
        assert!((d - linear_nearest(&points, &m, &q)).abs() < 1e-12);
        assert!(
            got < 100,
            "a point at +3.1 is 0.08 rad from −3.1: got {got}"
        );
    }

    #[test]
    fn within_its_work_best_first_mostly_finds_the_nearest_and_never_far_off() {
        let m = metric();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let points: Vec<Vec<Pose>> = (0..20_000).map(|_| random_config(&mut rng)).collect();
        let mut index = NearestIndex::new();
        for id in 0..points.len() {
            index.insert(id, &m, |k| &points[k]);
        }
        let queries = 300;
        let mut exact = 0;
        let (mut worst, mut total): (f64, f64) = (1.0, 0.0);
        for _ in 0..queries {
            let q = random_config(&mut rng);
            let (_, d) = index.nearest(&q, &m, |k| &points[k]).unwrap();
            let want = linear_nearest(&points, &m, &q);
            assert!(d >= want - 1e-12, "nothing is nearer than the nearest");
            exact += usize::from(d - want < 1e-12);
            worst = worst.max(d / want);
            total += d / want;
        }
        assert!(exact * 4 >= queries * 3, "{exact} of {queries} exact");
        let mean = total / queries as f64;
        assert!(
            mean < 1.03,
            "answers are {mean} times the nearest on average"
        );
        assert!(worst < 1.6, "the worst answer is {worst} times the nearest");
    }

    #[test]
    fn empty_index_has_no_nearest() {
        let points: Vec<Vec<Pose>> = vec![];
        assert!(
            NearestIndex::new()
                .nearest(&[Pose::new(0.0, 0.0, 0.0)], &metric(), |k| &points[k])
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
