//! TASK_SPACE_RRT (Fig. 4): one tree, grown from the start by pushes, biased toward the
//! objective's local minima by DIRECTGD and RRT-CONNECT, tracking the best node at all times.

use crate::plan::Plan;
use crate::planner::candidate::Candidate;
use crate::planner::direct_gd;
use crate::planner::restart;
use crate::planner::shortcut::shortcut;
use crate::planner::{Observer, Options, Stats};
use crate::pose::Pose;
use crate::problem::Problem;
use crate::termination::{Progress, StopReason, Termination};
use crate::tolerance::{COST_EPS, GAIN_EPS};
use crate::tree::{Action, Tree};
use rand::{Rng, RngCore};
use std::time::Instant;

/// Basin-hopping restarts, per object, before the first connect ([`restart::basin_hop`]).
const HOPS_PER_OBJECT: usize = 4;
/// The most of the time left to a deadline that basin hopping before the first connect may
/// take: on twelve objects the hops take most of a second, and the plan to the minimum they
/// find must still be connected and stream out within the budget.
const HOP_SHARE: f64 = 0.3;

/// How far DIRECTGD rounds that find nothing back off: after each round that neither lowers the
/// best node nor finds a better minimum, the tree grows twice as many nodes before the next,
/// up to this many times the options' period. In a trap, descent and connect push against the
/// same wall every round; the RRT's own samples are what find the way out, so they get the
/// time. A round that helps brings the period back.
const GD_BACKOFF: usize = 32;

/// Fewest tree nodes between two extractions of the best plan outside DIRECTGD rounds. An
/// extraction shortcuts the plan, whose work grows as the square of its pushes, so a deeper best
/// node waits longer: [`Search::extract_interval`].
const EXTRACT_EVERY: usize = 64;

/// Which DIRECTGD round: the one that opens the search, or a later one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Round {
    /// The first: the opening pushes ([`Search::open_round`]), then a descent from the root —
    /// basin hopped for a first plan — toward the minimum the tree then connects to.
    Opening,
    /// Every later one: a descent from the best node, a random node or a perturbed minimum.
    Later,
}

/// The state of one tree search.
pub(crate) struct Search<'a> {
    pub(crate) problem: &'a Problem,
    pub(crate) tree: Tree,
    pub(crate) options: &'a Options,
    termination: &'a Termination,
    observer: &'a dyn Observer,
    pub(crate) rng: &'a mut dyn RngCore,
    /// The greedy steps' buffer of rated pushes, kept so a step allocates nothing.
    pub(crate) candidates: Vec<Candidate>,
    /// The RRT extension's sample, kept so an extension allocates nothing.
    pub(crate) sample: Vec<Pose>,
    started: Instant,
    best: usize,
    stop: Option<StopReason>,
    pub(crate) gd_target: Option<Vec<Pose>>,
    pub(crate) gd_target_cost: f64,
    iterations: usize,
    last_emit: Option<Instant>,
    emitted_cost: f64,
    kept: Plan,
    dirty: bool,
    extracted_at: usize,
    last_progress: Instant,
    /// Iterations between DIRECTGD rounds now ([`GD_BACKOFF`]).
    gd_every: usize,
    /// The iteration of the next DIRECTGD round.
    next_gd: usize,
}

impl<'a> Search<'a> {
    /// A search rooted at the problem's start (which must be valid).
    pub(crate) fn new(
        problem: &'a Problem,
        options: &'a Options,
        termination: &'a Termination,
        rng: &'a mut dyn RngCore,
        observer: &'a dyn Observer,
    ) -> Self {
        let start = &problem.start.poses;
        let cost = problem.objective.cost(start);
        let metric = crate::metric::Metric::new(
            &problem.scene,
            options.position_weight,
            options.orientation_weight,
        );
        let now = Instant::now();
        let gd_target = problem.kept_target.as_ref().map(|k| k.poses.clone());
        let gd_target_cost = gd_target
            .as_deref()
            .map_or(f64::INFINITY, |t| problem.objective.cost(t));
        let mut tree = Tree::new(start, cost, metric);
        if let Some(t) = &gd_target {
            tree.focus(t);
        }
        Search {
            problem,
            tree,
            options,
            termination,
            observer,
            rng,
            candidates: Vec::new(),
            sample: Vec::new(),
            started: now,
            best: 0,
            stop: None,
            gd_target,
            gd_target_cost,
            iterations: 0,
            last_emit: None,
            emitted_cost: cost,
            kept: Plan::empty(problem),
            dirty: false,
            extracted_at: 0,
            last_progress: now,
            gd_every: options.gd_period.max(1),
            next_gd: 0,
        }
    }

