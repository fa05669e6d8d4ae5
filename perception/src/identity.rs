//! Identity across frames: which region is which known object. Each object is matched to a
//! region of its own class, so that the sum of the distances from the objects' last-seen poses
//! is least (Hungarian method), never farther than an object can have moved since.

/// The assignment of rows (objects) to columns (regions) of least total cost, most pairs
/// first; `None` marks a pair that may not be matched. Each row gets at most one column and
/// each column at most one row. Only the rows and columns with some allowed pair take part,
/// so a picture full of far-away regions costs nothing.
pub(crate) fn assign(cost: &[Vec<Option<f64>>], columns: usize) -> Vec<Option<usize>> {
    let allowed = |i: usize, j: usize| {
        cost.get(i)
            .and_then(|r| r.get(j).copied().flatten())
            .filter(|c| c.is_finite() && *c >= 0.0)
    };
    let rows: Vec<usize> = (0..cost.len())
        .filter(|&i| (0..columns).any(|j| allowed(i, j).is_some()))
        .collect();
    let cols: Vec<usize> = (0..columns)
        .filter(|&j| rows.iter().any(|&i| allowed(i, j).is_some()))
        .collect();
    let mut out = vec![None; cost.len()];
    let n = rows.len().max(cols.len());
    if n == 0 {
        return out;
    }
    // A cost so large that any assignment using it loses to any one that does not.
    let total: f64 = rows
        .iter()
        .flat_map(|&i| cols.iter().filter_map(move |&j| allowed(i, j)))
        .sum();
    let forbidden = 2.0 * total + 1.0;
    let at = |a: usize, b: usize| match (rows.get(a), cols.get(b)) {
        (Some(&i), Some(&j)) => allowed(i, j).unwrap_or(forbidden),
        _ => forbidden,
    };
    let matched = hungarian(n, at);
    for (a, &i) in rows.iter().enumerate() {
        if let Some(&j) = cols.get(matched[a]) {
            out[i] = allowed(i, j).map(|_| j);
        }
    }
    out
}

/// The Hungarian method (Kuhn–Munkres with potentials, O(n³)) on an `n` × `n` cost: the
/// column matched to each row.
fn hungarian(n: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<usize> {
    // 1-based, with row 0 / column 0 as the sentinel.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut row_of = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        let mut min_to = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=n {
                if used[j] {
                    continue;
                }
                let c = cost(i0 - 1, j - 1) - u[i0] - v[j];
                if c < min_to[j] {
                    min_to[j] = c;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col_of = vec![0usize; n];
    for j in 1..=n {
        if row_of[j] > 0 {
            col_of[row_of[j] - 1] = j - 1;
        }
    }
    col_of
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_least_total_distance_wins_over_the_nearest_first() {
        // Priors at 0 and 1; regions at 0.6 and 1.5. Nearest-first would give B the 0.6.
        let d = |a: f64, b: f64| Some((a - b).abs());
        let cost = vec![
            vec![d(0.0, 0.6), d(0.0, 1.5)],
            vec![d(1.0, 0.6), d(1.0, 1.5)],
        ];
        assert_eq!(assign(&cost, 2), vec![Some(0), Some(1)]);
    }

    #[test]
    fn forbidden_pairs_stay_unmatched() {
        let cost = vec![
            vec![None, Some(0.2)],
            vec![None, Some(0.1)],
            vec![None, None],
        ];
        assert_eq!(assign(&cost, 2), vec![None, Some(1), None]);
        assert_eq!(assign(&[], 3), Vec::<Option<usize>>::new());
        assert_eq!(assign(&[vec![]], 0), vec![None]);
    }

    #[test]
    fn more_regions_than_objects() {
        let cost = vec![vec![Some(0.5), Some(0.1), Some(0.3)]];
        assert_eq!(assign(&cost, 3), vec![Some(1)]);
    }
}
