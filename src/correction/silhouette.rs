//! Silhouette offsets: where the scan's outline, projected with a photo's camera, lies against
//! the photo's mask. Photo-consistency cannot see an error that moves every photo alike (a
//! common scale of the camera rig, a small slip of the whole registration), but the outline
//! can: along the outline's outward normal n, the camera error e at an outline pixel satisfies
//! n · e = the signed distance from the projected outline to the mask's edge.
//!
//! Only occluding contours count. A scan is almost never closed (the underside stood on a
//! turntable, the mouth of a vase, holes) while a photo's mask covers the whole object, so the
//! projected border of an open mesh lies inside the mask by whatever the scan is missing: those
//! outline pixels (within a few pixels of a projected boundary edge of the mesh) are not samples.
//! Of the rest, samples that disagree with the robust consensus of their photo (a smooth field
//! fitted to them alone) are dropped too.

use nalgebra::{SMatrix, SVector};

use super::photo_field::{FIELD_PARAMS, PhotoField};
use crate::camera::Camera;
use crate::projection::DepthBuffer;

/// One outline pixel of the projected scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteSample {
    /// The outline pixel's centre (internal convention).
    pub pixel: [f32; 2],
    /// Outward unit normal of the projected outline.
    pub normal: [f32; 2],
    /// Distance along `normal` from the projected outline to the mask's edge (positive where
    /// the mask reaches beyond the projected outline).
    pub offset: f32,
}

/// A photo's silhouette samples and what was left out.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Silhouette {
    pub samples: Vec<SilhouetteSample>,
    /// Outline pixels left out as the projected border of the open scan (not a contour).
    pub open_border: usize,
    /// Samples dropped as disagreeing with the photo's robust consensus.
    pub inconsistent: usize,
}

/// Pixels within `radius` of the projection of a mesh boundary edge (`edges` of `points`) in
/// `camera`'s `width` × `height` image: where the scan's outline is its own border, not a
/// contour of the object. Edges behind the camera are skipped.
pub fn open_border_band(camera: &Camera, points: &[[f64; 3]], edges: &[[u32; 2]], radius: f64) -> Vec<bool> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut band = vec![false; w * h];
    let r = radius.max(0.0).ceil() as isize;
    let mut mark = |x: f64, y: f64| {
        let (c, rr) = (x.floor() as isize, y.floor() as isize);
        for dr in -r..=r {
            for dc in -r..=r {
                let (cc, rw) = (c + dc, rr + dr);
                if cc >= 0 && rw >= 0 && (cc as usize) < w && (rw as usize) < h {
                    band[rw as usize * w + cc as usize] = true;
                }
            }
        }
    };
    for e in edges {
        let (Some(a), Some(b)) = (camera.project(points[e[0] as usize]), camera.project(points[e[1] as usize])) else {
            continue;
        };
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        if !len.is_finite() || len > (w + h) as f64 {
            continue;
        }
        // Steps of at most half a pixel, so the band has no gaps.
        let steps = (2.0 * len).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            mark(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
        }
    }
    band
}

/// Samples of the projected outline of `depth` (covered pixels next to background) against
/// the 8-bit `mask` (white = object, same size; its 0.5 level is 127.5), looking up to `max_px`
/// pixels along the normal and skipping pixels within `max_px` of the image border and pixels
/// where `open_border` (the scan's own border, from [`open_border_band`]) is set; at most
/// `max_samples`, spread evenly along the outline; then only those that agree with their
/// photo's robust consensus ([`consistent_samples`]).
pub fn silhouette_samples(
    depth: &DepthBuffer,
    mask: &[u8],
    max_px: f64,
    max_samples: usize,
    open_border: Option<&[bool]>,
) -> Silhouette {
    silhouette_samples_reaching(depth, mask, max_px, max_px, max_samples, open_border)
}

