//! Exact nearest-neighbour search under any metric, without quadratic scans.
//!
//! A one-level GNAT (geometric near-neighbour access tree): about √n pivots, each holding the
//! members nearest to it and the radius that bounds them. A query measures the pivots, then
//! visits clusters in order of the triangle-inequality bound `ρ(q, pivot) − radius`, stopping
//! once the bound exceeds the best found. It needs only a metric, so wrapped angles and
//! weighted sums (Eq. 11) work as they are, in any number of dimensions.

/// The index: ids of points, with distances supplied by the caller.
#[derive(Clone, Debug, Default)]
pub struct NearestIndex {
    clusters: Vec<Cluster>,
    len: usize,
}

#[derive(Clone, Debug)]
struct Cluster {
    pivot: usize,
    members: Vec<usize>,
    radius: f64,
}

impl NearestIndex {
    /// An empty index.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds point `id`; `dist(k)` must give the distance from point `k` to it.
    pub fn insert(&mut self, id: usize, dist: impl Fn(usize) -> f64) {
        self.len += 1;
        let wanted = (self.len as f64).sqrt().ceil() as usize;
        let nearest = self
            .clusters
            .iter()
            .enumerate()
            .map(|(c, cl)| (c, dist(cl.pivot)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            Some((c, d))
                if self.clusters.len() >= wanted && self.clusters[c].members.len() < 2 * wanted =>
            {
                let cl = &mut self.clusters[c];
                cl.members.push(id);
                cl.radius = cl.radius.max(d);
            }
            _ => self.clusters.push(Cluster {
                pivot: id,
                members: vec![id],
                radius: 0.0,
            }),
        }
    }

    /// The nearest point and its distance; `dist(k)` gives the distance from point `k` to the
    /// query. `None` when empty.
    pub fn nearest(&self, dist: impl Fn(usize) -> f64) -> Option<(usize, f64)> {
        let mut order: Vec<(f64, f64, usize)> = self
            .clusters
            .iter()
            .enumerate()
            .map(|(c, cl)| {
                let d = dist(cl.pivot);
                (d - cl.radius, d, c)
            })
            .collect();
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<(usize, f64)> = None;
        for (bound, d_pivot, c) in order {
            if best.is_some_and(|(_, b)| bound >= b) {
                break;
            }
            let cl = &self.clusters[c];
            if best.is_none_or(|(_, b)| d_pivot < b) {
                best = Some((cl.pivot, d_pivot));
            }
            for &m in &cl.members[1..] {
                let d = dist(m);
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((m, d));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn agrees_with_a_linear_scan() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let pts: Vec<[f64; 5]> = (0..3000)
            .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
            .collect();
        let d =
            |a: &[f64; 5], b: &[f64; 5]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>();
        let mut index = NearestIndex::new();
        for (i, p) in pts.iter().enumerate() {
            index.insert(i, |k| d(&pts[k], p));
        }
        assert_eq!(index.len(), 3000);
        for _ in 0..200 {
            let q: [f64; 5] = std::array::from_fn(|_| rng.random::<f64>());
            let (got, dist) = index.nearest(|k| d(&pts[k], &q)).unwrap();
            let want = (0..pts.len())
                .min_by(|&a, &b| d(&pts[a], &q).total_cmp(&d(&pts[b], &q)))
                .unwrap();
            assert!(
                (dist - d(&pts[want], &q)).abs() < 1e-12,
                "got {got}, want {want}"
            );
        }
    }

    #[test]
    fn empty_index_has_no_nearest() {
        assert!(NearestIndex::new().nearest(|_| 0.0).is_none());
    }
}
