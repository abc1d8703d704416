//! Compact copies of the photos for the correction, which must see several photos at once:
//! planar 8-bit channels for 8-bit photos (JPEG, 8-bit PNG; float images whose values are exact
//! multiples of 1/255), 16-bit otherwise, plus box-filtered half-resolution levels for the coarse-to-fine search. A
//! 20-megapixel photo takes 60 MB at 8 bits instead of 240 MB as `f32`. A copy may hold only
//! blocks of the photo (those around the correction's anchors, [`StoredPhoto::new_blocks`]): the
//! tiled colouring's global fit holds hundreds of photos that way.

use crate::projection::PhotoImage;
use crate::projection::photo::BilinearTaps;
use crate::projection::photo::Pixels;

/// The channels of one stored level.
#[derive(Debug, Clone, PartialEq)]
enum Planes {
    U8([Vec<u8>; 3]),
    U16([Vec<u16>; 3]),
}

/// Side of the square blocks a partial copy is made of, pixels of its level.
const BLOCK: usize = 16;

/// Which blocks of a window a partial copy holds: `slots[row * cols + col]` is the block's
/// place in the planes (each block `BLOCK` × `BLOCK`, row-major), `u32::MAX` when not held.
#[derive(Debug, Clone, PartialEq)]
struct BlockGrid {
    cols: usize,
    slots: Vec<u32>,
}

impl BlockGrid {
    #[inline]
    fn index(&self, c: usize, r: usize) -> Option<usize> {
        let s = self.slots[(r / BLOCK) * self.cols + c / BLOCK];
        (s != u32::MAX).then(|| s as usize * BLOCK * BLOCK + (r % BLOCK) * BLOCK + c % BLOCK)
    }
}

/// A region a partial copy must hold: at pyramid `level`, the pixels within `half` (per axis)
/// of `centre`, both in pixels of that level of the whole photo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub level: usize,
    pub centre: [f64; 2],
    pub half: [f64; 2],
}

/// One image level: planar R, G, B in 8 or 16 bits, of a window of the photo (the part the
/// model covers) whose top-left pixel is `origin`, whole or in blocks; sampling takes
/// full-image coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredImage {
    pub width: u32,
    pub height: u32,
    pub origin: [u32; 2],
    planes: Planes,
    /// `None`: every pixel of the window is held, row by row.
    blocks: Option<BlockGrid>,
}

impl StoredImage {
    /// Stores `img` in 8 bits when it is 8-bit (or float with every value an exact multiple of
    /// 1/255), else in 16 bits.
    pub fn from_image(img: &PhotoImage) -> StoredImage {
        Self::from_image_window(img, [0, 0], [img.width, img.height])
    }

    /// Stores the window of `img` at `origin` of `size` pixels (clamped to the image).
    pub fn from_image_window(img: &PhotoImage, origin: [u32; 2], size: [u32; 2]) -> StoredImage {
        let x0 = origin[0].min(img.width);
        let y0 = origin[1].min(img.height);
        let (w, h) = (size[0].min(img.width - x0), size[1].min(img.height - y0));
        let iw = img.width as usize;
        let (x0u, y0u, wu, hu) = (x0 as usize, y0 as usize, w as usize, h as usize);
        // Channel c of the window, row by row (each row a slice of the interleaved pixels).
        fn channel<T: Copy, U>(p: &[T], c: usize, win: [usize; 5], f: impl Fn(T) -> U) -> Vec<U> {
            let [iw, x0, y0, w, h] = win;
            let mut out = Vec::with_capacity(w * h);
            for r in y0..y0 + h {
                let row = &p[3 * (r * iw + x0)..3 * (r * iw + x0 + w)];
                out.extend(row.chunks_exact(3).map(|px| f(px[c])));
            }
            out
        }
        let win = [iw, x0u, y0u, wu, hu];
        let planes = match &img.pixels {
            Pixels::U8(p) => Planes::U8([0, 1, 2].map(|c| channel(p, c, win, |v| v))),
            Pixels::U16(p) => Planes::U16([0, 1, 2].map(|c| channel(p, c, win, |v| v))),
            // Exact 8-bit values are kept as bytes, else the image goes 16-bit.
            Pixels::F32(p) => {
                let exact8 = (y0u..y0u + hu).all(|r| {
                    p[3 * (r * iw + x0u)..3 * (r * iw + x0u + wu)].iter().all(|&v| {
                        let s = v.clamp(0.0, 1.0) * 255.0;
                        ((s + 0.5) as u8 as f32 - s).abs() < 1e-3
                    })
                });
                if exact8 {
                    Planes::U8([0, 1, 2].map(|c| channel(p, c, win, |v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)))
                } else {
                    Planes::U16([0, 1, 2].map(|c| channel(p, c, win, |v| (v.clamp(0.0, 1.0) * 65535.0 + 0.5) as u16)))
                }
            }
        };
        StoredImage { width: w, height: h, origin: [x0, y0], planes, blocks: None }
    }

