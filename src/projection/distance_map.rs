//! Distance fields for the weight ramps: the Euclidean distance in pixels to the nearest seed
//! pixel (a depth edge, or a pixel outside the mask), kept over a window of the image and at a
//! resolution that follows the ramp width.
//!
//! A ramp min(1, d / R) only needs d to a small fraction of R, and R is a fraction of the image
//! diagonal (133 px for the depth-edge ramp of a 20-megapixel photo), so the field is computed on
//! cells of s × s pixels with s = ⌊R / [`CELLS_PER_RAMP`]⌋ (at least 1): a cell is a seed when any
//! of its pixels is, distances are between cell centres (times s), and a sample interpolates them
//! bilinearly. The estimate is within s px of the exact distance (≤ 3.2 % of the ramp; 0.25 s px
//! on average, unit-tested); at s = 1 it is the exact transform. The field costs s² times less time and memory
//! than a full-resolution one.

use super::photo::BilinearTaps;

/// Cells across a ramp: the ramp width in pixels over this is the cell size.
pub const CELLS_PER_RAMP: f64 = 32.0;

/// Largest cell size in pixels.
pub const MAX_CELL_PX: usize = 16;

/// The cell size for a ramp of `ramp_px` pixels.
pub fn cell_size(ramp_px: f64) -> usize {
    if ramp_px.is_finite() && ramp_px > 0.0 {
        ((ramp_px / CELLS_PER_RAMP).floor() as usize).clamp(1, MAX_CELL_PX)
    } else {
        1
    }
}

/// A distance field over the window `[x0, x0 + cols·s) × [y0, y0 + rows·s)` of an image (clamped
/// to the image), on cells of `scale` × `scale` pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceMap {
    /// Cell size in pixels.
    pub scale: usize,
    /// The window's top-left pixel (a multiple of `scale`).
    pub x0: usize,
    pub y0: usize,
    /// The window's size in cells.
    pub cols: usize,
    pub rows: usize,
    /// Distance in pixels from each cell's centre to the nearest seed cell's centre, row-major.
    pub values: Vec<f32>,
    /// The distance reported outside the window.
    pub outside: f32,
}

impl DistanceMap {
    /// The field of the seeds in the window `[x0, y0, x1, y1)` of a `width` × `height` image
    /// (grown outward to whole cells and clamped to the image): `seed_row(row, x0, flags)` sets
    /// `flags[k]` when pixel (x0 + k, row) is a seed (`flags` comes cleared and spans the window's
    /// columns). Every seed must lie in the window; then the values equal those of the whole
    /// image's transform. A window without a seed holds `f32::INFINITY`.
    pub fn from_seed_rows(
        width: usize,
        height: usize,
        window: [usize; 4],
        scale: usize,
        outside: f32,
        seed_row: impl Fn(usize, usize, &mut [bool]),
    ) -> DistanceMap {
        let s = scale.max(1);
        let x0 = window[0].min(width) / s * s;
        let y0 = window[1].min(height) / s * s;
        let x1 = window[2].min(width).max(x0);
        let y1 = window[3].min(height).max(y0);
        let (cols, rows) = ((x1 - x0).div_ceil(s), (y1 - y0).div_ceil(s));
        let mut seeds = vec![false; cols * rows];
        let mut flags = vec![false; x1 - x0];
        for row in y0..y1 {
            flags.fill(false);
            seed_row(row, x0, &mut flags);
            let cells = &mut seeds[(row - y0) / s * cols..][..cols];
            for (cell, chunk) in cells.iter_mut().zip(flags.chunks(s)) {
                *cell |= chunk.iter().any(|&f| f);
            }
        }
        let mut values = distance_transform(&seeds, cols, rows);
        if s > 1 {
            for v in &mut values {
                *v *= s as f32;
            }
        }
        DistanceMap { scale: s, x0, y0, cols, rows, values, outside }
    }

