//! The block-matching kernel: a reference block in YCbCr, a search window resampled from
//! another photo along the local map between the two photos, and the mean-subtracted MSE
//! averaged over Y, Cb and Cr (the paper's cost, `algorithms.md` §3.2) at every integer offset
//! of the window, with the minimum refined by a parabola and checks for flat and ambiguous
//! blocks. Buffers live in [`MatchScratch`], one per thread, so nothing is allocated per point.

use super::image_store::StoredImage;
use super::ycbcr::ycbcr;

/// Block and search sizes, in pixels of the level being searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockSpec {
    /// The block is (2·half_block + 1)² pixels.
    pub half_block: usize,
    /// Offsets −radius..=radius in x and y are tried.
    pub radius: usize,
}

impl BlockSpec {
    fn n(&self) -> usize {
        2 * self.half_block + 1
    }

    fn window(&self) -> usize {
        2 * (self.half_block + self.radius) + 1
    }
}

/// The best offset found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockMatch {
    /// Offset in the reference's pixel frame (level pixels), sub-pixel when refined.
    pub offset: [f64; 2],
    /// Cost at the best integer offset.
    pub cost: f32,
    /// Lowest cost at least two offsets away from the best (the runner-up of another minimum).
    pub second: f32,
    /// True when the best integer offset lies on the border of the search window (the true
    /// minimum may lie outside).
    pub on_border: bool,
}

/// Per-thread buffers of the kernel.
#[derive(Debug, Clone)]
pub struct MatchScratch {
    spec: BlockSpec,
    /// Reference block, mean-subtracted, per channel (N² each).
    reference: [Vec<f32>; 3],
    /// Σ (R − R̄)² per channel.
    reference_energy: [f32; 3],
    reference_centre: [f32; 3],
    /// Search window per channel (S² each).
    window: [Vec<f32>; 3],
    /// Summed-area tables of the window and its square per channel ((S + 1)² each, f64 so
    /// differences of large sums stay exact enough).
    sums: [Vec<f64>; 3],
    squares: [Vec<f64>; 3],
    cost: Vec<f32>,
}

impl MatchScratch {
    pub fn new(spec: BlockSpec) -> Self {
        let (n, s, c) = (spec.n(), spec.window(), 2 * spec.radius + 1);
        MatchScratch {
            spec,
            reference: std::array::from_fn(|_| vec![0.0; n * n]),
            reference_energy: [0.0; 3],
            reference_centre: [0.0; 3],
            window: std::array::from_fn(|_| vec![0.0; s * s]),
            sums: std::array::from_fn(|_| vec![0.0; (s + 1) * (s + 1)]),
            squares: std::array::from_fn(|_| vec![0.0; (s + 1) * (s + 1)]),
            cost: vec![0.0; c * c],
        }
    }

    pub fn spec(&self) -> BlockSpec {
        self.spec
    }

    /// Reads the reference block centred at `centre` (level coordinates), axis-aligned. Returns
    /// the block's texture (standard deviation of Y, 0..1 code values), or `None` when the block
    /// leaves the image.
    pub fn load_reference(&mut self, img: &StoredImage, centre: [f64; 2]) -> Option<f32> {
        let h = self.spec.half_block as isize;
        let n = self.spec.n();
        let mut k = 0;
        for j in -h..=h {
            for i in -h..=h {
                let c = ycbcr(img.sample([centre[0] + i as f64, centre[1] + j as f64])?);
                for ch in 0..3 {
                    self.reference[ch][k] = c[ch];
                }
                k += 1;
            }
        }
        let centre_index = (n * n) / 2;
        for ch in 0..3 {
            let r = &mut self.reference[ch];
            self.reference_centre[ch] = r[centre_index];
            let mean = r.iter().sum::<f32>() / (n * n) as f32;
            let mut e = 0.0;
            for v in r.iter_mut() {
                *v -= mean;
                e += *v * *v;
            }
            self.reference_energy[ch] = e;
        }
        Some((self.reference_energy[0] / (n * n) as f32).sqrt())
    }

