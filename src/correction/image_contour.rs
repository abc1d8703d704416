//! Silhouette evidence without a mask: the photo's own edge across the projected occluding
//! contour. Where the scan's outline, projected with a photo's camera, is an occluding contour,
//! the photo shows an edge between the object and what lies behind it; where that edge is clear,
//! its distance along the outline's normal is the same kind of sample a mask gives
//! ([`super::silhouette`]): n · e = offset, an absolute cue photo-consistency cannot give (it
//! sees only how the photos differ, not their common motion).
//!
//! At each outline pixel (the same pixels, normals and open-border exclusion as the mask path)
//! the colour profile across the outline is read within the search radius, averaged over three
//! lines along the outline and smoothed (Gaussian, σ = 1 pixel); its colour gradient gives the
//! candidate edge. A sample is kept only where the edge is confident:
//!
//! - **above the noise**: the colour step across it is at least [`MIN_STEP_NOISE`] times the
//!   photo's noise (estimated from the image itself);
//! - **the outermost clear edge**: texture lies inside the contour, background beyond it, so the
//!   contour is the first gradient peak from outside in whose step is above the noise; it must
//!   reach [`MIN_PEAK_RATIO`] of the strongest gradient along the profile (texture inside);
//! - **background beyond it**: the profile beyond the edge (out to the search radius) stays
//!   within a tenth of the step of the colour just outside it; that colour lies within the
//!   robust spread of the photo's background (the median outside colour of the candidates)
//!   and the inside colour beyond it: the contrast has the sign of object against background;
//! - **not the object behind itself**: the search stops where the ray along the normal meets the
//!   scan again (another part of the object behind the contour), and at the first uncovered
//!   pixel inside (a thin part), so the edge found is this contour's.
//!
//! Then, as with masks, only the samples that agree with their photo's robust consensus (a smooth
//! field fitted to them alone) are kept.

use super::photo_field::PhotoField;
use super::silhouette::{Silhouette, SilhouetteSample, consistent_samples, covered, outline_pixels, outward_normal};
use crate::projection::{DepthBuffer, PhotoImage};

/// Profile step along the normal, pixels.
const STEP: f64 = 0.5;
/// σ of the Gaussian smoothing of the profile, pixels.
const SMOOTH_PX: f64 = 1.0;
/// Distance from the edge at which its two sides are read, pixels (3 σ of the smoothing).
const SIDE_PX: f64 = 3.0 * SMOOTH_PX;
/// The colour step across a kept edge, in units of the photo's noise σ.
const MIN_STEP_NOISE: f64 = 12.0;
/// The contour's gradient against the strongest along the profile (texture inside it), at least.
const MIN_PEAK_RATIO: f64 = 1.0 / 3.0;
/// How far the background beyond the edge may vary, relative to the step across the edge.
const MAX_BACKGROUND_VARIATION: f64 = 0.1;