    /// The blocks of level `level` of the window at `origin` (level 0, aligned to 2^level)
    /// whose level has `size` pixels that any of `footprints` touches: each block is made from
    /// its own level-0 pixels halved `level` times, so its values are those of the whole
    /// window's pyramid.
    fn blocks_of(img: &PhotoImage, origin: [u32; 2], level: usize, size: [u32; 2], footprints: &[Footprint]) -> Self {
        let (w, h) = (size[0] as usize, size[1] as usize);
        let (cols, rows) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
        let origin_l = [(origin[0] >> level) as f64, (origin[1] >> level) as f64];
        let mut wanted = vec![false; cols * rows];
        for f in footprints.iter().filter(|f| f.level == level) {
            // Bilinear taps reach one pixel beyond the sampled point.
            let span = |c: f64, o: f64, half: f64, n: usize| {
                let lo = (c - o - half - 1.0).floor();
                let hi = (c - o + half + 1.0).floor();
                (hi >= 0.0 && lo <= (n as f64 - 1.0) && n > 0)
                    .then(|| (lo.max(0.0) as usize / BLOCK, (hi as usize).min(n - 1) / BLOCK))
            };
            let (Some((c0, c1)), Some((r0, r1))) =
                (span(f.centre[0], origin_l[0], f.half[0], w), span(f.centre[1], origin_l[1], f.half[1], h))
            else {
                continue;
            };
            for r in r0..=r1 {
                wanted[r * cols + c0..=r * cols + c1].fill(true);
            }
        }
        let mut slots = vec![u32::MAX; cols * rows];
        let mut parts = Vec::new();
        for (j, _) in wanted.iter().enumerate().filter(|(_, w)| **w) {
            let (bx, by) = (j % cols * BLOCK, j / cols * BLOCK);
            let (bw, bh) = (BLOCK.min(w - bx), BLOCK.min(h - by));
            let mut part = StoredImage::from_image_window(
                img,
                [origin[0] + ((bx as u32) << level), origin[1] + ((by as u32) << level)],
                [(bw as u32) << level, (bh as u32) << level],
            );
            for _ in 0..level {
                part = part.half();
            }
            slots[j] = parts.len() as u32;
            parts.push(part);
        }
        // One sample type for all blocks: 16 bits if any block needs them (v / 255 = 257 v / 65535).
        let wide = parts.iter().any(|p| !p.is_8bit());
        let n = parts.len() * BLOCK * BLOCK;
        fn gather<T: Copy + Default>(
            parts: &[StoredImage],
            n: usize,
            get: impl Fn(&Planes, usize, usize) -> T,
        ) -> [Vec<T>; 3] {
            std::array::from_fn(|c| {
                let mut out = vec![T::default(); n];
                for (s, p) in parts.iter().enumerate() {
                    let (pw, ph) = (p.width as usize, p.height as usize);
                    for r in 0..ph.min(BLOCK) {
                        for x in 0..pw.min(BLOCK) {
                            out[s * BLOCK * BLOCK + r * BLOCK + x] = get(&p.planes, c, r * pw + x);
                        }
                    }
                }
                out
            })
        }
        let planes = if wide {
            Planes::U16(gather(&parts, n, |p, c, i| match p {
                Planes::U8(v) => v[c][i] as u16 * 257,
                Planes::U16(v) => v[c][i],
            }))
        } else {
            Planes::U8(gather(&parts, n, |p, c, i| match p {
                Planes::U8(v) => v[c][i],
                Planes::U16(v) => (v[c][i] / 257) as u8,
            }))
        };
        StoredImage {
            width: size[0],
            height: size[1],
            origin: [origin[0] >> level, origin[1] >> level],
            planes,
            blocks: Some(BlockGrid { cols, slots }),
        }
    }