    /// Grows the tree until the termination condition holds; returns why it stopped and the
    /// best plan (shortcut if enabled).
    pub(crate) fn run(&mut self) -> (StopReason, Plan) {
        if !self.should_stop() {
            self.iterate(Round::Opening);
        }
        while !self.should_stop() {
            self.iterate(Round::Later);
        }
        self.refresh_kept();
        self.last_emit = None;
        self.maybe_emit();
        (self.stop.unwrap_or(StopReason::Budget), self.kept.clone())
    }

    /// One iteration: a DIRECTGD round when one is due (always in the opening), then one RRT
    /// extension unless the termination holds by then.
    fn iterate(&mut self, round: Round) {
        if self.options.gradient_descent && self.iterations >= self.next_gd {
            self.paced_gd_round(round);
        }
        if self.should_stop() {
            return;
        }
        self.extend();
        self.iterations += 1;
        self.maybe_progress();
    }

    /// Extracts and shortcuts the best node's plan if the best changed, keeping the cheapest
    /// plan extracted so far (shortcutting may give back a hair of cost for many pushes, so a
    /// later node is not always a better plan). Called at points fixed by the search, never by
    /// the clock, so a node-capped run is reproducible.
    pub(crate) fn refresh_kept(&mut self) {
        self.refresh_kept_with(true);
    }

    /// [`Search::refresh_kept`], the best node's plan shortcut only if `shortcut_it` (and the
    /// options allow it).
    fn refresh_kept_with(&mut self, shortcut_it: bool) {
        if !self.dirty {
            return;
        }
        self.dirty = false;
        self.extracted_at = self.tree.len();
        let t = Instant::now();
        let plan = self.best_plan(shortcut_it && self.options.shortcut);
        if std::env::var_os("TS_DEBUG").is_some() {
            eprintln!(
                "extract {} pushes (from {}) in {:?}",
                plan.len(),
                self.tree.node(self.best).depth,
                t.elapsed()
            );
        }
        // A longer plan must pay for its extra pushes: each costs `push_penalty` of the gain
        // the plan makes over the start. A plan reaching the target is always taken.
        let gain = (self.tree.node(0).cost - plan.cost).max(0.0);
        let extra = plan.len().saturating_sub(self.kept.len()) as f64;
        let toll = self.options.push_penalty * gain * extra;
        let reaches_target = self
            .termination
            .target_cost()
            .is_some_and(|t| plan.cost <= t);
        let better = plan.cost < self.kept.cost - COST_EPS - toll
            || (reaches_target && plan.cost < self.kept.cost - COST_EPS)
            || (plan.cost <= self.kept.cost + COST_EPS && plan.len() < self.kept.len());
        if better {
            self.kept = plan;
        }
    }

    /// Nodes in the tree.
    pub(crate) fn nodes(&self) -> usize {
        self.tree.len()
    }

    /// True when the search finished its first round (the start's descent and one DIRECTGD
    /// round, or one extension without DIRECTGD) before it stopped.
    pub(crate) fn searched(&self) -> bool {
        self.iterations > 0
    }

    /// True once the termination condition holds (remembered). A target is met only by a
    /// plan that can be returned: when the best node reaches it, the plan is extracted first.
    pub(crate) fn should_stop(&mut self) -> bool {
        if self.stop.is_none() {
            let node_cost = self.tree.node(self.best).cost;
            if self
                .termination
                .target_cost()
                .is_some_and(|t| node_cost <= t)
            {
                self.refresh_kept();
            }
            self.stop = self.termination.check(&Progress {
                nodes: self.tree.len(),
                best_cost: node_cost,
                known_minimum: self.gd_target_cost,
            });
        }
        self.stop.is_some()
    }

    /// A DIRECTGD round, and when the next is due: the options' period after a round that
    /// lowered the best node or found a better minimum, else twice the last, up to
    /// [`GD_BACKOFF`] periods.
    fn paced_gd_round(&mut self, round: Round) {
        let (best, minimum) = (self.tree.node(self.best).cost, self.gd_target_cost);
        self.gd_round(round);
        let helped = self.tree.node(self.best).cost < best - GAIN_EPS
            || self.gd_target_cost < minimum - GAIN_EPS;
        let period = self.options.gd_period.max(1);
        self.gd_every = if helped {
            period
        } else {
            (self.gd_every * 2).min(period * GD_BACKOFF)
        };
        self.next_gd = self.iterations + self.gd_every;
    }

