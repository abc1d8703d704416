//! Closed-form weighted similarity between paired points (Umeyama with weights; algorithms.md §1.2).

use nalgebra::{Matrix3, Vector3};

use crate::transform::Similarity;

/// Accumulates weighted pairs (p from the source, q in the target frame) for one solve.
/// Sums are in `f64` in the order pairs are added, so the result does not depend on threads.
#[derive(Debug, Clone, Default)]
pub struct PairSums {
    // Points are accumulated relative to these origins so raw sums do not cancel
    // catastrophically for clouds far from the coordinate origin.
    p_origin: Vector3<f64>,
    q_origin: Vector3<f64>,
    w: f64,
    sp: Vector3<f64>,
    sq: Vector3<f64>,
    spp: f64,
    spq: Matrix3<f64>,
    count: usize,
}

impl PairSums {
    /// Empty sums with points taken relative to `p_origin` and `q_origin` (use points near
    /// each cloud's centre).
    pub fn with_origins(p_origin: [f64; 3], q_origin: [f64; 3]) -> Self {
        PairSums { p_origin: Vector3::from(p_origin), q_origin: Vector3::from(q_origin), ..Default::default() }
    }

    /// Adds the pair (p, q) with weight `w` (> 0).
    #[inline]
    pub fn add(&mut self, p: &[f64; 3], q: &[f64; 3], w: f64) {
        let p = Vector3::new(p[0], p[1], p[2]) - self.p_origin;
        let q = Vector3::new(q[0], q[1], q[2]) - self.q_origin;
        self.w += w;
        self.sp += w * p;
        self.sq += w * q;
        self.spp += w * p.norm_squared();
        self.spq += w * p * q.transpose();
        self.count += 1;
    }