    /// Reads the search window of `img` around `centre`: sample (i, j) is at
    /// centre + axes · (i, j), so offsets found are in the reference's pixel frame. `false` when
    /// the window leaves the image.
    pub fn load_window(&mut self, img: &StoredImage, centre: [f64; 2], axes: [[f64; 2]; 2]) -> bool {
        let h = (self.spec.half_block + self.spec.radius) as isize;
        let mut k = 0;
        for j in -h..=h {
            for i in -h..=h {
                let (x, y) = (i as f64, j as f64);
                let p = [centre[0] + axes[0][0] * x + axes[0][1] * y, centre[1] + axes[1][0] * x + axes[1][1] * y];
                let Some(rgb) = img.sample(p) else { return false };
                let c = ycbcr(rgb);
                for ch in 0..3 {
                    self.window[ch][k] = c[ch];
                }
                k += 1;
            }
        }
        true
    }

    /// Cost of every offset, then the best one. With `subpixel`, a parabola through the best
    /// cost and its neighbours refines each axis; with `tie_by_centre`, offsets whose cost ties
    /// the best (within 1e-6 relative) are decided by the smallest centre colour difference, as
    /// in the paper.
    pub fn search(&mut self, subpixel: bool, tie_by_centre: bool) -> BlockMatch {
        let (n, s, r) = (self.spec.n(), self.spec.window(), self.spec.radius);
        let c = 2 * r + 1;
        let inv = 1.0 / (3.0 * (n * n) as f64);
        let nn = (n * n) as f64;
        // Σ W and Σ W² over each candidate block from summed-area tables; only the cross term
        // Σ (R − R̄) W needs the block itself.
        let s1 = s + 1;
        for ch in 0..3 {
            let (win, sum, sq) = (&self.window[ch], &mut self.sums[ch], &mut self.squares[ch]);
            for y in 0..s {
                let (mut row, mut row2) = (0.0f64, 0.0f64);
                for x in 0..s {
                    let v = win[y * s + x] as f64;
                    row += v;
                    row2 += v * v;
                    sum[(y + 1) * s1 + x + 1] = sum[y * s1 + x + 1] + row;
                    sq[(y + 1) * s1 + x + 1] = sq[y * s1 + x + 1] + row2;
                }
            }
        }
        let boxed = |t: &[f64], x: usize, y: usize| {
            t[(y + n) * s1 + x + n] - t[y * s1 + x + n] - t[(y + n) * s1 + x] + t[y * s1 + x]
        };
        for my in 0..c {
            for mx in 0..c {
                let mut total = 0.0f64;
                for ch in 0..3 {
                    let (refb, win) = (&self.reference[ch], &self.window[ch]);
                    let mut swr = 0.0f32;
                    for j in 0..n {
                        let wrow = &win[(j + my) * s + mx..][..n];
                        let rrow = &refb[j * n..][..n];
                        swr += wrow.iter().zip(rrow).map(|(&w, &rv)| w * rv).sum::<f32>();
                    }
                    let sw = boxed(&self.sums[ch], mx, my);
                    let sww = boxed(&self.squares[ch], mx, my);
                    total += self.reference_energy[ch] as f64 + sww - sw * sw / nn - 2.0 * swr as f64;
                }
                self.cost[my * c + mx] = (total * inv).max(0.0) as f32;
            }
        }
        self.best_of_costs(subpixel, tie_by_centre)
    }