    /// One DIRECTGD round: descend from the root first, then from a perturbation of the best
    /// minimum so far (multi-start) or from a tree node (the best or a random one), keeping the
    /// best minimum as the target. When the target beats the tree's best, connect toward it —
    /// from the best node when the target is new, else now and then from a random node — and
    /// finish with cost-lowering pushes.
    fn gd_round(&mut self, round: Round) {
        if round == Round::Opening {
            self.open_round();
        }
        let leaf = self.gd_leaf(round);
        let restart =
            self.gd_target.is_some() && self.rng.random_bool(self.options.restart_probability);
        let seed = match &self.gd_target {
            Some(t) if restart => {
                restart::perturb(self.problem, t, self.options.descent.margin, self.rng)
            }
            _ => None,
        };
        let seed = seed.unwrap_or_else(|| self.tree.config(leaf).to_vec());
        let termination = self.termination;
        let mut found = direct_gd::descend(self.problem, &seed, &self.options.descent, &|| {
            termination.out_of_time()
        });
        if round == Round::Opening && self.problem.kept_target.is_none() {
            // A repair has its target; a first plan looks for a better minimum than the
            // nearest before it connects.
            if std::env::var_os("TS_DEBUG").is_some() {
                eprintln!("descent at {:?}", self.started.elapsed());
            }
            found = self.hop_before_connect(found);
            if std::env::var_os("TS_DEBUG").is_some() {
                eprintln!("hopped at {:?}", self.started.elapsed());
            }
        }
        // The same minimum, in the orientations and object assignment nearest the start: the
        // RRT's samples and connects head for it, and a box turned half a turn from where it
        // started is the same footprint but many pushes away.
        let stop = || termination.out_of_time();
        let found = restart::assign(self.problem, &self.problem.start.poses, &found, &stop);
        let found_cost = self.problem.objective.cost(&found);
        let new_target = found_cost < self.gd_target_cost - self.switch_margin();
        if new_target {
            self.tree.focus(&found);
            self.gd_target = Some(found);
            self.gd_target_cost = found_cost;
        }
        if self.gd_target_cost >= self.tree.node(self.best).cost - GAIN_EPS {
            return;
        }
        let from = if new_target {
            // From the start: a plan straight to the new minimum, not through the wanderings
            // that reached the old best.
            0
        } else if self.rng.random_bool(0.25) {
            self.rng.random_range(0..self.tree.len())
        } else {
            return;
        };
        let target = self.gd_target.as_deref().expect("set above");
        let target = restart::assign(self.problem, self.tree.config(from), target, &stop);
        let reached = self.connect(from, &target);
        if std::env::var_os("TS_DEBUG").is_some() {
            eprintln!(
                "connected from {from} at {:?} cost {}",
                self.started.elapsed(),
                self.tree.node(reached).cost
            );
        }
        self.descend_with_pushes(reached);
        self.refresh_kept();
    }

    /// The first round's opening: a replan's repair toward its kept target, the greedy
    /// cost-lowering pushes from the start and, for a first plan, PACK — each plan streamed out
    /// as soon as it is kept.
    fn open_round(&mut self) {
        // A replan first repairs toward the target it was given.
        self.repair();
        // First, the pushes that lower the cost most, greedily from the start: cheap, and
        // for objectives that gather objects it packs them as gravity would, a bar the
        // descent's minimum must then beat.
        self.descend_with_pushes(0);
        if std::env::var_os("TS_DEBUG").is_some() {
            eprintln!("descended at {:?}", self.started.elapsed());
        }
        self.refresh_kept();
        // The greedy plan goes out now, before the packing and basin hopping below.
        self.maybe_emit();
        if self.problem.kept_target.is_none() {
            // Then the same one object at a time, inside out, routed round the others.
            // Its plan is kept as grown: its routes are direct already, and shortcutting
            // hundreds of pushes would take the time the basin hopping needs.
            self.pack(0);
            if std::env::var_os("TS_DEBUG").is_some() {
                eprintln!("packed at {:?}", self.started.elapsed());
            }
            self.refresh_kept_with(false);
            self.maybe_emit();
        }
    }

    /// Basin hopping from the minimum `found` before the first connect
    /// ([`restart::basin_hop`], [`HOPS_PER_OBJECT`] hops per object), for at most
    /// [`HOP_SHARE`] of the time left to the deadline; without a deadline (a node-capped run)
    /// all the hops run, so the run stays reproducible.
    fn hop_before_connect(&mut self, found: Vec<Pose>) -> Vec<Pose> {
        let termination = self.termination;
        let hops = HOPS_PER_OBJECT * self.problem.objects();
        let now = Instant::now();
        let until = termination
            .deadline()
            .map(|d| now + d.saturating_duration_since(now).mul_f64(HOP_SHARE));
        restart::basin_hop(
            self.problem,
            found,
            hops,
            &self.options.descent,
            self.rng,
            &|| termination.out_of_time() || until.is_some_and(|u| Instant::now() >= u),
        )
    }

