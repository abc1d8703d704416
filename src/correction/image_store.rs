//! Compact copies of the photos for the correction, which must see several photos at once:
//! planar 8-bit channels when the photo's values are exactly 8-bit (JPEG, 8-bit PNG), 16-bit
//! otherwise, plus box-filtered half-resolution levels for the coarse-to-fine search. A
//! 20-megapixel photo takes 60 MB at 8 bits instead of 240 MB as `f32`.

use crate::projection::PlanarImage;
use crate::projection::photo::BilinearTaps;

/// The channels of one stored level.
#[derive(Debug, Clone, PartialEq)]
enum Planes {
    U8([Vec<u8>; 3]),
    U16([Vec<u16>; 3]),
}

/// One image level: planar R, G, B in 8 or 16 bits.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredImage {
    pub width: u32,
    pub height: u32,
    planes: Planes,
}

impl StoredImage {
    /// Stores `img` in 8 bits when every value is an exact multiple of 1/255, else in 16 bits.
    pub fn from_planar(img: &PlanarImage) -> StoredImage {
        let exact8 = |p: &[f32]| p.iter().all(|&v| ((v * 255.0).round() - v * 255.0).abs() < 1e-3);
        let planes = if exact8(&img.r) && exact8(&img.g) && exact8(&img.b) {
            let q = |p: &[f32]| p.iter().map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
            Planes::U8([q(&img.r), q(&img.g), q(&img.b)])
        } else {
            let q = |p: &[f32]| p.iter().map(|&v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16).collect();
            Planes::U16([q(&img.r), q(&img.g), q(&img.b)])
        };
        StoredImage { width: img.width, height: img.height, planes }
    }

    /// True when stored in 8 bits.
    pub fn is_8bit(&self) -> bool {
        matches!(self.planes, Planes::U8(_))
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        let n = self.width as usize * self.height as usize * 3;
        if self.is_8bit() { n } else { 2 * n }
    }

    /// The half-resolution level: each pixel the mean of a 2 × 2 block (the last row or column
    /// of an odd size is dropped), so level-l coordinates are level-0 coordinates / 2^l.
    pub fn half(&self) -> StoredImage {
        let (w, h) = ((self.width / 2).max(1), (self.height / 2).max(1));
        let (sw, sh) = (self.width as usize, self.height as usize);
        let idx = |c: usize, r: usize| r.min(sh - 1) * sw + c.min(sw - 1);
        fn down<T: Copy + Into<u32>>(
            p: &[T],
            w: u32,
            h: u32,
            idx: &dyn Fn(usize, usize) -> usize,
            from: impl Fn(u32) -> T,
        ) -> Vec<T> {
            let mut out = Vec::with_capacity(w as usize * h as usize);
            for r in 0..h as usize {
                for c in 0..w as usize {
                    let s: u32 =
                        [idx(2 * c, 2 * r), idx(2 * c + 1, 2 * r), idx(2 * c, 2 * r + 1), idx(2 * c + 1, 2 * r + 1)]
                            .iter()
                            .map(|&i| p[i].into())
                            .sum();
                    out.push(from((s + 2) / 4));
                }
            }
            out
        }
        let planes = match &self.planes {
            Planes::U8(p) => Planes::U8(p.each_ref().map(|c| down(c, w, h, &idx, |v| v as u8))),
            Planes::U16(p) => Planes::U16(p.each_ref().map(|c| down(c, w, h, &idx, |v| v as u16))),
        };
        StoredImage { width: w, height: h, planes }
    }

    /// Bilinear colour (0..1) at internal pixel coordinates, the same convention as
    /// [`PlanarImage::sample`]; `None` outside [0, W] × [0, H].
    #[inline]
    pub fn sample(&self, pixel: [f64; 2]) -> Option<[f32; 3]> {
        let t = BilinearTaps::new(self.width as usize, self.height as usize, pixel)?;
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
    pub fn new(img: &PlanarImage, keep: &[usize]) -> StoredPhoto {
        let top = keep.iter().copied().max().unwrap_or(0);
        let mut levels = Vec::with_capacity(top + 1);
        let mut current = StoredImage::from_planar(img);
        for l in 0..=top {
            let next = (l < top).then(|| current.half());
            levels.push((l == 0 || keep.contains(&l)).then(|| current.clone()));
            match next {
                Some(n) => current = n,
                None => break,
            }
        }
        StoredPhoto { levels }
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

    fn ramp(w: u32, h: u32, bits16: bool) -> PlanarImage {
        let mut img = PlanarImage::new(w, h);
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
            let s = StoredImage::from_planar(&img);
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
}
