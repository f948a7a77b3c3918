//! Optimal assignment (Hungarian / Kuhn–Munkres, O(n²·m)) on rectangular cost matrices, with a gate.
//!
//! A pair is *admissible* iff its cost is finite and `cost <= gate`. Inadmissible pairs get a cost
//! larger than any sum of admissible costs, so the solver first maximises the number of admissible
//! pairs and then minimises their total cost; inadmissible pairs it had to use are dropped from the
//! result. Non-finite costs (∞, NaN) are simply inadmissible, so callers can gate per pair by
//! writing `f64::INFINITY`.
//!
//! The solver is the shortest-augmenting-path form with row/column potentials (one Dijkstra-like
//! pass per row of the smaller side). [`Hungarian`] keeps its buffers between calls, so a tracker
//! solving one problem per frame does not allocate once the buffers have grown.

/// Errors of [`assign`] / [`Hungarian::solve`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssignError {
    /// The slice does not hold `rows × cols` costs.
    #[error("cost matrix holds {len} values, expected rows × cols = {rows} × {cols}")]
    Shape { rows: usize, cols: usize, len: usize },
    /// Admissible costs so large that the "gated" sentinel would overflow f64.
    #[error("cost magnitude {max_abs} too large for the gated-pair sentinel")]
    CostTooLarge { max_abs: f64 },
}

/// Result of an assignment: matched `(row, col)` pairs sorted by row, and what is left over.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Assignment {
    pub pairs: Vec<(usize, usize)>,
    pub unassigned_rows: Vec<usize>,
    pub unassigned_cols: Vec<usize>,
}

impl Assignment {
    /// Sum of the costs of the matched pairs in the row-major `costs` with `cols` columns.
    pub fn total_cost(&self, costs: &[f64], cols: usize) -> f64 {
        self.pairs.iter().map(|&(r, c)| costs[r * cols + c]).sum()
    }

    fn clear(&mut self) {
        self.pairs.clear();
        self.unassigned_rows.clear();
        self.unassigned_cols.clear();
    }
}

/// Reusable Hungarian solver (owns its work buffers).
#[derive(Debug, Clone, Default)]
pub struct Hungarian {
    work: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    p: Vec<usize>,
    way: Vec<usize>,
    minv: Vec<f64>,
    used: Vec<bool>,
    row_used: Vec<bool>,
    col_used: Vec<bool>,
}

fn admissible(c: f64, gate: f64) -> bool {
    c.is_finite() && c <= gate
}

impl Hungarian {
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves the gated assignment for the row-major `rows × cols` matrix `costs` into `out`.
    pub fn solve(
        &mut self,
        costs: &[f64],
        rows: usize,
        cols: usize,
        gate: f64,
        out: &mut Assignment,
    ) -> Result<(), AssignError> {
        out.clear();
        if costs.len() != rows * cols {
            return Err(AssignError::Shape { rows, cols, len: costs.len() });
        }
        // The solver wants n ≤ m; transpose into `work` when there are more rows than columns.
        let transposed = rows > cols;
        let (n, m) = if transposed { (cols, rows) } else { (rows, cols) };
        let max_abs = costs
            .iter()
            .filter(|&&c| admissible(c, gate))
            .fold(0.0f64, |a, &c| a.max(c.abs()));
        // Any swap of one admissible pair for a gated one changes the finite part by less than
        // n·2·max_abs, so this sentinel makes cardinality dominate.
        let big = 2.0 * (n as f64 + 1.0) * (max_abs + 1.0);
        if !big.is_finite() {
            return Err(AssignError::CostTooLarge { max_abs });
        }
        self.work.clear();
        self.work.resize(n * m, 0.0);
        for r in 0..rows {
            for c in 0..cols {
                let x = costs[r * cols + c];
                let w = if admissible(x, gate) { x } else { big };
                let (i, j) = if transposed { (c, r) } else { (r, c) };
                self.work[i * m + j] = w;
            }
        }
        self.run(n, m);

        self.row_used.clear();
        self.row_used.resize(rows, false);
        self.col_used.clear();
        self.col_used.resize(cols, false);
        for j in 1..=m {
            let i = self.p[j];
            if i == 0 {
                continue;
            }
            let (r, c) = if transposed { (j - 1, i - 1) } else { (i - 1, j - 1) };
            if admissible(costs[r * cols + c], gate) {
                out.pairs.push((r, c));
                self.row_used[r] = true;
                self.col_used[c] = true;
            }
        }
        out.pairs.sort_unstable();
        out.unassigned_rows.extend((0..rows).filter(|&r| !self.row_used[r]));
        out.unassigned_cols.extend((0..cols).filter(|&c| !self.col_used[c]));
        Ok(())
    }