    /// [`MatchScratch::search`] comparing only the reference block's pixels where `mask` (N², row
    /// order) is set, the means taken over those too; `None` when fewer than a quarter of them
    /// are set or what they hold is flat (standard deviation of Y below `flat_std`).
    pub fn search_masked(&mut self, mask: &[bool], subpixel: bool, flat_std: f32) -> Option<BlockMatch> {
        let (n, s, r) = (self.spec.n(), self.spec.window(), self.spec.radius);
        let c = 2 * r + 1;
        let m = mask.iter().filter(|&&b| b).count();
        if mask.len() != n * n || 4 * m < n * n {
            return None;
        }
        let mf = m as f64;
        // Masked reference, re-centred on its own mean, per channel.
        let mut centred: [Vec<f32>; 3] = std::array::from_fn(|_| vec![0.0; n * n]);
        let mut energy = [0.0f64; 3];
        for ch in 0..3 {
            let rf = &self.reference[ch];
            let mean = rf.iter().zip(mask).filter(|(_, b)| **b).map(|(v, _)| *v as f64).sum::<f64>() / mf;
            for ((o, &v), &b) in centred[ch].iter_mut().zip(rf).zip(mask) {
                if b {
                    *o = (v as f64 - mean) as f32;
                    energy[ch] += (*o as f64).powi(2);
                }
            }
        }
        if !((energy[0] / mf).sqrt() >= flat_std as f64) {
            return None;
        }
        let inv = 1.0 / (3.0 * mf);
        for my in 0..c {
            for mx in 0..c {
                let mut total = 0.0f64;
                for ch in 0..3 {
                    let win = &self.window[ch];
                    let (mut sw, mut sww, mut swr) = (0.0f64, 0.0f64, 0.0f64);
                    for j in 0..n {
                        let wrow = &win[(j + my) * s + mx..][..n];
                        let rrow = &centred[ch][j * n..][..n];
                        let mrow = &mask[j * n..][..n];
                        for ((&w, &rv), &b) in wrow.iter().zip(rrow).zip(mrow) {
                            if b {
                                let w = w as f64;
                                sw += w;
                                sww += w * w;
                                swr += w * rv as f64;
                            }
                        }
                    }
                    total += energy[ch] + sww - sw * sw / mf - 2.0 * swr;
                }
                self.cost[my * c + mx] = (total * inv).max(0.0) as f32;
            }
        }
        Some(self.best_of_costs(subpixel, false))
    }

