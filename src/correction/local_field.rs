//! A photo's local residual field: what remains after its smooth parametric field (lens
//! residuals, rolling shutter, SfM error that varies over the frame), as a displacement on a
//! regular grid of nodes interpolated bilinearly; the paper's per-point correction made dense
//! and smooth.
//!
//! The grid follows the data: its spacing is the larger of the side that holds about
//! [`SAMPLES_PER_CELL`] samples on average over the window the samples cover, and four block
//! sides (a block match cannot see finer detail), with at most [`MAX_NODES`] nodes. The fit
//! minimises Σ w ρ(g(u) − r) + λ Σ |second differences of g|² (Huber ρ, λ in proportion to the
//! samples per node, so the smoothness is the same whatever the density), plus a small pull to
//! zero so that nodes no sample reaches stay at zero.

use nalgebra::{DMatrix, DVector};

/// Samples per grid cell the spacing aims at.
pub const SAMPLES_PER_CELL: f64 = 12.0;
/// Most nodes per photo (the normal matrix is dense, nodes² entries).
pub const MAX_NODES: usize = 400;
/// Smoothness weight per sample per node.
const SMOOTHNESS: f64 = 0.5;
/// Huber threshold of the fit, pixels.
const HUBER_PX: f64 = 1.0;

/// A displacement field on a grid of `nx` × `ny` nodes `spacing` pixels apart from `origin`.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalField {
    pub origin: [f64; 2],
    pub spacing: f64,
    pub nx: usize,
    pub ny: usize,
    /// Per node (row-major), the displacement in pixels.
    pub values: Vec<[f64; 2]>,
}

/// One residual sample: at `pixel`, the photo should move by `residual` more (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualSample {
    pub pixel: [f64; 2],
    pub residual: [f64; 2],
    pub weight: f64,
}

impl LocalField {
    /// No displacement anywhere.
    pub fn zero() -> Self {
        LocalField { origin: [0.0; 2], spacing: 1.0, nx: 0, ny: 0, values: Vec::new() }
    }

    pub fn is_zero(&self) -> bool {
        self.values.iter().all(|v| *v == [0.0, 0.0])
    }

    /// The four nodes around `pixel` and their bilinear weights (clamped to the grid).
    fn stencil(&self, pixel: [f64; 2]) -> Option<[(usize, f64); 4]> {
        if self.nx < 2 || self.ny < 2 {
            return None;
        }
        let gx = ((pixel[0] - self.origin[0]) / self.spacing).clamp(0.0, (self.nx - 1) as f64);
        let gy = ((pixel[1] - self.origin[1]) / self.spacing).clamp(0.0, (self.ny - 1) as f64);
        let (ix, iy) = ((gx as usize).min(self.nx - 2), (gy as usize).min(self.ny - 2));
        let (fx, fy) = (gx - ix as f64, gy - iy as f64);
        let i = iy * self.nx + ix;
        Some([
            (i, (1.0 - fx) * (1.0 - fy)),
            (i + 1, fx * (1.0 - fy)),
            (i + self.nx, (1.0 - fx) * fy),
            (i + self.nx + 1, fx * fy),
        ])
    }

    /// The displacement at `pixel` (zero for the zero field).
    pub fn eval(&self, pixel: [f64; 2]) -> [f64; 2] {
        let Some(st) = self.stencil(pixel) else { return [0.0; 2] };
        let mut out = [0.0; 2];
        for (i, w) in st {
            out[0] += w * self.values[i][0];
            out[1] += w * self.values[i][1];
        }
        out
    }