/// [`silhouette_samples`], and where the mask's edge is not within `max_px` of an outline
/// pixel, looked for again up to `reach_px` (the widest search a photo may get): a photo off by
/// more than `max_px` then keeps all its samples, not only those whose offset happens to lie
/// within `max_px` (a biased subset, whose held-out part vouches for the same bias). Samples
/// found within `max_px` are the same whatever `reach_px` is.
pub fn silhouette_samples_reaching(
    depth: &DepthBuffer,
    mask: &[u8],
    max_px: f64,
    reach_px: f64,
    max_samples: usize,
    open_border: Option<&[bool]>,
) -> Silhouette {
    let (w, h) = (depth.width as usize, depth.height as usize);
    if mask.len() != w * h || w < 8 || h < 8 || open_border.is_some_and(|b| b.len() != w * h) {
        return Silhouette::default();
    }
    let margin = max_px.ceil() as isize + 4;
    let (outline, open) = outline_pixels(depth, margin, open_border);
    let stride = outline.len().div_ceil(max_samples.max(1)).max(1);
    let mask_at = |x: f64, y: f64| {
        let (cx, cy) = ((x - 0.5).clamp(0.0, (w - 1) as f64), (y - 0.5).clamp(0.0, (h - 1) as f64));
        let (c0, r0) = ((cx.floor() as usize).min(w - 2), (cy.floor() as usize).min(h - 2));
        let (fx, fy) = (cx - c0 as f64, cy - r0 as f64);
        let m = |c: usize, r: usize| mask[r * w + c] as f64 * (1.0 / 255.0);
        (1.0 - fy) * ((1.0 - fx) * m(c0, r0) + fx * m(c0 + 1, r0))
            + fy * ((1.0 - fx) * m(c0, r0 + 1) + fx * m(c0 + 1, r0 + 1))
    };
    let mut out = Vec::new();
    for &(c, r) in outline.iter().step_by(stride) {
        let Some([nx, ny]) = outward_normal(depth, c, r) else { continue };
        let (x, y) = (c as f64 + 0.5, r as f64 + 0.5);
        let at = |t: f64| mask_at(x + t * nx, y + t * ny) - 0.5;
        // March both ways from the pixel for the mask's 0.5 crossing nearest to it, within
        // `max_px`, else within `reach_px`.
        let crossing = |reach: f64| {
            if at(-reach) <= 0.0 || at(reach) >= 0.0 {
                return None;
            }
            let step = 0.25;
            let steps = (reach / step).ceil() as i32;
            for k in 0..steps {
                for sign in [1.0, -1.0] {
                    let (t0, t1) = (sign * k as f64 * step, sign * (k + 1) as f64 * step);
                    let (a, b) = (at(t0), at(t1));
                    if (a > 0.0) != (b > 0.0) {
                        return Some(t0 + (t1 - t0) * a / (a - b));
                    }
                }
            }
            None
        };
        let Some(t) = crossing(max_px).or_else(|| (reach_px > max_px).then(|| crossing(reach_px)).flatten()) else {
            continue;
        };
        // Outline pixels are covered pixels whose centre lies within max(|nx|, |ny|) of the
        // true outline, uniformly: on average half of it inside.
        let offset = t - 0.5 * nx.abs().max(ny.abs());
        out.push(SilhouetteSample {
            pixel: [x as f32, y as f32],
            normal: [nx as f32, ny as f32],
            offset: offset as f32,
        });
    }
    let found = out.len();
    let samples = consistent_samples(out, &PhotoField::zero(depth.width, depth.height));
    Silhouette { inconsistent: found - samples.len(), samples, open_border: open }
}

/// Whether pixel (c, r) of `depth` is covered by the scan (outside the image: not covered).
#[inline]
pub(crate) fn covered(depth: &DepthBuffer, c: isize, r: isize) -> bool {
    let (w, h) = (depth.width as usize, depth.height as usize);
    c >= 0 && r >= 0 && (c as usize) < w && (r as usize) < h && depth.depth[r as usize * w + c as usize].is_finite()
}