/// The photo's noise σ (0..1 units): the robust spread of each pixel against the mean of its
/// horizontal neighbours, over a regular sample of pixels and the three channels (flat regions
/// dominate the median; texture only raises it). At least a quarter of an 8-bit step.
pub fn image_noise(image: &PhotoImage) -> f64 {
    let (w, h) = (image.width, image.height);
    let floor = 0.25 / 255.0;
    if w < 3 || h < 1 {
        return floor;
    }
    let n = w as u64 * h as u64;
    let stride = ((n / 40_000) as f64).sqrt().floor().max(1.0) as u32;
    let mut d = Vec::new();
    for r in (0..h).step_by(stride as usize) {
        for c in (1..w - 1).step_by(stride as usize) {
            let (a, b, m) = (image.get(c - 1, r), image.get(c + 1, r), image.get(c, r));
            for ch in 0..3 {
                d.push((m[ch] as f64 - 0.5 * (a[ch] as f64 + b[ch] as f64)).abs());
            }
        }
    }
    if d.is_empty() {
        return floor;
    }
    let mid = d.len() / 2;
    let (_, med, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    // m − (a + b) / 2 has σ √1.5 for white noise; the median of |N(0, s)| is 0.6745 s.
    (*med / (0.6745 * 1.5f64.sqrt())).max(floor)
}

/// One candidate edge before the photo-wide checks.
struct Candidate {
    sample: SilhouetteSample,
    inside: [f64; 3],
    outside: [f64; 3],
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Silhouette samples of the projected outline of `depth` against the edges of `image` (same
/// size, no mask needed), looking up to `max_px` pixels along the normal, skipping pixels within
/// `max_px` of the image border and where `open_border` is set; at most `max_samples` outline
/// pixels tried, spread evenly; only confident edges (see the module), then only those that
/// agree with the photo's robust consensus. `inconsistent` counts the candidates dropped by the
/// photo-wide checks and the consensus.
pub fn contour_samples(
    depth: &DepthBuffer,
    image: &PhotoImage,
    max_px: f64,
    max_samples: usize,
    open_border: Option<&[bool]>,
) -> Silhouette {
    let (w, h) = (depth.width as usize, depth.height as usize);
    if image.width != depth.width
        || image.height != depth.height
        || w < 8
        || h < 8
        || !(max_px > 2.0 * SIDE_PX)
        || open_border.is_some_and(|b| b.len() != w * h)
    {
        return Silhouette::default();
    }
    let noise = image_noise(image);
    let margin = max_px.ceil() as isize + 4;
    let (outline, open) = outline_pixels(depth, margin, open_border);
    let stride = outline.len().div_ceil(max_samples.max(1)).max(1);
    let steps = (max_px / STEP).ceil() as isize;
    let n = (2 * steps + 1) as usize;
    let t_of = |i: usize| (i as isize - steps) as f64 * STEP;
    // Gaussian kernel on the profile's grid, out to 3 σ.
    let half = (3.0 * SMOOTH_PX / STEP).ceil() as isize;
    let kernel: Vec<f64> = (-half..=half).map(|j| (-0.5 * (j as f64 * STEP / SMOOTH_PX).powi(2)).exp()).collect();
    let ksum: f64 = kernel.iter().sum();
    let side = (SIDE_PX / STEP).round() as usize;
    let mut candidates = Vec::new();
    let mut raw = vec![[0.0f64; 3]; n];
    let mut smooth = vec![[0.0f64; 3]; n];
    let mut grad = vec![0.0f64; n];
    'outline: for &(c, r) in outline.iter().step_by(stride) {
        let Some([nx, ny]) = outward_normal(depth, c, r) else { continue };
        let (x, y) = (c as f64 + 0.5, r as f64 + 0.5);
        let (tx, ty) = (-ny, nx);
        // Where the search stops: outward, where the ray meets the scan again after leaving it;
        // inward, at the first uncovered pixel.
        let pixel_at = |t: f64| ((x + t * nx).floor() as isize, (y + t * ny).floor() as isize);
        let (mut lo, mut hi) = (0usize, n - 1);
        let mut left = false;
        for i in steps as usize..n {
            let (pc, pr) = pixel_at(t_of(i));
            let cov = covered(depth, pc, pr);
            if !cov {
                left = true;
            } else if left {
                hi = i.saturating_sub((1.0 / STEP) as usize + 1);
                break;
            }
        }
        for i in (0..steps as usize).rev() {
            let (pc, pr) = pixel_at(t_of(i));
            if !covered(depth, pc, pr) {
                lo = i + (1.0 / STEP) as usize + 1;
                break;
            }
        }
        if hi <= lo + 4 * side {
            continue;
        }
        for (i, v) in raw.iter_mut().enumerate().take(hi + 1).skip(lo) {
            let t = t_of(i);
            let mut sum = [0.0f64; 3];
            for s in [-1.0, 0.0, 1.0] {
                let Some(col) = image.sample([x + t * nx + s * tx, y + t * ny + s * ty]) else { continue 'outline };
                for ch in 0..3 {
                    sum[ch] += col[ch] as f64 / 3.0;
                }
            }
            *v = sum;
        }
        // Smoothing, the ends replicated.
        for i in lo..=hi {
            let mut s = [0.0f64; 3];
            for (kj, &kw) in kernel.iter().enumerate() {
                let j = (i as isize + kj as isize - half).clamp(lo as isize, hi as isize) as usize;
                for ch in 0..3 {
                    s[ch] += kw * raw[j][ch];
                }
            }
            smooth[i] = s.map(|v| v / ksum);
        }
        for i in lo + 1..hi {
            grad[i] = dist(smooth[i + 1], smooth[i - 1]) / (2.0 * STEP);
        }
        // The contour is the outermost clear edge (texture lies inside it, background beyond):
        // the first local maximum of the gradient from outside in, away from the ends (a ramp
        // cut by the range is not an edge), whose colour step is well above the noise.
        let (a, b) = (lo + side, hi - side);
        let step_at = |i: usize| dist(smooth[i - side], smooth[i + side]);
        let Some(peak) = (a..=b)
            .rev()
            .find(|&i| grad[i] >= grad[i - 1] && grad[i] > grad[i + 1] && step_at(i) >= MIN_STEP_NOISE * noise)
        else {
            continue;
        };
        let g1 = grad[peak];
        // Not much weaker than the strongest texture inside (where it is, a weak contour may be
        // lost in it).
        let strongest = (lo + 1..hi).map(|i| grad[i]).fold(0.0, f64::max);
        if g1 < MIN_PEAK_RATIO * strongest {
            continue;
        }
        let (inside, outside) = (smooth[peak - side], smooth[peak + side]);
        let step = step_at(peak);
        // Background beyond the edge, out to the end of the search.
        let allowed = MAX_BACKGROUND_VARIATION * step + 3.0 * noise;
        if (peak + side..=hi).any(|i| dist(smooth[i], outside) > allowed) {
            continue;
        }
        // Sub-pixel: the parabola through the peak and its neighbours.
        let (gm, gp) = (grad[peak - 1], grad[peak + 1]);
        let denom = gm - 2.0 * g1 + gp;
        let frac = if denom < 0.0 { (0.5 * (gm - gp) / denom).clamp(-0.5, 0.5) } else { 0.0 };
        let t = t_of(peak) + frac * STEP;
        // As with masks: an outline pixel's centre lies on average half of max(|nx|, |ny|)
        // inside the true outline.
        let offset = t - 0.5 * nx.abs().max(ny.abs());
        candidates.push(Candidate {
            sample: SilhouetteSample {
                pixel: [x as f32, y as f32],
                normal: [nx as f32, ny as f32],
                offset: offset as f32,
            },
            inside,
            outside,
        });
    }
    let found = candidates.len();
    // Object against background: the photo's background is the median outside colour of the
    // candidates; a candidate's outside colour must lie within the robust spread of the
    // outside colours about it (3 σ, at least 3 noise σ), and its inside colour beyond that and
    // a step away from it, as for the step itself.
    let background: [f64; 3] = std::array::from_fn(|ch| {
        let mut v: Vec<f64> = candidates.iter().map(|c| c.outside[ch]).collect();
        if v.is_empty() {
            return 0.0;
        }
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f64::total_cmp).1
    });
    let mut spread: Vec<f64> = candidates.iter().map(|c| dist(c.outside, background)).collect();
    let spread = if spread.is_empty() {
        0.0
    } else {
        let mid = spread.len() / 2;
        1.4826 * *spread.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let near = (3.0 * spread).max(3.0 * noise);
    let kept: Vec<SilhouetteSample> = candidates
        .into_iter()
        .filter(|c| {
            let (o, i) = (dist(c.outside, background), dist(c.inside, background));
            o <= near && i > near.max(MIN_STEP_NOISE * noise) && i > o
        })
        .map(|c| c.sample)
        .collect();
    let samples = consistent_samples(kept, &PhotoField::zero(depth.width, depth.height));
    Silhouette { inconsistent: found - samples.len(), samples, open_border: open }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disc scene: the depth buffer covers a disc of radius 40 at (80, 60); the photo shows a
    /// disc of the same radius moved by `shift`, striped (vertical bands) on a grey background,
    /// with seeded noise.
    fn scene(shift: [f64; 2], noise: f64) -> (DepthBuffer, PhotoImage) {
        let (w, h) = (160u32, 120u32);
        let mut depth = DepthBuffer::new(w, h);
        let mut img = PhotoImage::new(w, h);
        let mut rng = crate::synthetic::Rng::new(7);
        for row in 0..h {
            for col in 0..w {
                let (x, y) = (col as f64 + 0.5, row as f64 + 0.5);
                if (x - 80.0).hypot(y - 60.0) < 40.0 {
                    depth.depth[(row * w + col) as usize] = 1.0;
                }
                let mut rgb = [0.0f64; 3];
                for a in 0..8 {
                    for b in 0..8 {
                        let (sx, sy) = (col as f64 + (a as f64 + 0.5) / 8.0, row as f64 + (b as f64 + 0.5) / 8.0);
                        let inside = (sx - 80.0 - shift[0]).hypot(sy - 60.0 - shift[1]) < 40.0;
                        let v = if inside {
                            let band = ((sx - shift[0]) / 6.0).floor() as i64 % 2 == 0;
                            if band { [0.85, 0.7, 0.3] } else { [0.15, 0.1, 0.05] }
                        } else {
                            [0.5, 0.5, 0.5]
                        };
                        for ch in 0..3 {
                            rgb[ch] += v[ch] / 64.0;
                        }
                    }
                }
                let c = rgb.map(|v| (v + noise * rng.normal()) as f32);
                img.set(col, row, c);
            }
        }
        (depth, img)
    }

    #[test]
    fn finds_a_known_outline_offset_from_the_image_alone() {
        let (depth, img) = scene([2.5, -1.5], 0.005);
        let noise = image_noise(&img);
        assert!(noise > 0.003 && noise < 0.008, "noise {noise}");
        let sil = contour_samples(&depth, &img, 12.0, 10_000, None);
        assert!(sil.samples.len() > 100, "{} samples", sil.samples.len());
        let e = crate::correction::silhouette::shift_from_samples(&sil.samples);
        assert!((e[0] - 2.5).abs() < 0.2 && (e[1] + 1.5).abs() < 0.2, "{e:?}");
    }

    #[test]
    fn no_edge_no_sample() {
        // A photo of the background alone: nothing to see, nothing emitted.
        let (depth, _) = scene([0.0, 0.0], 0.005);
        let mut img = PhotoImage::new(160, 120);
        for row in 0..120 {
            for col in 0..160 {
                img.set(col, row, [0.5, 0.5, 0.5]);
            }
        }
        assert!(contour_samples(&depth, &img, 12.0, 10_000, None).samples.is_empty());
        // A photo of another size is not read.
        let small = PhotoImage::new(80, 60);
        assert_eq!(contour_samples(&depth, &small, 12.0, 10_000, None), Silhouette::default());
    }
}