    /// Fits a field to `samples` of a photo whose blocks are `block_px` wide; `None` when there
    /// are too few samples to span a grid.
    pub fn fit(samples: &[ResidualSample], block_px: f64) -> Option<LocalField> {
        if samples.len() < 4 * SAMPLES_PER_CELL as usize {
            return None;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for s in samples {
            for a in 0..2 {
                lo[a] = lo[a].min(s.pixel[a]);
                hi[a] = hi[a].max(s.pixel[a]);
            }
        }
        let (w, h) = ((hi[0] - lo[0]).max(1.0), (hi[1] - lo[1]).max(1.0));
        let mut spacing = (w * h * SAMPLES_PER_CELL / samples.len() as f64).sqrt().max(4.0 * block_px);
        let nodes = |s: f64| ((w / s).ceil() as usize + 1, (h / s).ceil() as usize + 1);
        while nodes(spacing).0 * nodes(spacing).1 > MAX_NODES {
            spacing *= 1.1;
        }
        let (nx, ny) = nodes(spacing);
        if nx < 2 || ny < 2 {
            return None;
        }
        let mut field = LocalField { origin: lo, spacing, nx, ny, values: vec![[0.0; 2]; nx * ny] };
        let m = nx * ny;
        // The smoothness part of the normal matrix: second differences along rows and columns.
        let lambda = SMOOTHNESS * samples.len() as f64 / m as f64;
        let mut smooth = DMatrix::<f64>::zeros(m, m);
        let mut add_diff = |idx: [usize; 3]| {
            let c = [1.0, -2.0, 1.0];
            for a in 0..3 {
                for b in 0..3 {
                    smooth[(idx[a], idx[b])] += lambda * c[a] * c[b];
                }
            }
        };
        for y in 0..ny {
            for x in 0..nx.saturating_sub(2) {
                let i = y * nx + x;
                add_diff([i, i + 1, i + 2]);
            }
        }
        for y in 0..ny.saturating_sub(2) {
            for x in 0..nx {
                let i = y * nx + x;
                add_diff([i, i + nx, i + 2 * nx]);
            }
        }
        let mut weights: Vec<f64> = samples.iter().map(|s| s.weight).collect();
        for round in 0..4 {
            let mut ata = smooth.clone();
            let mut atb = [DVector::<f64>::zeros(m), DVector::<f64>::zeros(m)];
            for (s, &w) in samples.iter().zip(&weights) {
                let st = field.stencil(s.pixel)?;
                for &(i, wi) in &st {
                    for a in 0..2 {
                        atb[a][i] += w * wi * s.residual[a];
                    }
                    for &(j, wj) in &st {
                        ata[(i, j)] += w * wi * wj;
                    }
                }
            }
            let ridge = 1e-3 * (0..m).map(|i| ata[(i, i)]).sum::<f64>() / m as f64 + 1e-9;
            for i in 0..m {
                ata[(i, i)] += ridge;
            }
            let chol = ata.cholesky()?;
            let (vx, vy) = (chol.solve(&atb[0]), chol.solve(&atb[1]));
            for (i, v) in field.values.iter_mut().enumerate() {
                *v = [vx[i], vy[i]];
            }
            if round < 3 {
                for (s, w) in samples.iter().zip(weights.iter_mut()) {
                    let g = field.eval(s.pixel);
                    let r = (g[0] - s.residual[0]).hypot(g[1] - s.residual[1]);
                    *w = s.weight * if r <= HUBER_PX { 1.0 } else { HUBER_PX / r };
                }
            }
        }
        Some(field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Rng;

    #[test]
    fn recovers_a_smooth_field_from_noisy_samples_with_outliers() {
        let mut rng = Rng::new(5);
        let truth = |u: [f64; 2]| {
            [2.5 * (u[0] / 640.0 * 5.0 + 0.3).sin(), -2.0 * (u[1] / 480.0 * 4.0 + u[0] / 640.0 * 2.0).cos()]
        };
        let samples: Vec<ResidualSample> = (0..3000)
            .map(|k| {
                let u = [rng.range(20.0, 620.0), rng.range(20.0, 460.0)];
                let t = truth(u);
                let outlier = k % 20 == 0;
                let r = if outlier {
                    [rng.range(-10.0, 10.0), rng.range(-10.0, 10.0)]
                } else {
                    [t[0] + 0.2 * rng.normal(), t[1] + 0.2 * rng.normal()]
                };
                ResidualSample { pixel: u, residual: r, weight: 1.0 }
            })
            .collect();
        let f = LocalField::fit(&samples, 9.0).expect("enough samples");
        assert!(f.nx * f.ny <= MAX_NODES);
        let mut worst = 0.0f64;
        let mut sum = 0.0;
        let mut n = 0;
        for y in (60..420).step_by(20) {
            for x in (60..580).step_by(20) {
                let u = [x as f64, y as f64];
                let (a, b) = (truth(u), f.eval(u));
                let e = (a[0] - b[0]).hypot(a[1] - b[1]);
                worst = worst.max(e);
                sum += e;
                n += 1;
            }
        }
        assert!(sum / (n as f64) < 0.25 && worst < 0.8, "mean {:.3} worst {worst:.3}", sum / n as f64);
        assert_eq!(LocalField::zero().eval([3.0, 4.0]), [0.0, 0.0]);
        assert!(LocalField::fit(&samples[..10], 9.0).is_none());
    }
}
