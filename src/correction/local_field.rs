//! A photo's local residual field: what remains after its smooth parametric field (lens
//! residuals, rolling shutter, SfM error that varies over the frame), as a displacement on a
//! regular grid of nodes interpolated bilinearly; the paper's per-point correction made dense
//! and smooth.
//!
//! The grid follows the data: its spacing is the larger of the side that holds about
//! [`SAMPLES_PER_CELL`] samples on average over the window the samples cover, and four block
//! sides (a block match cannot see finer detail), with at most [`MAX_NODES`] nodes. The fit
//! minimises Σ w ρ(g(u) − r) + λ Σ |second differences of g|² (Huber ρ, λ in proportion to the
//! samples per node, so the smoothness is the same whatever the density), by the sparse solver
//! of [`super::sparse_lsq`]; the correction fits all photos' grids in one such system.

/// Samples per grid cell the spacing aims at.
pub const SAMPLES_PER_CELL: f64 = 12.0;
/// Most nodes per photo (the normal matrix is dense, nodes² entries).
pub const MAX_NODES: usize = 400;
/// Smoothness weight per sample per node.
const SMOOTHNESS: f64 = 0.15;
/// Huber threshold of the fit, pixels.
const HUBER_PX: f64 = 1.0;

/// A displacement field on a grid of `nx` × `ny` nodes `spacing` pixels apart from `origin`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocalField {
    pub origin: [f64; 2],
    pub spacing: f64,
    pub nx: usize,
    pub ny: usize,
    /// Per node (row-major), the displacement in pixels.
    pub values: Vec<[f64; 2]>,
}

/// One residual sample: at `pixel`, the photo should move by `residual` (pixels); or, with a
/// `normal`, only its component along it is known: normal · g = residual[0] (a silhouette).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualSample {
    pub pixel: [f64; 2],
    pub residual: [f64; 2],
    pub weight: f64,
    pub normal: Option<[f64; 2]>,
}

impl LocalField {
    /// No displacement anywhere.
    pub fn zero() -> Self {
        LocalField { origin: [0.0; 2], spacing: 1.0, nx: 0, ny: 0, values: Vec::new() }
    }

    /// The four nodes around `pixel` and their bilinear weights (clamped to the grid).
    pub fn stencil(&self, pixel: [f64; 2]) -> Option<[(usize, f64); 4]> {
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

    /// Fits a field to `samples` of a photo whose blocks are `block_px` wide, alone (the
    /// correction fits every photo's grid jointly; this is the same system for one photo);
    /// `None` when there are too few samples to span a grid.
    pub fn fit(samples: &[ResidualSample], block_px: f64) -> Option<LocalField> {
        use super::sparse_lsq::SparseRows;
        let mut field = Self::grid_for(samples, block_px)?;
        let mut rows = SparseRows::new();
        for s in samples {
            let st = field.stencil(s.pixel)?;
            let dirs: &[([f64; 2], f64)] = match s.normal {
                Some(n) => &[(n, s.residual[0])],
                None => &[([1.0, 0.0], s.residual[0]), ([0.0, 1.0], s.residual[1])],
            };
            for &(d, rhs) in dirs {
                rows.push(st.iter().flat_map(|&(i, w)| [(2 * i, w * d[0]), (2 * i + 1, w * d[1])]), rhs, s.weight);
            }
        }
        let robust = rows.len();
        field.smoothness_rows(0, samples.len(), &mut rows);
        let dim = 2 * field.nx * field.ny;
        let base = rows.weights();
        let mut x = vec![0.0; dim];
        for round in 0..4 {
            if round > 0 {
                rows.reweight(&x, |i, r| {
                    if i < robust && r.abs() > HUBER_PX { base[i] * HUBER_PX / r.abs() } else { base[i] }
                });
            }
            x = rows.solve(dim, &x, 1e-6, 400, 1e-8);
        }
        for (i, v) in field.values.iter_mut().enumerate() {
            *v = [x[2 * i], x[2 * i + 1]];
        }
        Some(field)
    }

    /// The grid a fit to `samples` uses (values zero).
    pub fn grid_for(samples: &[ResidualSample], block_px: f64) -> Option<LocalField> {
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
        (nx >= 2 && ny >= 2).then(|| LocalField { origin: lo, spacing, nx, ny, values: vec![[0.0; 2]; nx * ny] })
    }
}

impl LocalField {
    /// The smoothness rows of this grid for a joint fit (its unknowns at `offset`, x and y of
    /// node i at offset + 2i and + 2i + 1): second differences along rows and columns, per axis,
    /// weighted [`SMOOTHNESS`] × `samples` / nodes.
    pub fn smoothness_rows(&self, offset: usize, samples: usize, rows: &mut super::sparse_lsq::SparseRows) {
        let (nx, ny) = (self.nx, self.ny);
        let m = nx * ny;
        if m == 0 {
            return;
        }
        let lambda = SMOOTHNESS * samples as f64 / m as f64;
        let mut push = |idx: [usize; 3]| {
            for axis in 0..2 {
                let c = [1.0, -2.0, 1.0];
                rows.push((0..3).map(|t| (offset + 2 * idx[t] + axis, c[t])), 0.0, lambda);
            }
        };
        for y in 0..ny {
            for x in 0..nx.saturating_sub(2) {
                let i = y * nx + x;
                push([i, i + 1, i + 2]);
            }
        }
        for y in 0..ny.saturating_sub(2) {
            for x in 0..nx {
                let i = y * nx + x;
                push([i, i + nx, i + 2 * nx]);
            }
        }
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
                ResidualSample { pixel: u, residual: r, weight: 1.0, normal: None }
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
