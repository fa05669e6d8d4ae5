//! PACK: the objects one at a time, in order of how near each starts to where it would descend
//! if it were alone on the table, each routed to the cheapest goal it can reach with the others
//! where they are then — the free spots nearest that lone minimum, or where it slides to
//! against the others, each with no other object across the straight way there — and settled
//! there. For objectives that gather objects (clean30's thirty objects drawn to the centre)
//! this packs inside out: the objects nearest the middle settle first and each later one comes
//! to rest against them, where ARRANGE, routing objects into the tight slots of one joint
//! minimum, stalls. Not in the paper; its plan competes with the others for the best node,
//! like any.

use crate::metric::planar_distance;
use crate::planner::direct_gd::{Others, descend_one};
use crate::planner::route::Route;
use crate::planner::search::Search;
use crate::pose::Pose;
use crate::tolerance::{GAIN_EPS, LENGTH_EPS};

/// Spacing of the grid [`Search::free_spots`] searches (m).
const SPOT_GRID: f64 = 0.02;
/// Farthest from the lone minimum [`Search::free_spots`] looks (m).
const SPOT_REACH: f64 = 0.6;
/// Free spots [`Search::pack_one`] weighs for each object.
const FREE_SPOTS: usize = 2;
/// Goals routed to, cheapest first, before an object stays where it is.
const ROUTES_TRIED: usize = 4;

impl Search<'_> {
    /// From node `from`, moves each object in [`Search::pack_order`] to its own minimum with
    /// the others where they are then ([`Search::pack_one`]), and finishes with cost-lowering
    /// pushes; returns the last node reached.
    pub(crate) fn pack(&mut self, from: usize) -> usize {
        let mut at = from;
        let spiral = spiral();
        for i in self.pack_order(from) {
            if self.should_stop() {
                break;
            }
            at = self.pack_one(at, i, &spiral);
        }
        self.descend_with_pushes(at)
    }

    /// The objects nearest where each would descend alone on the table (the others absent)
    /// first: for a pull toward one point, from the inside out.
    fn pack_order(&self, from: usize) -> Vec<usize> {
        let config = self.tree.config(from);
        let stop = || self.out_of_time();
        let settings = &self.options.descent;
        // Each lone descent evaluates the objective tens of times (O(n²) for a spread over n
        // objects): once out of time the rest keep their index order, and PACK stops anyway.
        let mut far: Vec<(f64, usize)> = (0..config.len())
            .map(|i| {
                if stop() {
                    return (f64::INFINITY, i);
                }
                let alone = descend_one(self.problem, config, i, Others::Absent, settings, &stop);
                (planar_distance(&config[i], &alone), i)
            })
            .collect();
        far.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        far.into_iter().map(|(_, i)| i).collect()
    }

    /// Routes object `i` from node `at` to the cheapest reachable of its candidate goals, the
    /// others fixed where they are: the free spots nearest where it would go alone
    /// ([`Search::free_spots`]), and where it slides to descending from where it is, each with
    /// an open straight way ([`open_way`]); settles it there. Returns the last node reached
    /// (`at` when no goal lowers the cost or can be reached).
    fn pack_one(&mut self, at: usize, i: usize, spiral: &[(f64, f64)]) -> usize {
        let config = self.tree.config(at).to_vec();
        let settings = &self.options.descent;
        let stop = || self.out_of_time();
        let alone = descend_one(self.problem, &config, i, Others::Absent, settings, &stop);
        let mut seed = config.clone();
        seed[i] = alone;
        let mut goals = self.free_spots(&config, i, &alone, spiral, FREE_SPOTS);
        goals.push(descend_one(
            self.problem,
            &seed,
            i,
            Others::Frozen,
            settings,
            &stop,
        ));
        goals.push(descend_one(
            self.problem,
            &config,
            i,
            Others::Frozen,
            settings,
            &stop,
        ));
        let cost = self.tree.node(at).cost;
        let mut trial = config.clone();
        let mut ranked: Vec<(f64, Pose)> = goals
            .into_iter()
            .filter(|g| {
                planar_distance(g, &config[i]) > LENGTH_EPS && open_way(self, &config, i, g)
            })
            .map(|g| {
                trial[i] = g;
                (self.problem.objective.cost(&trial), g)
            })
            .filter(|(c, _)| *c < cost - GAIN_EPS)
            .collect();
        ranked.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        for (_, goal) in ranked.into_iter().take(ROUTES_TRIED) {
            if self.should_stop() {
                break;
            }
            if let Route::Reached(path) = self.route_object(at, i, &goal) {
                let next = self.add_path(at, path);
                return self.settle(next, i, &goal);
            }
        }
        at
    }

    /// Up to `k` poses where object `i` fits among the others in `config` with the descent's
    /// margin and which it has an open straight way to ([`open_way`]), nearest `alone` first:
    /// `alone` moved by the `spiral`'s offsets, at its orientation and (for shapes a quarter
    /// turn changes) a quarter turn from it.
    fn free_spots(
        &self,
        config: &[Pose],
        i: usize,
        alone: &Pose,
        spiral: &[(f64, f64)],
        k: usize,
    ) -> Vec<Pose> {
        let c = &self.problem.constraints;
        let turns: &[f64] = if c.shape(i).is_rotationally_symmetric() {
            &[0.0]
        } else {
            &[0.0, std::f64::consts::FRAC_PI_2]
        };
        let margin = self.options.descent.margin;
        let mut out = Vec::new();
        for (dx, dy) in spiral {
            for &turn in turns {
                let p = Pose::new(alone.x + dx, alone.y + dy, alone.theta + turn);
                if c.clear_by(i, &p, config, margin) && open_way(self, config, i, &p) {
                    out.push(p);
                    if out.len() >= k {
                        return out;
                    }
                }
            }
        }
        out
    }
}

