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

/// Samples per grid cell the spacing aims at.
pub const SAMPLES_PER_CELL: f64 = 12.0;
/// Most nodes per photo (the normal matrix is dense, nodes² entries).
pub const MAX_NODES: usize = 400;
/// Smoothness weight per sample per node.
const SMOOTHNESS: f64 = 0.15;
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

/// One residual sample: at `pixel`, the photo should move by `residual` (pixels); or, with a
/// `normal`, only its component along it is known: normal · g = residual[0] (a silhouette).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualSample {
    pub pixel: [f64; 2],
    pub residual: [f64; 2],
    pub weight: f64,
    pub normal: Option<[f64; 2]>,
}

impl ResidualSample {
    /// How far `g` (the field's value at the sample) is from what the sample asks, pixels.
    pub fn misfit(&self, g: [f64; 2]) -> f64 {
        match self.normal {
            Some(n) => (n[0] * g[0] + n[1] * g[1] - self.residual[0]).abs(),
            None => (g[0] - self.residual[0]).hypot(g[1] - self.residual[1]),
        }
    }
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

    /// Fits a field to `samples` of a photo whose blocks are `block_px` wide; `None` when there
    /// are too few samples to span a grid.
    pub fn fit(samples: &[ResidualSample], block_px: f64) -> Option<LocalField> {
        let mut field = Self::grid_for(samples, block_px)?;
        field.refit(samples, 4)?;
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

    /// Refits the values on this grid to `samples` (`rounds` of Huber reweighting); `None` when
    /// the system is singular.
    pub fn refit(&mut self, samples: &[ResidualSample], rounds: usize) -> Option<()> {
        let (nx, ny) = (self.nx, self.ny);
        let m = nx * ny;
        // Unknowns interleaved (x, y) per node, nodes ordered along the shorter side, so the
        // normal matrix is banded: bandwidth 2 (2 · short side) + 1.
        let short = nx.min(ny);
        let order = |i: usize| if nx <= ny { i } else { (i % nx) * ny + i / nx };
        let band = 2 * (2 * short) + 1;
        let dim = 2 * m;
        let lambda = SMOOTHNESS * samples.len() as f64 / m as f64;
        let mut weights: Vec<f64> = samples.iter().map(|s| s.weight).collect();
        for round in 0..rounds.max(1) {
            let mut ata = Banded::new(dim, band);
            let mut atb = vec![0.0f64; dim];
            // Smoothness: second differences along rows and columns, per axis.
            let mut diff = |idx: [usize; 3]| {
                let c = [1.0, -2.0, 1.0];
                for axis in 0..2 {
                    for a in 0..3 {
                        for b in 0..3 {
                            ata.add(2 * order(idx[a]) + axis, 2 * order(idx[b]) + axis, lambda * c[a] * c[b]);
                        }
                    }
                }
            };
            for y in 0..ny {
                for x in 0..nx.saturating_sub(2) {
                    let i = y * nx + x;
                    diff([i, i + 1, i + 2]);
                }
            }
            for y in 0..ny.saturating_sub(2) {
                for x in 0..nx {
                    let i = y * nx + x;
                    diff([i, i + nx, i + 2 * nx]);
                }
            }
            for (s, &w) in samples.iter().zip(&weights) {
                let st = self.stencil(s.pixel)?;
                let rows: [(Option<[f64; 2]>, f64); 2] = match s.normal {
                    Some(n) => [(Some(n), s.residual[0]), (None, 0.0)],
                    None => [(Some([1.0, 0.0]), s.residual[0]), (Some([0.0, 1.0]), s.residual[1])],
                };
                for (dir, rhs) in rows {
                    let Some(d) = dir else { continue };
                    for &(i, wi) in &st {
                        for (ai, &da) in d.iter().enumerate() {
                            if da == 0.0 {
                                continue;
                            }
                            let ri = 2 * order(i) + ai;
                            atb[ri] += w * wi * da * rhs;
                            for &(j, wj) in &st {
                                for (bj, &db) in d.iter().enumerate() {
                                    if db != 0.0 {
                                        ata.add(ri, 2 * order(j) + bj, w * wi * da * wj * db);
                                    }
                                }
                            }
                        }
                    }
                }
            }
            let ridge = 1e-3 * ata.trace() / dim as f64 + 1e-9;
            for i in 0..dim {
                ata.add(i, i, ridge);
            }
            let x = ata.solve(&atb)?;
            for (i, v) in self.values.iter_mut().enumerate() {
                let o = 2 * order(i);
                *v = [x[o], x[o + 1]];
            }
            if round + 1 < rounds {
                for (s, w) in samples.iter().zip(weights.iter_mut()) {
                    let r = s.misfit(self.eval(s.pixel));
                    *w = s.weight * if r <= HUBER_PX { 1.0 } else { HUBER_PX / r };
                }
            }
        }
        Some(())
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

/// A symmetric positive definite matrix with `band` sub-diagonals, stored densely by row
/// within the band, solved by banded Cholesky (n b² work instead of n³).
struct Banded {
    n: usize,
    band: usize,
    /// Row i holds columns i − band ..= i (lower triangle), `band + 1` entries.
    lower: Vec<f64>,
}

impl Banded {
    fn new(n: usize, band: usize) -> Self {
        Banded { n, band, lower: vec![0.0; n * (band + 1)] }
    }

    #[inline]
    fn at(&mut self, i: usize, j: usize) -> &mut f64 {
        // (i, j) with j ≤ i and i − j ≤ band.
        &mut self.lower[i * (self.band + 1) + (self.band + j - i)]
    }

    /// Adds v at (i, j) (and its mirror): only the lower triangle is kept.
    #[inline]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        if j <= i {
            debug_assert!(i - j <= self.band);
            *self.at(i, j) += v;
        }
    }

    fn trace(&mut self) -> f64 {
        (0..self.n).map(|i| *self.at(i, i)).sum()
    }

    fn solve(mut self, rhs: &[f64]) -> Option<Vec<f64>> {
        let (n, b) = (self.n, self.band);
        for j in 0..n {
            let lo = j.saturating_sub(b);
            let mut d = *self.at(j, j);
            for k in lo..j {
                let l = *self.at(j, k);
                d -= l * l;
            }
            if !(d > 0.0) {
                return None;
            }
            let d = d.sqrt();
            *self.at(j, j) = d;
            for i in j + 1..(j + b + 1).min(n) {
                let lo_i = i.saturating_sub(b).max(lo);
                let mut v = *self.at(i, j);
                for k in lo_i..j {
                    v -= *self.at(i, k) * *self.at(j, k);
                }
                *self.at(i, j) = v / d;
            }
        }
        let mut y = rhs.to_vec();
        for i in 0..n {
            for k in i.saturating_sub(b)..i {
                y[i] -= *self.at(i, k) * y[k];
            }
            y[i] /= *self.at(i, i);
        }
        for i in (0..n).rev() {
            for k in i + 1..(i + b + 1).min(n) {
                y[i] -= *self.at(k, i) * y[k];
            }
            y[i] /= *self.at(i, i);
        }
        Some(y)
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