    /// Number of pairs added.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Solves min Σ w ||s R p + t − q||² with det R = +1 and s clamped to `scale_bounds`
    /// (`None` bounds: the rigid case, s = 1). Returns `None` when the pairs are degenerate
    /// (zero total weight or no spread in p).
    pub fn solve(&self, scale_bounds: Option<(f64, f64)>) -> Option<Similarity> {
        if !(self.w > 0.0) {
            return None;
        }
        let p_mean = self.sp / self.w;
        let q_mean = self.sq / self.w;
        // Centred sums from raw ones: H = Σ w p̃ q̃ᵀ, σ_p = Σ w ||p̃||².
        let h = self.spq - self.w * p_mean * q_mean.transpose();
        let var_p = self.spp - self.w * p_mean.norm_squared();
        if !(var_p > 1e-300) || !h.iter().all(|v| v.is_finite()) {
            return None;
        }
        let svd = h.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let v = v_t.transpose();
        // Reflection guard: S = diag(1, 1, sign det(V Uᵀ)).
        let mut s_diag = Vector3::new(1.0, 1.0, 1.0);
        if (v * u.transpose()).determinant() < 0.0 {
            s_diag.z = -1.0;
        }
        let rotation = v * Matrix3::from_diagonal(&s_diag) * u.transpose();
        let scale = match scale_bounds {
            None => 1.0,
            Some((lo, hi)) => {
                let trace: f64 = (0..3).map(|k| svd.singular_values[k] * s_diag[k]).sum();
                (trace / var_p).clamp(lo, hi)
            }
        };
        let translation = q_mean + self.q_origin - scale * rotation * (p_mean + self.p_origin);
        Some(Similarity::new(scale, rotation, translation))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn recovers_exact_similarity() {
        let truth = Similarity::new(
            3.7,
            Rotation3::from_euler_angles(2.9, -0.4, 1.3).into_inner(),
            Vector3::new(10.0, -5.0, 2.0),
        );
        // Georeferenced-style coordinates far from the origin, with origins near the data.
        let far = [1e6, -3e5, 2e4];
        let mut sums = PairSums::with_origins(far, truth.apply(&far));
        for i in 0..50 {
            let p = [
                far[0] + (i as f64 * 0.37).sin(),
                far[1] + (i as f64 * 0.71).cos(),
                far[2] + (i as f64 * 0.13).sin() * 2.0,
            ];
            sums.add(&p, &truth.apply(&p), 1.0 + (i % 3) as f64);
        }
        let est = sums.solve(Some((1e-3, 1e3))).unwrap();
        assert!((est.scale - 3.7).abs() < 1e-10);
        assert!((est.rotation - truth.rotation).abs().max() < 1e-10);
        // Where the data is, the estimate maps like the truth to ~1e-12 relative to the coordinates.
        let (a, b) = (est.apply(&far), truth.apply(&far));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-5), "{a:?} vs {b:?}");
        // Clamping holds the scale at the bound.
        let clamped = sums.solve(Some((0.5, 2.0))).unwrap();
        assert_eq!(clamped.scale, 2.0);
        // Rigid: unit scale.
        assert_eq!(sums.solve(None).unwrap().scale, 1.0);
    }

    #[test]
    fn reflection_is_never_returned() {
        // Target is a mirror image: the best proper rotation must still have det +1.
        let mut sums = PairSums::default();
        for i in 0..20 {
            let p = [i as f64, (i * i % 7) as f64, (i * 3 % 5) as f64];
            sums.add(&p, &[-p[0], p[1], p[2]], 1.0);
        }
        let est = sums.solve(Some((0.1, 10.0))).unwrap();
        assert!((est.rotation.determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn degenerate_pairs_give_none() {
        let mut sums = PairSums::default();
        assert!(sums.solve(None).is_none());
        sums.add(&[1.0, 1.0, 1.0], &[0.0, 0.0, 0.0], 1.0);
        sums.add(&[1.0, 1.0, 1.0], &[1.0, 0.0, 0.0], 1.0);
        assert!(sums.solve(Some((0.1, 10.0))).is_none());
    }
}

/// Accumulates point-to-plane pairs for one Gauss–Newton step of a similarity
/// (algorithms.md §1.4: point-to-plane with scale has no closed form). The step is
/// parameterised about a pivot `c` (near the moved source centroid, so the seven
/// unknowns are decoupled): x' = e^σ exp([ω]×)(x − c) + c + δ.
#[derive(Debug, Clone)]
pub struct PlaneSums {
    pivot: Vector3<f64>,
    jtj: nalgebra::SMatrix<f64, 7, 7>,
    jtr: nalgebra::SVector<f64, 7>,
    count: usize,
}

impl PlaneSums {
    pub fn new(pivot: [f64; 3]) -> Self {
        PlaneSums { pivot: Vector3::from(pivot), jtj: Default::default(), jtr: Default::default(), count: 0 }
    }

    /// Adds the moved source point `x`, its target partner `q` with unit normal `n`, weight `w`.
    #[inline]
    pub fn add(&mut self, x: &[f64; 3], q: &[f64; 3], n: &[f64; 3], w: f64) {
        let x = Vector3::from(*x);
        let n = Vector3::from(*n);
        let r = n.dot(&(x - Vector3::from(*q)));
        let xc = x - self.pivot;
        let cross = xc.cross(&n);
        let j = nalgebra::SVector::<f64, 7>::from_column_slice(&[n.dot(&xc), cross.x, cross.y, cross.z, n.x, n.y, n.z]);
        self.jtj += w * j * j.transpose();
        self.jtr += w * r * j;
        self.count += 1;
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// Solves the step and returns `step_from_current` (applied after the current transform),
    /// with the scale part clamped by the caller. `fix_scale` drops the σ unknown (rigid).
    /// `None` when the normal equations are singular (a plane, a cylinder: sliding freedoms).
    pub fn solve(&self, fix_scale: bool) -> Option<Similarity> {
        let mut a = self.jtj;
        let mut b = -self.jtr;
        if fix_scale {
            for k in 0..7 {
                a[(0, k)] = 0.0;
                a[(k, 0)] = 0.0;
            }
            a[(0, 0)] = 1.0;
            b[0] = 0.0;
        }
        // A tiny Levenberg term keeps near-singular directions from jumping.
        let trace = (0..7).map(|k| a[(k, k)]).sum::<f64>();
        if !(trace > 0.0) || !trace.is_finite() {
            return None;
        }
        for k in 0..7 {
            a[(k, k)] += 1e-9 * trace / 7.0;
        }
        let d = a.cholesky()?.solve(&b);
        let scale = d[0].exp();
        let rotation = nalgebra::Rotation3::from_scaled_axis(Vector3::new(d[1], d[2], d[3])).into_inner();
        let translation = self.pivot + Vector3::new(d[4], d[5], d[6]) - scale * (rotation * self.pivot);
        Some(Similarity::new(scale, rotation, translation))
    }
}
