//! WAVEFRONT: how far an object's centre must travel to reach a goal when it has to go round
//! the fixed obstacles — a navigation function over the table, spread out from the goal cell by
//! cell (Dijkstra on an eight-connected grid).
//!
//! ROUTE's search is guided by the pushes still needed; measured in a straight line, that guide
//! points a box in a U of walls at the U's back wall, and the search fills the U before it
//! looks out of the mouth. Measured along the wavefront, it points out of the mouth at once.
//!
//! A cell is free when a disk of the object's inner radius fits there (on the table, clear of
//! every obstacle), so the distance never exceeds what the object needs at its best heading:
//! an optimistic guide, as a search heuristic must be. Movable objects are not in it; they move.

use crate::constraints::Constraints;
use crate::ordered::Ordered;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Most cells along the table's longer side.
const MAX_CELLS: f64 = 256.0;

/// The distance from every cell of the table to one goal, for one object.
pub struct Wavefront {
    x_min: f64,
    y_min: f64,
    cell: f64,
    cols: usize,
    rows: usize,
    /// Per cell, row by row, the distance to the goal (m); infinite where none is free.
    distance: Vec<f32>,
}

impl Wavefront {
    /// The wavefront of object `i` toward the goal position `goal`, on cells of about
    /// `resolution` (m; at most [`MAX_CELLS`] along the table's longer side).
    pub fn new(constraints: &Constraints, i: usize, goal: [f64; 2], resolution: f64) -> Wavefront {
        let t = constraints.table();
        let (w, h) = (t.x_max - t.x_min, t.y_max - t.y_min);
        let cell = resolution.max(w.max(h) / MAX_CELLS).max(1e-4);
        let cols = (w / cell).ceil().max(1.0) as usize;
        let rows = (h / cell).ceil().max(1.0) as usize;
        let r = constraints.inner_radius(i);
        let centre = |k: usize| {
            let (c, r) = (k % cols, k / cols);
            (
                t.x_min + (c as f64 + 0.5) * cell,
                t.y_min + (r as f64 + 0.5) * cell,
            )
        };
        let free: Vec<bool> = (0..cols * rows)
            .map(|k| {
                let (x, y) = centre(k);
                constraints.disk_free(x, y, r)
            })
            .collect();
        let mut front = Wavefront {
            x_min: t.x_min,
            y_min: t.y_min,
            cell,
            cols,
            rows,
            distance: vec![f32::INFINITY; cols * rows],
        };
        let seed = front.index(goal[0], goal[1]);
        front.spread(seed, &free);
        front
    }

    /// Dijkstra from `seed` over the free cells: straight steps cost a cell, diagonal ones √2
    /// cells and only between two free straight neighbours (no cutting a wall's corner).
    fn spread(&mut self, seed: usize, free: &[bool]) {
        let (cols, rows) = (self.cols as isize, self.rows as isize);
        let straight = self.cell as f32;
        let diagonal = straight * std::f32::consts::SQRT_2;
        let mut open = BinaryHeap::new();
        self.distance[seed] = 0.0;
        open.push(Reverse((Ordered(0.0), seed)));
        while let Some(Reverse((Ordered(d), k))) = open.pop() {
            let d = d as f32;
            if d > self.distance[k] {
                continue;
            }
            let (c, r) = ((k % self.cols) as isize, (k / self.cols) as isize);
            for (dc, dr) in NEIGHBOURS {
                let (nc, nr) = (c + dc, r + dr);
                if nc < 0 || nr < 0 || nc >= cols || nr >= rows {
                    continue;
                }
                let n = (nr * cols + nc) as usize;
                let step = if dc != 0 && dr != 0 {
                    let side = |cc: isize, rr: isize| free[(rr * cols + cc) as usize];
                    if !(side(c + dc, r) && side(c, r + dr)) {
                        continue;
                    }
                    diagonal
                } else {
                    straight
                };
                if free[n] && d + step < self.distance[n] {
                    self.distance[n] = d + step;
                    open.push(Reverse((Ordered(f64::from(d + step)), n)));
                }
            }
        }
    }

    /// The cell holding (`x`, `y`), clamped into the grid.
    fn index(&self, x: f64, y: f64) -> usize {
        let clamp = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 1);
        let c = clamp((x - self.x_min) / self.cell, self.cols);
        let r = clamp((y - self.y_min) / self.cell, self.rows);
        r * self.cols + c
    }

    /// How far the object's centre at (`x`, `y`) must travel round the obstacles to the goal
    /// (m): its cell's distance or, in a cell the grid found blocked (a centre that fits only
    /// at some headings, closer to a wall than a cell), the nearest free neighbour's plus the
    /// step to it; infinite when no way is known.
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        let k = self.index(x, y);
        let d = self.distance[k];
        if d.is_finite() {
            return f64::from(d);
        }
        let (c, r) = ((k % self.cols) as isize, (k / self.cols) as isize);
        NEIGHBOURS
            .iter()
            .filter_map(|&(dc, dr)| {
                let (nc, nr) = (c + dc, r + dr);
                let inside =
                    nc >= 0 && nr >= 0 && nc < self.cols as isize && nr < self.rows as isize;
                inside.then(|| f64::from(self.distance[(nr * self.cols as isize + nc) as usize]))
            })
            .map(|d| d + self.cell * std::f64::consts::SQRT_2)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The eight neighbours of a cell, as (column, row) offsets.
const NEIGHBOURS: [(isize, isize); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;
    use crate::pose::Pose;

    #[test]
    fn the_way_round_a_wall_is_longer_than_the_straight_line_and_short_of_a_detour() {
        // A wall at x = 0.5 from y = 0.02 to 0.38 on a 1 × 0.6 table; its far end is open.
        let p = problem(
            vec![Pose::new(0.2, 0.2, 0.0), Pose::new(0.8, 0.2, 0.0)],
            true,
        );
        let front = Wavefront::new(&p.constraints, 0, [0.8, 0.2], 0.01);
        let d = front.distance(0.2, 0.2);
        // Round the wall's end (≥ 0.38 + 0.05 high): up from 0.2 to 0.43, across, down again.
        let round = 2.0 * (0.3f64.hypot(0.23));
        assert!(d > 0.6 + 0.1, "{d} is no longer than the straight way");
        assert!(d < round + 0.05, "{d} against {round} round the wall's end");
        assert!(front.distance(0.8, 0.2) < 0.02, "the goal's own cell");
        // On the goal's side the way is straight.
        let near = front.distance(0.8, 0.45);
        assert!((near - 0.25).abs() < 0.03, "{near}");
    }

    #[test]
    fn a_goal_sealed_off_by_a_wall_across_the_table_is_out_of_reach() {
        use crate::objective::TermKind;
        use crate::planner::route::tests::disks;
        use crate::scene::Obstacle;
        use crate::shape::Shape;
        use crate::table::Table;
        let table = Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 0.6,
        };
        let wall = Obstacle {
            id: "wall".into(),
            shape: Shape::Box {
                length: 0.02,
                width: 0.6,
            },
            pose: Pose::new(0.5, 0.3, 0.0),
        };
        let poses = vec![Pose::new(0.2, 0.2, 0.0), Pose::new(0.8, 0.2, 0.0)];
        let p = disks(table, poses, vec![wall], TermKind::Spread);
        let front = Wavefront::new(&p.constraints, 0, [0.8, 0.2], 0.01);
        assert!(front.distance(0.2, 0.2).is_infinite());
        assert!((front.distance(0.8, 0.5) - 0.3).abs() < 0.03);
    }
}
