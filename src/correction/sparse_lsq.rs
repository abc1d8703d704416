//! Weighted sparse linear least squares, min Σ w_i (a_i · x − b_i)² + ridge |x|², by conjugate
//! gradients on the normal equations with a diagonal preconditioner, matrix-free: the local
//! residual fields of every photo are fitted jointly from a few hundred thousand sparse rows
//! (matches between photos, silhouettes, smoothness, the gauge) without forming the matrix.
//! Rows are summed in order, so the result does not depend on the thread count.

/// Rows of a sparse system.
#[derive(Debug, Clone, Default)]
pub struct SparseRows {
    entries: Vec<(u32, f64)>,
    /// Per row: end of its entries, right-hand side, weight.
    rows: Vec<(usize, f64, f64)>,
}

impl SparseRows {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Adds the row Σ coef x[index] = rhs with `weight` (entries with a zero coefficient are
    /// skipped).
    pub fn push(&mut self, entries: impl IntoIterator<Item = (usize, f64)>, rhs: f64, weight: f64) {
        self.entries.extend(entries.into_iter().filter(|e| e.1 != 0.0).map(|(i, c)| (i as u32, c)));
        self.rows.push((self.entries.len(), rhs, weight));
    }

    fn each(&self) -> impl Iterator<Item = (&[(u32, f64)], f64, f64)> + '_ {
        let mut start = 0;
        self.rows.iter().map(move |&(end, rhs, w)| {
            let r = &self.entries[start..end];
            start = end;
            (r, rhs, w)
        })
    }

    /// Every row's weight.
    pub fn weights(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r.2).collect()
    }

    /// a_i · x − b_i for every row.
    pub fn residuals(&self, x: &[f64]) -> Vec<f64> {
        self.each().map(|(r, rhs, _)| r.iter().map(|&(i, c)| c * x[i as usize]).sum::<f64>() - rhs).collect()
    }

    /// Sets every row's weight from its residual: `weight(row, residual) -> w`.
    pub fn reweight(&mut self, x: &[f64], weight: impl Fn(usize, f64) -> f64) {
        let res = self.residuals(x);
        for (k, (row, r)) in self.rows.iter_mut().zip(res).enumerate() {
            row.2 = weight(k, r);
        }
    }

    /// Solves for `n` unknowns from `x0`, at most `iterations` CG steps or until the residual of
    /// the normal equations falls below `tolerance` times its start.
    pub fn solve(&self, n: usize, x0: &[f64], ridge: f64, iterations: usize, tolerance: f64) -> Vec<f64> {
        let apply = |v: &[f64]| -> Vec<f64> {
            let mut out: Vec<f64> = v.iter().map(|x| ridge * x).collect();
            for (r, _, w) in self.each() {
                let dot: f64 = r.iter().map(|&(i, c)| c * v[i as usize]).sum();
                let s = w * dot;
                for &(i, c) in r {
                    out[i as usize] += s * c;
                }
            }
            out
        };
        let mut diag = vec![ridge; n];
        let mut rhs = vec![0.0; n];
        for (r, b, w) in self.each() {
            for &(i, c) in r {
                diag[i as usize] += w * c * c;
                rhs[i as usize] += w * c * b;
            }
        }
        let precond: Vec<f64> = diag.iter().map(|d| if *d > 0.0 { 1.0 / d } else { 0.0 }).collect();
        let mut x = x0.to_vec();
        let ax = apply(&x);
        let mut r: Vec<f64> = rhs.iter().zip(&ax).map(|(b, a)| b - a).collect();
        let mut z: Vec<f64> = r.iter().zip(&precond).map(|(a, p)| a * p).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let start = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(start > 0.0) {
            return x;
        }
        for _ in 0..iterations {
            let ap = apply(&p);
            let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
            if !(pap > 0.0) {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
            }
            if r.iter().map(|v| v * v).sum::<f64>().sqrt() <= tolerance * start {
                break;
            }
            for i in 0..n {
                z[i] = r[i] * precond[i];
            }
            let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_an_overdetermined_sparse_system() {
        // x0 + x1 = 3, x1 + x2 = 5, x0 − x2 = −2, x0 = 1 (consistent: x = 1, 2, 3).
        let mut rows = SparseRows::new();
        rows.push([(0, 1.0), (1, 1.0)], 3.0, 1.0);
        rows.push([(1, 1.0), (2, 1.0)], 5.0, 1.0);
        rows.push([(0, 1.0), (2, -1.0)], -2.0, 1.0);
        rows.push([(0, 1.0)], 1.0, 2.0);
        let x = rows.solve(3, &[0.0; 3], 1e-12, 50, 1e-12);
        for (a, b) in x.iter().zip([1.0, 2.0, 3.0]) {
            assert!((a - b).abs() < 1e-8, "{x:?}");
        }
        assert!(rows.residuals(&x).iter().all(|r| r.abs() < 1e-8));
    }
}