    /// The tree node a descent starts from when it does not restart: the root in the opening,
    /// then the best node or a random one.
    fn gd_leaf(&mut self, round: Round) -> usize {
        if round == Round::Opening {
            0
        } else if self.rng.random_bool(0.5) {
            self.best
        } else {
            self.rng.random_range(0..self.tree.len())
        }
    }

    /// Adds the push `action` from node `at`, ending at `to` — which the caller has checked
    /// valid along its motion — and tracks the best node; returns the new node.
    pub(crate) fn add_push(&mut self, at: usize, action: Action, to: Pose) -> usize {
        let objective = &self.problem.objective;
        let id = self.tree.add_child(at, action, to, |c| objective.cost(c));
        if self.tree.node(id).cost < self.tree.node(self.best).cost {
            self.best = id;
            self.dirty = true;
        }
        id
    }

    /// A configuration drawn uniformly into `config`, replacing what it held: each object
    /// somewhere its bounding disk fits on the table, at any orientation
    /// ([`restart::random_pose`] of each in turn).
    pub(crate) fn draw_configuration(&mut self, config: &mut Vec<Pose>) {
        let problem = self.problem;
        config.clear();
        config.extend(
            (0..problem.objects()).map(|i| restart::random_pose(problem, i, &mut *self.rng)),
        );
    }

    /// True when a deadline passed or the stop flag is set (not a node cap or target).
    pub(crate) fn out_of_time(&self) -> bool {
        self.termination.out_of_time()
    }

    /// Makes `node` the best node, the one extracted as the plan, if it is no costlier than
    /// the best by more than `slack` (a shorter plan to the same target).
    pub(crate) fn prefer(&mut self, node: usize, slack: f64) {
        if node != self.best && self.tree.node(node).cost <= self.tree.node(self.best).cost + slack
        {
            self.best = node;
            self.dirty = true;
        }
    }

    /// The best node's plan, shortcut if enabled — unless shortcutting gives back the cost
    /// that reached the target, when the plan as grown is returned.
    fn best_plan(&self, shortcut_it: bool) -> Plan {
        let actions = self.tree.actions_to(self.best);
        let plan = Plan::replay(self.problem, &actions).expect("every tree edge was validated");
        if !shortcut_it {
            return plan;
        }
        let short = shortcut(
            self.problem,
            plan.clone(),
            self.options.min_fraction,
            &|| self.termination.out_of_time(),
        );
        let meets = |p: &Plan| self.termination.target_cost().is_some_and(|t| p.cost <= t);
        if meets(&plan) && !meets(&short) {
            plan
        } else {
            short
        }
    }

    fn stats(&self) -> Stats {
        Stats {
            nodes: self.tree.len(),
            // The cost of a plan that exists (reported or kept), never of a node whose plan
            // has not been extracted: the final plan is never costlier than a reported best.
            best_cost: self.emitted_cost.min(self.kept.cost),
            elapsed: self.started.elapsed(),
        }
    }

    /// Reports the kept plan if it beats the last one reported and the throttle allows.
    fn maybe_emit(&mut self) {
        let due = self
            .last_emit
            .is_none_or(|t| t.elapsed() >= self.options.improve_interval);
        if !(due && self.kept.cost < self.emitted_cost - COST_EPS) {
            return;
        }
        self.last_emit = Some(Instant::now());
        self.emitted_cost = self.kept.cost;
        self.observer.improved(&self.kept, &self.stats());
    }

    /// Nodes between extractions: [`EXTRACT_EVERY`], or depth²/8 for a best node `depth` pushes
    /// deep, so shortcutting a long plan stays a small share of the tree's work (a count of
    /// nodes, not a clock, so a node-capped run stays reproducible).
    fn extract_interval(&self) -> usize {
        let depth = self.tree.node(self.best).depth as usize;
        EXTRACT_EVERY.max(depth * depth / 8)
    }