    /// True when stored in 8 bits.
    pub fn is_8bit(&self) -> bool {
        matches!(self.planes, Planes::U8(_))
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        let grid = self.blocks.as_ref().map_or(0, |g| 4 * g.slots.len());
        grid + match &self.planes {
            Planes::U8(p) => p.iter().map(Vec::len).sum::<usize>(),
            Planes::U16(p) => 2 * p.iter().map(Vec::len).sum::<usize>(),
        }
    }

    /// The half-resolution level: each pixel the mean of a 2 × 2 block (an odd last row or
    /// column is repeated), so level-l coordinates are level-0 coordinates / 2^l (the origin
    /// must be even). Only of a whole window.
    pub fn half(&self) -> StoredImage {
        debug_assert!(self.blocks.is_none(), "a partial copy is not halved");
        if self.width == 0 || self.height == 0 {
            let planes = match &self.planes {
                Planes::U8(_) => Planes::U8(Default::default()),
                Planes::U16(_) => Planes::U16(Default::default()),
            };
            return StoredImage {
                width: 0,
                height: 0,
                origin: [self.origin[0] / 2, self.origin[1] / 2],
                planes,
                blocks: None,
            };
        }
        let (w, h) = ((self.width / 2).max(1), (self.height / 2).max(1));
        let (sw, sh) = (self.width as usize, self.height as usize);
        fn down<T: Copy + Into<u32>>(p: &[T], sw: usize, sh: usize, w: u32, h: u32, from: impl Fn(u32) -> T) -> Vec<T> {
            let mut out = Vec::with_capacity(w as usize * h as usize);
            for r in 0..h as usize {
                let a = &p[(2 * r).min(sh - 1) * sw..][..sw];
                let b = &p[(2 * r + 1).min(sh - 1) * sw..][..sw];
                for c in 0..w as usize {
                    let (c0, c1) = ((2 * c).min(sw - 1), (2 * c + 1).min(sw - 1));
                    let s: u32 = a[c0].into() + a[c1].into() + b[c0].into() + b[c1].into();
                    out.push(from((s + 2) / 4));
                }
            }
            out
        }
        let planes = match &self.planes {
            Planes::U8(p) => Planes::U8(p.each_ref().map(|c| down(c, sw, sh, w, h, |v| v as u8))),
            Planes::U16(p) => Planes::U16(p.each_ref().map(|c| down(c, sw, sh, w, h, |v| v as u16))),
        };
        StoredImage { width: w, height: h, origin: [self.origin[0] / 2, self.origin[1] / 2], planes, blocks: None }
    }

    /// Bilinear colour (0..1) at internal pixel coordinates of the whole photo, the same
    /// convention as [`PhotoImage::sample`]; `None` outside the stored window.
    #[inline]
    pub fn sample(&self, pixel: [f64; 2]) -> Option<[f32; 3]> {
        let local = [pixel[0] - self.origin[0] as f64, pixel[1] - self.origin[1] as f64];
        let (w, h) = (self.width as usize, self.height as usize);
        let t = match &self.blocks {
            None => BilinearTaps::new(w, h, local)?,
            Some(g) => BilinearTaps::new_mapped(w, h, local, |c, r| g.index(c, r))?,
        };
        Some(match &self.planes {
            Planes::U8(p) => p.each_ref().map(|c| t.apply_by(|i| c[i] as f32) * (1.0 / 255.0)),
            Planes::U16(p) => p.each_ref().map(|c| t.apply_by(|i| c[i] as f32) * (1.0 / 65535.0)),
        })
    }
}

/// A photo's stored levels: level l has 1/2^l of the resolution; only the levels asked for are
/// kept (level 0 always).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredPhoto {
    levels: Vec<Option<StoredImage>>,
}

impl StoredPhoto {
    /// Stores `img` and its levels in `keep` (level 0 is always kept).
    pub fn new(img: &PhotoImage, keep: &[usize]) -> StoredPhoto {
        Self::new_window(img, keep, [0, 0, img.width, img.height])
    }