    /// The best offset of the costs computed, its runner-up and its refinement.
    fn best_of_costs(&self, subpixel: bool, tie_by_centre: bool) -> BlockMatch {
        let (s, r) = (self.spec.window(), self.spec.radius);
        let c = 2 * r + 1;
        let mut best = 0;
        for k in 1..c * c {
            if self.cost[k] < self.cost[best] {
                best = k;
            }
        }
        if tie_by_centre {
            let tol = self.cost[best] * 1e-6 + 1e-12;
            let centre_diff = |k: usize| {
                let (my, mx) = (k / c, k % c);
                let idx = (my + self.spec.half_block) * s + mx + self.spec.half_block;
                (0..3).map(|ch| (self.window[ch][idx] - self.reference_centre[ch]).powi(2)).sum::<f32>()
            };
            let mut best_diff = centre_diff(best);
            for k in 0..c * c {
                if k != best && self.cost[k] <= self.cost[best] + tol {
                    let d = centre_diff(k);
                    if d < best_diff {
                        best_diff = d;
                        best = k;
                    }
                }
            }
        }
        let (by, bx) = (best / c, best % c);
        let mut second = f32::INFINITY;
        for k in 0..c * c {
            let (y, x) = (k / c, k % c);
            if x.abs_diff(bx) >= 2 || y.abs_diff(by) >= 2 {
                second = second.min(self.cost[k]);
            }
        }
        let on_border = bx == 0 || by == 0 || bx == c - 1 || by == c - 1;
        let mut offset = [bx as f64 - r as f64, by as f64 - r as f64];
        if subpixel {
            let refine = |a: f32, b: f32, cc: f32| {
                let d = a - 2.0 * b + cc;
                if d > 0.0 { (0.5 * (a - cc) / d).clamp(-0.5, 0.5) as f64 } else { 0.0 }
            };
            if bx > 0 && bx < c - 1 {
                offset[0] += refine(self.cost[best - 1], self.cost[best], self.cost[best + 1]);
            }
            if by > 0 && by < c - 1 {
                offset[1] += refine(self.cost[best - c], self.cost[best], self.cost[best + c]);
            }
        }
        BlockMatch { offset, cost: self.cost[best], second, on_border }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projection::PhotoImage;

    /// A smooth random texture (sum of sinusoids), shifted by `shift` pixels.
    fn texture(w: u32, h: u32, shift: [f64; 2]) -> StoredImage {
        let mut img = PhotoImage::new(w, h);
        for r in 0..h {
            for c in 0..w {
                let (x, y) = (c as f64 + 0.5 - shift[0], r as f64 + 0.5 - shift[1]);
                let v = |a: f64, b: f64, p: f64| {
                    (0.5 + 0.2 * (a * x + b * y + p).sin() + 0.15 * (b * x - a * y).cos()) as f32
                };
                img.set(c, r, [v(0.31, 0.17, 0.0), v(0.23, -0.29, 1.0), v(-0.13, 0.37, 2.0)]);
            }
        }
        // Quantise like a 16-bit photo so the store keeps it exact enough.
        StoredImage::from_image(&img)
    }

    #[test]
    fn finds_a_known_subpixel_shift() {
        let a = texture(64, 64, [0.0, 0.0]);
        let b = texture(64, 64, [2.3, -1.6]);
        let mut s = MatchScratch::new(BlockSpec { half_block: 5, radius: 4 });
        assert!(s.load_reference(&a, [32.0, 32.0]).unwrap() > 0.05);
        assert!(s.load_window(&b, [32.0, 32.0], [[1.0, 0.0], [0.0, 1.0]]));
        let m = s.search(true, false);
        assert!((m.offset[0] - 2.3).abs() < 0.15 && (m.offset[1] + 1.6).abs() < 0.15, "{m:?}");
        assert!(!m.on_border && m.cost < 0.2 * m.second);
        // Integer search with ties by centre colour lands on the nearest integer.
        let m = s.search(false, true);
        assert_eq!(m.offset, [2.0, -2.0]);
    }

    #[test]
    fn a_masked_search_compares_only_the_pixels_it_is_given() {
        // The reference block's right columns hold a bright bar that the other photo does not
        // show: the whole block is pulled by it, the masked block (left columns only) is not.
        let a = texture(64, 64, [0.0, 0.0]);
        let b = texture(64, 64, [2.3, -1.6]);
        let mut barred = PhotoImage::new(64, 64);
        for r in 0..64 {
            for c in 0..64 {
                let p = a.sample([c as f64 + 0.5, r as f64 + 0.5]).unwrap();
                barred.set(c, r, if c >= 34 { [1.0; 3] } else { p });
            }
        }
        let a = StoredImage::from_image(&barred);
        let spec = BlockSpec { half_block: 5, radius: 4 };
        let mut s = MatchScratch::new(spec);
        s.load_reference(&a, [32.0, 32.0]).unwrap();
        assert!(s.load_window(&b, [32.0, 32.0], [[1.0, 0.0], [0.0, 1.0]]));
        let n = 11;
        let mask: Vec<bool> = (0..n * n).map(|q| q % n < 7).collect();
        let m = s.search_masked(&mask, true, 0.01).unwrap();
        assert!((m.offset[0] - 2.3).abs() < 0.2 && (m.offset[1] + 1.6).abs() < 0.2, "{m:?}");
        // Too few pixels, or only flat ones, give no match.
        assert!(s.search_masked(&vec![false; n * n], true, 0.01).is_none());
        let bar: Vec<bool> = (0..n * n).map(|q| q % n >= 8).collect();
        assert!(s.search_masked(&bar, true, 0.01).is_none());
    }

    #[test]
    fn cost_ignores_a_brightness_offset_and_flat_blocks_report_no_texture() {
        let a = texture(48, 48, [0.0, 0.0]);
        let mut brighter = PhotoImage::new(48, 48);
        for r in 0..48 {
            for c in 0..48 {
                let p = a.sample([c as f64 + 0.5, r as f64 + 0.5]).unwrap();
                brighter.set(c, r, p.map(|v| v + 0.1));
            }
        }
        let b = StoredImage::from_image(&brighter);
        let mut s = MatchScratch::new(BlockSpec { half_block: 4, radius: 2 });
        s.load_reference(&a, [24.0, 24.0]).unwrap();
        assert!(s.load_window(&b, [24.0, 24.0], [[1.0, 0.0], [0.0, 1.0]]));
        let m = s.search(true, false);
        assert!(m.cost < 1e-7 && m.offset[0].abs() < 0.05 && m.offset[1].abs() < 0.05, "{m:?}");
        let flat = StoredImage::from_image(&PhotoImage::new(32, 32));
        assert!(s.load_reference(&flat, [16.0, 16.0]).unwrap() < 1e-6);
        // A window leaving the image is refused.
        assert!(!s.load_window(&b, [2.0, 24.0], [[1.0, 0.0], [0.0, 1.0]]));
    }
}