    fn maybe_progress(&mut self) {
        if self.tree.len() >= self.extracted_at + self.extract_interval() {
            self.refresh_kept();
        }
        self.maybe_emit();
        if self.last_progress.elapsed() >= self.options.progress_interval {
            self.last_progress = Instant::now();
            self.observer.progress(&self.stats());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::route::tests::problem;
    use crate::{Options, Silent, Stats};
    use rand::SeedableRng;
    use std::f64::consts::PI;
    use std::sync::Mutex;

    /// Every improvement a search reports.
    #[derive(Default)]
    struct Recorder(Mutex<Vec<f64>>);

    impl Observer for Recorder {
        fn improved(&self, plan: &Plan, _: &Stats) {
            self.0.lock().unwrap().push(plan.cost);
        }
        fn progress(&self, _: &Stats) {}
    }

    /// Two disks side by side, to be spread apart.
    fn side_by_side() -> Problem {
        problem(
            vec![Pose::new(0.45, 0.3, 0.0), Pose::new(0.56, 0.3, 0.0)],
            false,
        )
    }

    fn run(
        p: &Problem,
        termination: &Termination,
        observer: &dyn Observer,
    ) -> (StopReason, Plan, usize) {
        let options = Options::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut search = Search::new(p, &options, termination, &mut rng, observer);
        let (reason, plan) = search.run();
        (reason, plan, search.nodes())
    }

    #[test]
    fn a_node_cap_stops_it_with_a_valid_plan_no_costlier_than_any_reported() {
        let p = side_by_side();
        let recorder = Recorder::default();
        let (reason, plan, nodes) = run(&p, &Termination::MaxNodes(300), &recorder);
        assert_eq!(reason, StopReason::MaxNodes);
        assert!(nodes >= 300, "{nodes} nodes");
        let replayed = Plan::replay(&p, &plan.actions()).expect("every push valid");
        assert_eq!(replayed.cost, plan.cost);
        let start = p.objective.cost(&p.start.poses);
        assert!(plan.cost < start, "{} from {start}", plan.cost);
        let reported = recorder.0.lock().unwrap();
        assert!(!reported.is_empty(), "the anytime stream reported a plan");
        assert!(
            reported.windows(2).all(|w| w[1] < w[0]),
            "each report improves: {reported:?}"
        );
        assert!(reported.iter().all(|&c| plan.cost <= c + 1e-12));
    }

    #[test]
    fn directgd_rounds_that_find_nothing_back_off_to_the_cap() {
        let p = side_by_side();
        let options = Options::default();
        let termination = Termination::MaxNodes(1_000_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let (period, cap) = (options.gd_period, options.gd_period * GD_BACKOFF);
        search.paced_gd_round(Round::Opening);
        assert_eq!(
            search.gd_every, period,
            "the first round lowers the best node"
        );
        let mut capped = false;
        for _ in 0..40 {
            let before = search.gd_every;
            search.iterations = search.next_gd;
            search.paced_gd_round(Round::Later);
            let now = search.gd_every;
            assert!(
                now == period || now == (2 * before).min(cap),
                "{before} then {now}"
            );
            assert_eq!(search.next_gd, search.iterations + now);
            capped |= now == cap;
        }
        assert!(
            capped,
            "two disks spread apart leave nothing for later rounds to find"
        );
    }

    #[test]
    fn a_target_cost_ends_it_as_soon_as_a_plan_meets_it() {
        let p = side_by_side();
        let (_, capped, capped_nodes) = run(&p, &Termination::MaxNodes(2000), &Silent);
        let start = p.objective.cost(&p.start.poses);
        let target = start - 0.5 * (start - capped.cost);
        let t = Termination::TargetCost(target).or(Termination::MaxNodes(2000));
        let (reason, plan, nodes) = run(&p, &t, &Silent);
        assert_eq!(reason, StopReason::TargetCost);
        assert!(plan.cost <= target, "{} > {target}", plan.cost);
        assert!(nodes < capped_nodes, "{nodes} of {capped_nodes} nodes");
    }

    #[test]
    fn random_configurations_keep_every_bounding_disk_on_the_table() {
        let p = side_by_side();
        let options = Options::default();
        let termination = Termination::MaxNodes(1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut search = Search::new(&p, &options, &termination, &mut rng, &Silent);
        let t = p.scene.table;
        for _ in 0..500 {
            let mut config = Vec::new();
            search.draw_configuration(&mut config);
            for (o, pose) in p.scene.objects.iter().zip(config) {
                let r = o.shape.bounding_radius();
                assert!((t.x_min + r..=t.x_max - r).contains(&pose.x), "{pose:?}");
                assert!((t.y_min + r..=t.y_max - r).contains(&pose.y), "{pose:?}");
                assert!((-PI..PI).contains(&pose.theta));
            }
        }
    }
}
