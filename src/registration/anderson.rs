//! Anderson acceleration of the ICP fixed-point iteration (Zhang, Yao, Deng, "Fast and
//! Robust Iterative Closest Point", TPAMI 2021): point-to-point ICP converges linearly and
//! slowly along sliding directions; extrapolating from the last few iterates fixes that
//! while each step stays the closed-form solve.

use nalgebra::{DMatrix, DVector, Rotation3, Vector3};

use crate::transform::Similarity;

/// Seven parameters of a similarity near a reference: log scale, rotation vector relative
/// to a reference rotation, and where the source centroid lands (divided by a length so
/// all seven are of comparable size).
#[derive(Debug, Clone, Copy)]
pub struct Chart {
    reference_rotation: Rotation3<f64>,
    source_centroid: Vector3<f64>,
    length: f64,
}

pub type Params7 = [f64; 7];

impl Chart {
    pub fn new(reference: &Similarity, source_centroid: [f64; 3], length: f64) -> Self {
        Chart {
            reference_rotation: Rotation3::from_matrix_unchecked(reference.rotation),
            source_centroid: Vector3::from(source_centroid),
            length,
        }
    }

    pub fn to_params(&self, t: &Similarity) -> Params7 {
        let relative = Rotation3::from_matrix_unchecked(t.rotation) * self.reference_rotation.inverse();
        let w = relative.scaled_axis();
        let c = (t.scale * (t.rotation * self.source_centroid) + t.translation) / self.length;
        [t.scale.ln(), w.x, w.y, w.z, c.x, c.y, c.z]
    }

    pub fn to_similarity(&self, x: &Params7) -> Similarity {
        let scale = x[0].exp();
        let rotation =
            (Rotation3::from_scaled_axis(Vector3::new(x[1], x[2], x[3])) * self.reference_rotation).into_inner();
        let c = Vector3::new(x[4], x[5], x[6]) * self.length;
        Similarity::new(scale, rotation, c - scale * (rotation * self.source_centroid))
    }

    /// Angle of the rotation relative to the reference; the chart is re-anchored beyond ~1 rad.
    pub fn rotation_offset(x: &Params7) -> f64 {
        Vector3::new(x[1], x[2], x[3]).norm()
    }
}

/// History of (G(x), G(x) − x) pairs and the extrapolation over them.
#[derive(Debug, Clone)]
pub struct Anderson {
    depth: usize,
    g: Vec<Params7>,
    f: Vec<Params7>,
}

impl Anderson {
    pub fn new(depth: usize) -> Self {
        Anderson { depth, g: Vec::new(), f: Vec::new() }
    }

    pub fn reset(&mut self) {
        self.g.clear();
        self.f.clear();
    }

    /// Records x and g = G(x) and returns the next iterate: g itself until there is history,
    /// then g_k − ΔG γ with γ = argmin ||f_k − ΔF γ||.
    pub fn propose(&mut self, x: &Params7, g: &Params7) -> Params7 {
        if self.depth == 0 {
            return *g;
        }
        let f: Params7 = std::array::from_fn(|k| g[k] - x[k]);
        self.g.push(*g);
        self.f.push(f);
        if self.g.len() > self.depth + 1 {
            self.g.remove(0);
            self.f.remove(0);
        }
        let m = self.g.len() - 1;
        if m == 0 {
            return *g;
        }
        let df = DMatrix::from_fn(7, m, |r, c| self.f[c + 1][r] - self.f[c][r]);
        let dg = DMatrix::from_fn(7, m, |r, c| self.g[c + 1][r] - self.g[c][r]);
        let fk = DVector::from_column_slice(&f);
        let Ok(gamma) = df.clone().svd(true, true).solve(&fk, 1e-10) else { return *g };
        let step = dg * gamma;
        let out: Params7 = std::array::from_fn(|k| g[k] - step[k]);
        if out.iter().all(|v| v.is_finite()) { out } else { *g }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chart_round_trip() {
        let reference =
            Similarity::new(2.0, Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner(), Vector3::new(1.0, 2.0, 3.0));
        let chart = Chart::new(&reference, [0.5, -0.5, 2.0], 10.0);
        let t = Similarity::new(
            2.2,
            Rotation3::from_euler_angles(0.15, 0.1, 0.35).into_inner(),
            Vector3::new(1.5, 2.0, 2.0),
        );
        let back = chart.to_similarity(&chart.to_params(&t));
        assert!((back.scale - t.scale).abs() < 1e-12);
        assert!((back.rotation - t.rotation).abs().max() < 1e-12);
        assert!((back.translation - t.translation).norm() < 1e-12);
    }

    #[test]
    fn accelerates_a_slow_linear_iteration() {
        // x ← A x with spectral radius 0.95 converges slowly; Anderson should reach the fixed point 0 quickly.
        let a = [0.95, 0.9, 0.5, 0.3, 0.2, 0.1, 0.05];
        let mut x: Params7 = [1.0; 7];
        let mut plain = x;
        let mut aa = Anderson::new(7);
        for _ in 0..12 {
            let g: Params7 = std::array::from_fn(|k| a[k] * x[k]);
            x = aa.propose(&x, &g);
            plain = std::array::from_fn(|k| a[k] * plain[k]);
        }
        let norm = |v: &Params7| v.iter().map(|e| e * e).sum::<f64>().sqrt();
        assert!(norm(&x) < 1e-6 * norm(&plain), "aa {} plain {}", norm(&x), norm(&plain));
    }
}