    /// The distance at internal pixel coordinates (pixel (col, row) centred at (col + 0.5,
    /// row + 0.5)): bilinear between cell centres, the nearest cell where a tap is infinite (no
    /// seed), [`DistanceMap::outside`] outside the window.
    #[inline]
    pub fn sample(&self, pixel: [f64; 2]) -> f64 {
        let s = self.scale as f64;
        let u = (pixel[0] - self.x0 as f64) / s;
        let v = (pixel[1] - self.y0 as f64) / s;
        let Some(taps) = BilinearTaps::new(self.cols, self.rows, [u, v]) else {
            return self.outside as f64;
        };
        let d = taps.apply(&self.values);
        if d.is_finite() {
            d as f64
        } else {
            let col = (u as usize).min(self.cols - 1);
            let row = (v as usize).min(self.rows - 1);
            self.values[row * self.cols + col] as f64
        }
    }
}

/// Exact Euclidean distance transform (Felzenszwalb & Huttenlocher 2012): per pixel, the distance
/// in pixels to the nearest `seed` pixel; `f32::INFINITY` everywhere when there is no seed.
pub fn distance_transform(seeds: &[bool], width: usize, height: usize) -> Vec<f32> {
    assert_eq!(seeds.len(), width * height);
    if !seeds.iter().any(|&s| s) {
        return vec![f32::INFINITY; width * height];
    }
    // Larger than any squared distance in an image (60000 × 40000 px gives 5.2e9), small enough
    // that BIG + q² keeps q²'s precision.
    const BIG: f64 = 1e12;
    let mut g: Vec<f64> = seeds.iter().map(|&s| if s { 0.0 } else { BIG }).collect();
    let n = width.max(height);
    let (mut f, mut out, mut v, mut z) = (vec![0.0; n], vec![0.0; n], vec![0usize; n], vec![0.0; n + 1]);
    // Columns in blocks of BLOCK, gathered row by row, so the strided reads share cache lines.
    const BLOCK: usize = 16;
    let mut block = vec![0.0f64; BLOCK * height];
    for c0 in (0..width).step_by(BLOCK) {
        let bw = BLOCK.min(width - c0);
        for row in 0..height {
            for k in 0..bw {
                block[k * height + row] = g[row * width + c0 + k];
            }
        }
        for k in 0..bw {
            let col = &mut block[k * height..(k + 1) * height];
            f[..height].copy_from_slice(col);
            edt_1d(&f[..height], &mut out[..height], &mut v, &mut z);
            col.copy_from_slice(&out[..height]);
        }
        for row in 0..height {
            for k in 0..bw {
                g[row * width + c0 + k] = block[k * height + row];
            }
        }
    }
    for row in 0..height {
        let line = &mut g[row * width..(row + 1) * width];
        f[..width].copy_from_slice(line);
        edt_1d(&f[..width], &mut out[..width], &mut v, &mut z);
        line.copy_from_slice(&out[..width]);
    }
    g.iter().map(|&s| s.sqrt() as f32).collect()
}