/// The projected outline of `depth`: covered pixels next to an uncovered one, at least `margin`
/// pixels from the image border, in row order; those where `open_border` is set (the scan's own
/// border) are only counted (the second value).
pub(crate) fn outline_pixels(
    depth: &DepthBuffer,
    margin: isize,
    open_border: Option<&[bool]>,
) -> (Vec<(isize, isize)>, usize) {
    let (w, h) = (depth.width as usize, depth.height as usize);
    let cov = |c: isize, r: isize| covered(depth, c, r);
    let mut outline = Vec::new();
    let mut open = 0;
    for r in margin..h as isize - margin {
        for c in margin..w as isize - margin {
            if cov(c, r) && (!cov(c - 1, r) || !cov(c + 1, r) || !cov(c, r - 1) || !cov(c, r + 1)) {
                if open_border.is_some_and(|b| b[r as usize * w + c as usize]) {
                    open += 1;
                } else {
                    outline.push((c, r));
                }
            }
        }
    }
    (outline, open)
}

/// Radius of the disc [`outward_normal`] reads, pixels.
const NORMAL_RADIUS: isize = 5;

/// The outward unit normal of the outline at pixel (c, r): the mean direction to the uncovered
/// pixels of the disc of radius [`NORMAL_RADIUS`] about it (`None` where they balance out).
pub(crate) fn outward_normal(depth: &DepthBuffer, c: isize, r: isize) -> Option<[f64; 2]> {
    let (mut nx, mut ny) = (0.0f64, 0.0f64);
    let rr = NORMAL_RADIUS;
    for dr in -rr..=rr {
        for dc in -rr..=rr {
            if dc * dc + dr * dr <= rr * rr && !covered(depth, c + dc, r + dr) {
                nx += dc as f64;
                ny += dr as f64;
            }
        }
    }
    let len = (nx * nx + ny * ny).sqrt();
    (len >= 1e-9).then(|| [nx / len, ny / len])
}

/// The samples that agree with their photo's consensus: a smooth field (the correction's own
/// model, `field`'s normalisation) fitted to the samples alone by iteratively reweighted least
/// squares (Tukey weights, cut-off 4.7 robust σ); samples whose residual exceeds
/// max(3 σ, 0.75 px) are dropped, σ = 1.4826 × the median absolute residual. Fewer than 3 samples
/// per parameter are too few to judge: they are all dropped.
pub fn consistent_samples(samples: Vec<SilhouetteSample>, field: &PhotoField) -> Vec<SilhouetteSample> {
    if samples.len() < 3 * FIELD_PARAMS {
        return Vec::new();
    }
    let rows: Vec<(SVector<f64, FIELD_PARAMS>, f64)> = samples
        .iter()
        .map(|s| {
            let b = field.basis([s.pixel[0] as f64, s.pixel[1] as f64]);
            let (nx, ny) = (s.normal[0] as f64, s.normal[1] as f64);
            (SVector::from_fn(|p, _| nx * b[0][p] + ny * b[1][p]), s.offset as f64)
        })
        .collect();
    let mut weights = vec![1.0f64; rows.len()];
    let mut residuals = vec![0.0f64; rows.len()];
    let mut sigma = f64::INFINITY;
    for _ in 0..6 {
        let mut ata = SMatrix::<f64, FIELD_PARAMS, FIELD_PARAMS>::zeros();
        let mut atb = SVector::<f64, FIELD_PARAMS>::zeros();
        for ((a, b), &w) in rows.iter().zip(&weights) {
            ata += a * a.transpose() * w;
            atb += a * (w * b);
        }
        let ridge = 1e-6 * ata.trace() / FIELD_PARAMS as f64 + 1e-12;
        for i in 0..FIELD_PARAMS {
            ata[(i, i)] += ridge;
        }
        let Some(chol) = ata.cholesky() else { return Vec::new() };
        let x = chol.solve(&atb);
        for ((a, b), r) in rows.iter().zip(residuals.iter_mut()) {
            *r = a.dot(&x) - b;
        }
        let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
        abs.sort_unstable_by(f64::total_cmp);
        sigma = (1.4826 * abs[abs.len() / 2]).max(0.05);
        let cut = 4.7 * sigma;
        for (w, r) in weights.iter_mut().zip(&residuals) {
            let u = r / cut;
            *w = if u.abs() < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
        }
    }
    let limit = (3.0 * sigma).max(0.75);
    samples.into_iter().zip(&residuals).filter(|(_, r)| r.abs() <= limit).map(|(s, _)| s).collect()
}