    /// Core O(n²·m) solver on `work` (n × m, n ≤ m, all finite); leaves `p[j]` = 1-based row of
    /// column j (0 = free).
    fn run(&mut self, n: usize, m: usize) {
        let inf = f64::INFINITY;
        self.u.clear();
        self.u.resize(n + 1, 0.0);
        self.v.clear();
        self.v.resize(m + 1, 0.0);
        self.p.clear();
        self.p.resize(m + 1, 0);
        self.way.clear();
        self.way.resize(m + 1, 0);
        for i in 1..=n {
            self.p[0] = i;
            let mut j0 = 0usize;
            self.minv.clear();
            self.minv.resize(m + 1, inf);
            self.used.clear();
            self.used.resize(m + 1, false);
            loop {
                self.used[j0] = true;
                let i0 = self.p[j0];
                let mut delta = inf;
                let mut j1 = 0usize;
                let row = &self.work[(i0 - 1) * m..i0 * m];
                for j in 1..=m {
                    if !self.used[j] {
                        let cur = row[j - 1] - self.u[i0] - self.v[j];
                        if cur < self.minv[j] {
                            self.minv[j] = cur;
                            self.way[j] = j0;
                        }
                        if self.minv[j] < delta {
                            delta = self.minv[j];
                            j1 = j;
                        }
                    }
                }
                if j1 == 0 {
                    // Only reachable with non-finite work values, which `solve` never writes.
                    return;
                }
                for j in 0..=m {
                    if self.used[j] {
                        self.u[self.p[j]] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.minv[j] -= delta;
                    }
                }
                j0 = j1;
                if self.p[j0] == 0 {
                    break;
                }
            }
            loop {
                let j1 = self.way[j0];
                self.p[j0] = self.p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
    }
}

/// One-shot gated assignment (allocates a solver; use [`Hungarian`] in loops).
pub fn assign(costs: &[f64], rows: usize, cols: usize, gate: f64) -> Result<Assignment, AssignError> {
    let mut out = Assignment::default();
    Hungarian::new().solve(costs, rows, cols, gate, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn hand_worked_3x3() {
        // Of the 6 permutations the costs are 6, 11, 5, 9, 7, 6: (0,1),(1,0),(2,2) = 1+2+2 = 5.
        let c = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let a = assign(&c, 3, 3, f64::INFINITY).unwrap();
        assert_eq!(a.pairs, vec![(0, 1), (1, 0), (2, 2)]);
        assert_eq!(a.total_cost(&c, 3), 5.0);
        assert!(a.unassigned_rows.is_empty() && a.unassigned_cols.is_empty());
    }

    // r2 wants c2 (1) and r1's cheapest is also c2 (3): giving c2 to r1 forces r2 to c0 (5), total
    // 2+3+5 = 10; giving it to r2 leaves r1 c0 (6), total 2+6+1 = 9, the optimum. Column 3 is spare.
    const C3X4: [f64; 12] = [9.0, 2.0, 7.0, 8.0, 6.0, 4.0, 3.0, 7.0, 5.0, 8.0, 1.0, 8.0];

    #[test]
    fn hand_worked_3x4_and_its_transpose() {
        let a = assign(&C3X4, 3, 4, f64::INFINITY).unwrap();
        assert_eq!(a.pairs, vec![(0, 1), (1, 0), (2, 2)]);
        assert_eq!(a.unassigned_cols, vec![3]);
        let mut t = [0.0; 12];
        for r in 0..3 {
            for c in 0..4 {
                t[c * 3 + r] = C3X4[r * 4 + c];
            }
        }
        let b = assign(&t, 4, 3, f64::INFINITY).unwrap();
        assert_eq!(b.pairs, vec![(0, 1), (1, 0), (2, 2)]);
        assert_eq!(b.unassigned_rows, vec![3]);
    }

    #[test]
    fn gate_prefers_more_admissible_pairs_and_drops_gated_ones() {
        // With gate 5: admissible are (0,1)=2, (1,2)=3, (2,0)=5, (2,2)=1, (1,1)=4.
        // Three admissible pairs exist: (0,1),(1,2),(2,0) = 10 — beats the cheaper pair set
        // {(0,1),(2,2)} = 3 because cardinality comes first.
        let a = assign(&C3X4, 3, 4, 5.0).unwrap();
        assert_eq!(a.pairs, vec![(0, 1), (1, 2), (2, 0)]);
        // Gate 2: only (0,1)=2 and (2,2)=1 survive; row 1 is unassigned.
        let b = assign(&C3X4, 3, 4, 2.0).unwrap();
        assert_eq!(b.pairs, vec![(0, 1), (2, 2)]);
        assert_eq!(b.unassigned_rows, vec![1]);
        assert_eq!(b.unassigned_cols, vec![0, 3]);
    }

    #[test]
    fn degenerate_cases() {
        let e = assign(&[], 0, 0, 1.0).unwrap();
        assert_eq!(e, Assignment::default());
        let r = assign(&[], 3, 0, 1.0).unwrap();
        assert_eq!(r.unassigned_rows, vec![0, 1, 2]);
        let c = assign(&[], 0, 2, 1.0).unwrap();
        assert_eq!(c.unassigned_cols, vec![0, 1]);
        let one = assign(&[7.0], 1, 1, 10.0).unwrap();
        assert_eq!(one.pairs, vec![(0, 0)]);
        let gated = assign(&[7.0], 1, 1, 6.0).unwrap();
        assert!(gated.pairs.is_empty());
        assert_eq!((gated.unassigned_rows, gated.unassigned_cols), (vec![0], vec![0]));
        let all = assign(&[f64::INFINITY, f64::NAN, 9.0, 9.0], 2, 2, 1.0).unwrap();
        assert!(all.pairs.is_empty());
        assert_eq!(all.unassigned_rows, vec![0, 1]);
        assert!(matches!(assign(&[1.0; 5], 2, 3, 1.0), Err(AssignError::Shape { .. })));
        assert!(matches!(assign(&[1e308], 1, 1, f64::INFINITY), Err(AssignError::CostTooLarge { .. })));
    }

    /// Best (admissible count, total admissible cost) over every injection of the smaller side.
    fn brute(c: &[f64], rows: usize, cols: usize, gate: f64) -> (usize, f64) {
        #[allow(clippy::too_many_arguments)]
        fn rec(
            c: &[f64],
            rows: usize,
            cols: usize,
            gate: f64,
            r: usize,
            used: &mut Vec<bool>,
            acc: (usize, f64),
            best: &mut (usize, f64),
        ) {
            if r == rows {
                if acc.0 > best.0 || (acc.0 == best.0 && acc.1 < best.1) {
                    *best = acc;
                }
                return;
            }
            // Leaving a row out is allowed (needed when rows > cols, harmless otherwise).
            rec(c, rows, cols, gate, r + 1, used, acc, best);
            for j in 0..cols {
                if !used[j] {
                    used[j] = true;
                    let x = c[r * cols + j];
                    let next = if admissible(x, gate) { (acc.0 + 1, acc.1 + x) } else { acc };
                    rec(c, rows, cols, gate, r + 1, used, next, best);
                    used[j] = false;
                }
            }
        }
        let mut best = (0, 0.0);
        rec(c, rows, cols, gate, 0, &mut vec![false; cols], (0, 0.0), &mut best);
        best
    }

    #[test]
    fn matches_brute_force_on_random_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut h = Hungarian::new();
        let mut out = Assignment::default();
        for case in 0..400 {
            let rows = rng.gen_range(0..=6);
            let cols = rng.gen_range(0..=6);
            let c: Vec<f64> = (0..rows * cols)
                .map(|_| if rng.gen_bool(0.3) { rng.gen_range(0..5) as f64 } else { rng.gen_range(0.0..10.0) })
                .collect();
            let gate = if case % 3 == 0 { f64::INFINITY } else { rng.gen_range(1.0..10.0) };
            h.solve(&c, rows, cols, gate, &mut out).unwrap();
            let (n, cost) = brute(&c, rows, cols, gate);
            assert_eq!(out.pairs.len(), n, "case {case}: {rows}x{cols} gate {gate}");
            assert!((out.total_cost(&c, cols) - cost).abs() < 1e-9, "case {case}");
            // Result is consistent: every row/col appears exactly once in pairs or leftovers.
            assert_eq!(out.pairs.len() + out.unassigned_rows.len(), rows);
            assert_eq!(out.pairs.len() + out.unassigned_cols.len(), cols);
            assert!(out.pairs.iter().all(|&(r, c2)| admissible(c[r * cols + c2], gate)));
        }
    }
}