/// Squared 1D distance transform of sampled function f (lower envelope of parabolas).
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let qf = q as f64;
        loop {
            let p = v[k];
            let pf = p as f64;
            let s = ((f[q] + qf * qf) - (f[p] + pf * pf)) / (2.0 * qf - 2.0 * pf);
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and z[0] = −∞: unreachable, kept for clarity.
                v[0] = q;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for q in 0..n {
        let qf = q as f64;
        while z[k + 1] < qf {
            k += 1;
        }
        let p = v[k] as f64;
        d[q] = (qf - p) * (qf - p) + f[v[k]];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`DistanceMap::from_seed_rows`] with one call of `seed(col, row)` per pixel.
    fn from_seeds(
        width: usize,
        height: usize,
        window: [usize; 4],
        scale: usize,
        outside: f32,
        seed: impl Fn(usize, usize) -> bool,
    ) -> DistanceMap {
        DistanceMap::from_seed_rows(width, height, window, scale, outside, |row, x0, flags| {
            for (k, f) in flags.iter_mut().enumerate() {
                *f = seed(x0 + k, row);
            }
        })
    }

    #[test]
    fn edt_matches_brute_force() {
        let (w, h) = (23, 17);
        let seeds: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 53 == 0).collect();
        let d = distance_transform(&seeds, w, h);
        for i in 0..w * h {
            let (c, r) = ((i % w) as f64, (i / w) as f64);
            let best = (0..w * h)
                .filter(|&j| seeds[j])
                .map(|j| (((j % w) as f64 - c).powi(2) + ((j / w) as f64 - r).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!((d[i] as f64 - best).abs() < 1e-5, "{i}: {} vs {best}", d[i]);
        }
    }

    #[test]
    fn cell_size_follows_the_ramp() {
        assert_eq!(cell_size(16.0), 1);
        assert_eq!(cell_size(67.0), 2);
        assert_eq!(cell_size(133.6), 4);
        assert_eq!(cell_size(1e6), MAX_CELL_PX);
        assert_eq!(cell_size(0.0), 1);
    }

    /// Seeds on a few curves and specks in a 300 × 200 image; every pixel's exact distance by
    /// brute force.
    fn scene() -> (usize, usize, Vec<bool>) {
        let (w, h) = (300usize, 200usize);
        let seeds: Vec<bool> = (0..w * h)
            .map(|i| {
                let (c, r) = ((i % w) as f64, (i / w) as f64);
                let circle = ((c - 120.0).hypot(r - 90.0) - 60.0).abs() < 0.7;
                let line = (r - 0.3 * c - 120.0).abs() < 0.5 && c > 150.0;
                circle || line || (i * 7919) % 9973 == 0
            })
            .collect();
        (w, h, seeds)
    }

    #[test]
    fn a_full_resolution_window_is_the_exact_transform() {
        let (w, h, seeds) = scene();
        let exact = distance_transform(&seeds, w, h);
        let map = from_seeds(w, h, [0, 0, w, h], 1, f32::INFINITY, |c, r| seeds[r * w + c]);
        for r in 0..h {
            for c in 0..w {
                let d = map.sample([c as f64 + 0.5, r as f64 + 0.5]);
                assert_eq!(d, exact[r * w + c] as f64, "({c}, {r})");
            }
        }
    }

    #[test]
    fn coarse_cells_stay_within_their_bound_of_the_exact_distance() {
        let (w, h, seeds) = scene();
        let exact = distance_transform(&seeds, w, h);
        for s in [2usize, 3, 4, 8, 16] {
            let map = from_seeds(w, h, [0, 0, w, h], s, f32::INFINITY, |c, r| seeds[r * w + c]);
            assert_eq!((map.cols, map.rows), (w.div_ceil(s), h.div_ceil(s)));
            let (mut worst, mut sum) = (0.0f64, 0.0f64);
            for r in 0..h {
                for c in 0..w {
                    let e = (map.sample([c as f64 + 0.5, r as f64 + 0.5]) - exact[r * w + c] as f64).abs();
                    worst = worst.max(e);
                    sum += e;
                }
            }
            let mean = sum / (w * h) as f64;
            assert!(worst <= s as f64, "cell {s}: worst error {worst:.2} px");
            assert!(mean <= 0.3 * s as f64, "cell {s}: mean error {mean:.2} px");
            assert!(worst > 0.0, "cell {s}: an approximation that is exact everywhere is suspicious");
        }
    }

    #[test]
    fn a_window_around_every_seed_equals_the_whole_image_inside_it() {
        let (w, h) = (90usize, 70usize);
        let seed = |c: usize, r: usize| (20..60).contains(&c) && (r == 15 || r == 40);
        let whole: Vec<bool> = (0..w * h).map(|i| seed(i % w, i / w)).collect();
        let exact = distance_transform(&whole, w, h);
        let map = from_seeds(w, h, [17, 12, 64, 45], 1, -1.0, seed);
        assert_eq!((map.x0, map.y0, map.cols, map.rows), (17, 12, 47, 33));
        for r in 12..45 {
            for c in 17..64 {
                assert_eq!(map.sample([c as f64 + 0.5, r as f64 + 0.5]), exact[r * w + c] as f64);
            }
        }
        assert_eq!(map.sample([5.5, 5.5]), -1.0);
        let coarse = from_seeds(w, h, [17, 13, 64, 45], 4, -1.0, seed);
        assert_eq!((coarse.x0, coarse.y0), (16, 12), "the window grows outward to whole cells");
        let empty = from_seeds(w, h, [0, 0, 10, 10], 2, 0.0, seed);
        assert!(empty.sample([3.0, 3.0]).is_infinite());
    }
}