    /// Stores the window `[x0, y0, x1, y1)` of `img` (grown outwards to multiples of 2^top, so
    /// every level's origin stays exact) and its levels in `keep`.
    pub fn new_window(img: &PhotoImage, keep: &[usize], window: [u32; 4]) -> StoredPhoto {
        let top = keep.iter().copied().max().unwrap_or(0);
        let align = 1u32 << top;
        let x0 = window[0].min(img.width) / align * align;
        let y0 = window[1].min(img.height) / align * align;
        let x1 = window[2].min(img.width).max(x0);
        let y1 = window[3].min(img.height).max(y0);
        let mut levels = Vec::with_capacity(top + 1);
        let mut current = StoredImage::from_image_window(img, [x0, y0], [x1 - x0, y1 - y0]);
        // Each level is moved into its slot once the next is made from it (no copy).
        for l in 0..top {
            let next = current.half();
            let level = std::mem::replace(&mut current, next);
            levels.push((l == 0 || keep.contains(&l)).then_some(level));
        }
        levels.push((top == 0 || keep.contains(&top)).then_some(current));
        StoredPhoto { levels }
    }

    /// Only the blocks of the window `[x0, y0, x1, y1)` (aligned as [`StoredPhoto::new_window`]
    /// aligns it) that `footprints` touch, at level 0 and level `top`: where the two hold a
    /// pixel, it is the value the whole window's copy has.
    pub fn new_blocks(img: &PhotoImage, window: [u32; 4], top: usize, footprints: &[Footprint]) -> StoredPhoto {
        let align = 1u32 << top;
        let x0 = window[0].min(img.width) / align * align;
        let y0 = window[1].min(img.height) / align * align;
        let x1 = window[2].min(img.width).max(x0);
        let y1 = window[3].min(img.height).max(y0);
        let mut size = [x1 - x0, y1 - y0];
        if size[0] == 0 || size[1] == 0 {
            return StoredPhoto::empty();
        }
        let mut levels = Vec::with_capacity(top + 1);
        for l in 0..=top {
            if l > 0 {
                size = size.map(|v| (v / 2).max(1));
            }
            levels.push((l == 0 || l == top).then(|| StoredImage::blocks_of(img, [x0, y0], l, size, footprints)));
        }
        StoredPhoto { levels }
    }

    /// A photo of which nothing is stored (one no point of a tile sees): sampling it finds
    /// nothing.
    pub fn empty() -> StoredPhoto {
        StoredPhoto {
            levels: vec![Some(StoredImage {
                width: 0,
                height: 0,
                origin: [0, 0],
                planes: Planes::U8([Vec::new(), Vec::new(), Vec::new()]),
                blocks: None,
            })],
        }
    }

    /// Level `l`, if kept.
    pub fn level(&self, l: usize) -> Option<&StoredImage> {
        self.levels.get(l).and_then(|x| x.as_ref())
    }

