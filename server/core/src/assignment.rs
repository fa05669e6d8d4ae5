//! The assignment problem: n objects to n target slots at the least total cost — Kuhn–Munkres
//! in its O(n³) shortest-augmenting-path form with potentials (Jonker–Volgenant). ARRANGE's
//! targets use it to give interchangeable objects (same class, shape and terms) the slots they
//! reach in the fewest pushes, where swapping pairs one at a time stops at a local optimum.

/// The slot of each object in a least-cost assignment of the square matrix `cost`
/// (`cost[object][slot]`); non-finite entries count as a very large cost. A permutation of
/// `0..n`.
pub fn assign(cost: &[Vec<f64>]) -> Vec<usize> {
    assign_until(cost, &|| false).expect("never stopped")
}

/// [`assign`], or `None` when `stop()` turns true first (checked once per object: each
/// augmenting path costs O(n²), so a 500-object solve stops within a millisecond or so).
pub fn assign_until(cost: &[Vec<f64>], stop: &dyn Fn() -> bool) -> Option<Vec<usize>> {
    let n = cost.len();
    let at = |i: usize, j: usize| {
        let c = cost[i][j];
        if c.is_finite() { c } else { 1e12 }
    };
    // Index 0 is the free sentinel: slot[j] is the object (1-based) in slot j (1-based).
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let mut slot = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        if stop() {
            return None;
        }
        slot[0] = i;
        let mut j0 = 0;
        let mut least = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = slot[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=n {
                if used[j] {
                    continue;
                }
                let reduced = at(i0 - 1, j - 1) - u[i0] - v[j];
                if reduced < least[j] {
                    least[j] = reduced;
                    way[j] = j0;
                }
                if least[j] < delta {
                    delta = least[j];
                    j1 = j;
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[slot[j]] += delta;
                    v[j] -= delta;
                } else {
                    least[j] -= delta;
                }
            }
            j0 = j1;
            if slot[j0] == 0 {
                break;
            }
        }
        // Augment along the alternating path back to the sentinel.
        while j0 != 0 {
            let j1 = way[j0];
            slot[j0] = slot[j1];
            j0 = j1;
        }
    }
    let mut out = vec![0; n];
    for j in 1..=n {
        out[slot[j] - 1] = j - 1;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn total(cost: &[Vec<f64>], a: &[usize]) -> f64 {
        a.iter().enumerate().map(|(i, &j)| cost[i][j]).sum()
    }

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for k in 0..n {
                let mut q = p.clone();
                q.insert(k, n - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn a_greedy_choice_is_not_the_optimum() {
        // Greedy takes 1 for object 0 and must then pay 100; the optimum pays 2 + 3.
        let cost = vec![vec![1.0, 2.0], vec![3.0, 100.0]];
        assert_eq!(assign(&cost), vec![1, 0]);
    }

    #[test]
    fn matches_brute_force_on_random_matrices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in 1..=6 {
            let all = permutations(n);
            for _ in 0..20 {
                let cost: Vec<Vec<f64>> = (0..n)
                    .map(|_| (0..n).map(|_| rng.random_range(0.0..10.0)).collect())
                    .collect();
                let a = assign(&cost);
                let mut sorted = a.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
                let best = all
                    .iter()
                    .map(|p| total(&cost, p))
                    .fold(f64::INFINITY, f64::min);
                assert!((total(&cost, &a) - best).abs() < 1e-9, "n = {n}");
            }
        }
    }

    #[test]
    fn non_finite_costs_are_avoided_not_fatal() {
        let cost = vec![vec![f64::INFINITY, 1.0], vec![2.0, f64::NAN]];
        assert_eq!(assign(&cost), vec![1, 0]);
        assert!(assign(&[]).is_empty());
    }
}