/// True when no other object in `config` lies across object `i`'s straight way from where it
/// is to `goal` (the corridor of [`crate::constraints::Constraints::blocks_corridor`], as
/// ARRANGE's dependency order reads it). A goal behind the others is often reachable only
/// round them, if at all, and routing to it spends the tries an open goal would have used.
fn open_way(search: &Search, config: &[Pose], i: usize, goal: &Pose) -> bool {
    let c = &search.problem.constraints;
    (0..config.len()).all(|j| j == i || !c.blocks_corridor(i, &config[i], goal, j, &config[j], 0.0))
}

/// The grid offsets within [`SPOT_REACH`], nearest first.
fn spiral() -> Vec<(f64, f64)> {
    let n = (SPOT_REACH / SPOT_GRID) as i64;
    let mut out: Vec<(f64, f64)> = (-n..=n)
        .flat_map(|a| (-n..=n).map(move |b| (a as f64 * SPOT_GRID, b as f64 * SPOT_GRID)))
        .filter(|(x, y)| x.hypot(*y) <= SPOT_REACH)
        .collect();
    out.sort_by(|a, b| a.0.hypot(a.1).total_cmp(&b.0.hypot(b.1)));
    out
}

#[cfg(test)]
mod tests {
    use crate::metric::planar_distance;
    use crate::objective::TermKind;
    use crate::planner::direct_gd::{DescentSettings, Others, descend_one};
    use crate::planner::route::tests::disks;
    use crate::planner::search::Search;
    use crate::pose::Pose;
    use crate::table::Table;
    use crate::termination::Termination;
    use crate::{Options, Plan, Problem, Silent};
    use rand::SeedableRng;

    /// Disks (r = 5 cm) on a 1 × 1 table, drawn to its centre (Eq. 2).
    fn gathering(poses: Vec<Pose>) -> Problem {
        let table = Table {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 1.0,
        };
        disks(table, poses, vec![], TermKind::Distance)
    }

    #[test]
    fn alone_a_disk_descends_to_the_centre_and_among_others_against_them() {
        let p = gathering(vec![Pose::new(0.2, 0.5, 0.0), Pose::new(0.5, 0.5, 0.0)]);
        let settings = DescentSettings::default();
        let start = &p.start.poses;
        let alone = descend_one(&p, start, 0, Others::Absent, &settings, &|| false);
        assert!(planar_distance(&alone, &start[1]) < 0.01, "{alone:?}");
        let frozen = descend_one(&p, start, 0, Others::Frozen, &settings, &|| false);
        let gap = planar_distance(&frozen, &start[1]) - 0.1;
        assert!(frozen.x < 0.5, "stops on its own side: {frozen:?}");
        assert!(
            (settings.margin - 1e-6..settings.margin + 0.005).contains(&gap),
            "stops its margin from the other: {gap}"
        );
        let mut end = start.clone();
        end[0] = frozen;
        assert!(p.constraints.is_valid(&end));
    }

    #[test]
    fn a_free_spot_behind_another_object_is_not_offered() {
        // d1 sits on the centre, d0 comes from the left: the spots beside the centre on its
        // far side are free, but d1 lies across the straight way there.
        let p = gathering(vec![Pose::new(0.1, 0.5, 0.0), Pose::new(0.5, 0.5, 0.0)]);
        let options = Options::default();
        let termination = Termination::MaxNodes(100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let start = &p.start.poses;
        let centre = Pose::new(0.5, 0.5, 0.0);
        let spots = search.free_spots(start, 0, &centre, &super::spiral(), 8);
        assert_eq!(spots.len(), 8);
        for s in &spots {
            assert!(p.constraints.object_clear(0, s, start), "{s:?} overlaps");
            assert!(s.x < 0.58, "{s:?} lies behind d1");
            assert!(super::open_way(&search, start, 0, s));
        }
        let beyond = Pose::new(0.62, 0.5, 0.0);
        assert!(p.constraints.object_clear(0, &beyond, start));
        assert!(!super::open_way(&search, start, 0, &beyond));
    }

    #[test]
    fn the_innermost_goes_first_and_the_rest_gather_round_it() {
        // Four disks on a line through the centre, the third nearest it.
        let p = gathering(vec![
            Pose::new(0.1, 0.5, 0.0),
            Pose::new(0.25, 0.5, 0.0),
            Pose::new(0.6, 0.5, 0.0),
            Pose::new(0.85, 0.5, 0.0),
        ]);
        let options = Options::default();
        let termination = Termination::MaxNodes(100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        assert_eq!(
            search.pack_order(0)[0],
            2,
            "the disk nearest the centre first"
        );
        let end = search.pack(0);
        let plan = Plan::replay(&p, &search.tree.actions_to(end)).expect("valid pushes");
        let config = search.tree.config(end);
        let near = |q: &Pose| (q.x - 0.5).hypot(q.y - 0.5);
        assert!(near(&config[2]) < 0.01, "the first lands on the centre");
        // Packed: every disk within two diameters (and the margins) of the centre.
        for q in config {
            assert!(near(q) < 0.23, "{q:?} did not gather");
        }
        let start = p.objective.cost(&p.start.poses);
        assert!(plan.cost < 0.5 * start, "{start} -> {}", plan.cost);
    }
}