    /// Bytes held over all levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().flatten().map(|l| l.bytes()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: u32, h: u32, bits16: bool) -> PhotoImage {
        let mut img = PhotoImage::new(w, h);
        for r in 0..h {
            for c in 0..w {
                let q = |k: u32| {
                    let v = (k % 256) as f32 / 255.0;
                    if bits16 { v * 0.5 + 1.0 / 65535.0 } else { v }
                };
                img.set(c, r, [q(c + 3 * r), q(255 - c), q(7 * c + r)]);
            }
        }
        img
    }

    #[test]
    fn samples_like_the_planar_image_in_8_and_16_bits() {
        for bits16 in [false, true] {
            let img = ramp(37, 21, bits16);
            let s = StoredImage::from_image(&img);
            assert_eq!(s.is_8bit(), !bits16);
            for p in [[0.0, 0.0], [0.5, 0.5], [3.7, 9.2], [37.0, 21.0], [20.25, 4.75]] {
                let (a, b) = (img.sample(p).unwrap(), s.sample(p).unwrap());
                for c in 0..3 {
                    assert!((a[c] - b[c]).abs() < 2e-5, "{p:?}: {a:?} vs {b:?}");
                }
            }
            assert!(s.sample([-0.1, 3.0]).is_none() && s.sample([3.0, 21.1]).is_none());
        }
    }

    #[test]
    fn a_window_samples_like_the_whole_photo_inside_and_refuses_outside() {
        let img = ramp(64, 48, false);
        let photo = StoredPhoto::new_window(&img, &[2], [13, 9, 50, 40]);
        let (l0, l2) = (photo.level(0).unwrap(), photo.level(2).unwrap());
        assert_eq!(l0.origin, [12, 8]);
        assert_eq!(l2.origin, [3, 2]);
        let whole = StoredPhoto::new(&img, &[2]);
        for p in [[20.5, 20.5], [13.2, 9.9], [49.0, 39.5]] {
            assert_eq!(l0.sample(p), whole.level(0).unwrap().sample(p), "{p:?}");
        }
        for p in [[8.0, 20.0], [30.0, 44.0]] {
            assert!(l0.sample(p).is_none(), "{p:?}");
        }
        assert!(photo.bytes() < whole.bytes() / 2);
        // A photo that sees nothing keeps an empty window.
        let empty = StoredPhoto::new_window(&img, &[2, 3], [0, 0, 0, 0]);
        assert!(empty.level(0).unwrap().sample([1.0, 1.0]).is_none() && empty.level(3).is_some());
    }

    #[test]
    fn half_levels_average_blocks_and_keep_coordinates() {
        let img = ramp(40, 24, false);
        let photo = StoredPhoto::new(&img, &[2]);
        assert!(photo.level(1).is_none());
        let l2 = photo.level(2).unwrap();
        assert_eq!((l2.width, l2.height), (10, 6));
        // Level-2 pixel (3, 2) is the mean of level-0 pixels 12..16 × 8..12.
        let mut mean = 0.0;
        for r in 8..12 {
            for c in 12..16 {
                mean += img.get(c, r)[0] / 16.0;
            }
        }
        let got = l2.sample([3.5, 2.5]).unwrap()[0];
        assert!((got - mean).abs() < 1.0 / 255.0, "{got} vs {mean}");
    }

    #[test]
    fn blocks_hold_the_window_pyramid_values_around_their_footprints_only() {
        for bits16 in [false, true] {
            let img = ramp(160, 120, bits16);
            let window = [13, 9, 150, 111];
            let whole = StoredPhoto::new_window(&img, &[3], window);
            let fps = [
                Footprint { level: 0, centre: [60.3, 50.7], half: [9.0, 5.0] },
                Footprint { level: 0, centre: [140.0, 100.0], half: [3.0, 3.0] },
                Footprint { level: 3, centre: [8.0, 6.0], half: [2.5, 2.5] },
            ];
            let part = StoredPhoto::new_blocks(&img, window, 3, &fps);
            assert!(part.level(1).is_none() && part.level(2).is_none());
            for l in [0, 3] {
                let (a, b) = (whole.level(l).unwrap(), part.level(l).unwrap());
                assert_eq!((a.width, a.height, a.origin), (b.width, b.height, b.origin), "level {l}");
                assert_eq!(a.is_8bit(), b.is_8bit());
                // Inside each footprint, the same samples as the whole window.
                for f in fps.iter().filter(|f| f.level == l) {
                    for dy in [-1.0, -0.4, 0.0, 0.6, 1.0] {
                        for dx in [-1.0, -0.3, 0.0, 0.5, 1.0] {
                            let p = [f.centre[0] + dx * f.half[0], f.centre[1] + dy * f.half[1]];
                            assert_eq!(a.sample(p), b.sample(p), "level {l} at {p:?}");
                            assert!(b.sample(p).is_some());
                        }
                    }
                }
            }
            // Far from every footprint, nothing is held.
            assert!(part.level(0).unwrap().sample([20.0, 100.0]).is_none());
            assert!(part.level(0).unwrap().sample([100.0, 20.0]).is_none());
            assert!(part.bytes() < whole.bytes() / 2, "{} vs {}", part.bytes(), whole.bytes());
            // A window of nothing holds nothing.
            assert!(
                StoredPhoto::new_blocks(&img, [0, 0, 0, 0], 3, &fps).level(0).unwrap().sample([1.0, 1.0]).is_none()
            );
        }
    }
}