/// Test helper: the least-squares shift e of an outline from its samples' n · e = offset.
#[cfg(test)]
pub(crate) fn shift_from_samples(samples: &[SilhouetteSample]) -> [f64; 2] {
    let (mut a, mut b) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    for s in samples {
        let n = [s.normal[0] as f64, s.normal[1] as f64];
        for i in 0..2 {
            b[i] += n[i] * s.offset as f64;
            for j in 0..2 {
                a[i][j] += n[i] * n[j];
            }
        }
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    [(a[1][1] * b[0] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disc of radius `r` at `centre`: the depth buffer's coverage, or a supersampled mask.
    fn disc(w: u32, h: u32, centre: [f64; 2], r: f64, soft: bool) -> Vec<f32> {
        let mut out = vec![0.0; (w * h) as usize];
        for row in 0..h {
            for col in 0..w {
                let s = if soft { 8 } else { 1 };
                let mut hits = 0;
                for a in 0..s {
                    for b in 0..s {
                        let x = col as f64 + (a as f64 + 0.5) / s as f64;
                        let y = row as f64 + (b as f64 + 0.5) / s as f64;
                        hits += ((x - centre[0]).hypot(y - centre[1]) < r) as usize;
                    }
                }
                out[(row * w + col) as usize] = hits as f32 / (s * s) as f32;
            }
        }
        out
    }

    /// A disc of `radius` at `centre` drawn into a depth buffer, and its mask moved by `shift` px.
    fn disc_scene(w: u32, h: u32, centre: [f64; 2], radius: f64, shift: [f64; 2]) -> (DepthBuffer, Vec<u8>) {
        let mut depth = DepthBuffer::new(w, h);
        for (i, v) in disc(w, h, centre, radius, false).iter().enumerate() {
            if *v > 0.5 {
                depth.depth[i] = 1.0;
            }
        }
        let moved = [centre[0] + shift[0], centre[1] + shift[1]];
        let mask = disc(w, h, moved, radius, true).iter().map(|&v| crate::projection::photo::mask_byte(v)).collect();
        (depth, mask)
    }

    #[test]
    fn measures_a_known_outline_offset() {
        // The mask is the same disc moved by (1.5, −0.7) px.
        let (depth, mask) = disc_scene(160, 120, [80.0, 60.0], 40.0, [1.5, -0.7]);
        let samples = silhouette_samples(&depth, &mask, 5.0, 10_000, None).samples;
        assert!(samples.len() > 150, "{}", samples.len());
        let e = shift_from_samples(&samples);
        assert!((e[0] - 1.5).abs() < 0.15 && (e[1] + 0.7).abs() < 0.15, "{e:?}");
        let mean: f64 = samples
            .iter()
            .map(|s| s.offset as f64 - (s.normal[0] as f64 * 1.5 - s.normal[1] as f64 * 0.7))
            .sum::<f64>()
            / samples.len() as f64;
        assert!(mean.abs() < 0.15, "bias {mean}");
    }

    #[test]
    fn an_outline_beyond_the_first_reach_is_found_whole_within_the_second() {
        // The mask is the disc moved by 22 px: beyond a first reach of 18 px on most of the
        // outline, within 18 px only where the outline runs nearly along the shift.
        let (depth, mask) = disc_scene(240, 200, [120.0, 100.0], 50.0, [22.0, 0.0]);
        let near = silhouette_samples(&depth, &mask, 18.0, 10_000, None);
        let whole = silhouette_samples_reaching(&depth, &mask, 18.0, 34.0, 10_000, None);
        assert!(whole.samples.len() > near.samples.len() + 50, "{} vs {}", whole.samples.len(), near.samples.len());
        // Every sample found within the first reach is found again, the same.
        assert!(near.samples.iter().all(|s| whole.samples.contains(s)));
        let e = shift_from_samples(&whole.samples);
        assert!((e[0] - 22.0).abs() < 0.5 && e[1].abs() < 0.5, "{e:?}");
    }
}
