//! Placing a draft's movable objects at a valid start: poses proposed by the kind, kept when
//! the planner's own constraints say the footprint lies on the table and far enough from the
//! edges, the fixed obstacles and every object already placed.

use super::{Draft, round_mm};
use anyhow::bail;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use taskspace_core::Pose;

/// Poses drawn per object before the layout is given up as too crowded.
pub(super) const TRIES_PER_OBJECT: usize = 20_000;

/// A rectangle of the table (m): `[x_min, x_max, y_min, y_max]`.
pub(super) type Rect = [f64; 4];

/// A pose drawn uniformly in `r`, at any orientation.
pub(super) fn uniform_in(r: &Rect, rng: &mut ChaCha8Rng) -> Pose {
    Pose::new(
        rng.random_range(r[0]..r[1]),
        rng.random_range(r[2]..r[3]),
        rng.random_range(-PI..PI),
    )
}

/// Fresh starts of the whole placement before the layout is given up.
pub(super) const RESTARTS: usize = 10;

/// Places the draft's movable objects in their order: object `i` takes the first pose
/// `propose(i, rng)` gives whose footprint lies on the table, at least `gap` from its edges,
/// and at least `gap` from every fixed obstacle and object already placed (exact footprints,
/// checked by the planner's own constraints; objects not yet placed wait far off the table).
/// When an object finds no such pose in [`TRIES_PER_OBJECT`] proposals the placement starts
/// afresh; after [`RESTARTS`] starts it gives up with an error that ends with `hint` (which
/// flag to change).
pub(super) fn place(
    draft: &mut Draft,
    gap: f64,
    rng: &mut ChaCha8Rng,
    hint: &str,
    mut propose: impl FnMut(usize, &mut ChaCha8Rng) -> Pose,
) -> anyhow::Result<()> {
    for (k, o) in draft.movable.iter_mut().enumerate() {
        o.pose = crate::scenario::Pose {
            x: 1e3 + 10.0 * k as f64,
            y: 1e3,
            theta: 0.0,
        };
    }
    let job = taskspace_proto::PlanJob::try_from(&crate::bench::request_of(&draft.scenario())?)?;
    let constraints = &job.problem.constraints;
    let table = draft.table;
    let fits = |i: usize, p: &Pose, poses: &[Pose]| {
        let [x0, x1, y0, y1] = constraints.shape(i).aabb(p);
        x0 >= table.x_min + gap
            && x1 <= table.x_max - gap
            && y0 >= table.y_min + gap
            && y1 <= table.y_max - gap
            && constraints.penetrations(i, p, poses, gap).is_empty()
    };
    let mut stuck = 0;
    for _ in 0..RESTARTS {
        let mut poses = job.problem.start.poses.clone();
        let placed = (0..poses.len()).all(|i| {
            let pose = (0..TRIES_PER_OBJECT).find_map(|_| {
                let p = propose(i, rng);
                fits(i, &p, &poses).then_some(p)
            });
            let Some(p) = pose else {
                stuck = i;
                return false;
            };
            // Rounded to what the file keeps, and checked again as rounded.
            let r = Pose::new(round_mm(p.x), round_mm(p.y), (p.theta * 1e4).round() / 1e4);
            poses[i] = if fits(i, &r, &poses) { r } else { p };
            true
        });
        if placed {
            for (o, p) in draft.movable.iter_mut().zip(&poses) {
                o.pose = crate::scenario::Pose {
                    x: p.x,
                    y: p.y,
                    theta: p.theta,
                };
            }
            return Ok(());
        }
    }
    bail!(
        "no valid start for {} after {RESTARTS} x {TRIES_PER_OBJECT} tries: {hint}",
        draft.movable[stuck].id
    )
}
