//! Quality factors of Callieri et al.'s masked photo blending, each in [0, 1]; their product is a
//! photo's weight for a point.
//!
//! - angle: clamp(n̂ · v̂, 0, 1)^p, v̂ the unit direction from the point to the camera centre
//!   (back-facing → 0; `two_sided` uses |n̂ · v̂| for unoriented normals);
//! - depth discontinuity: min(1, d / R), d the Euclidean distance in pixels to the nearest depth
//!   edge (a covered pixel with a background 4-neighbour, or with |Δz| / min(z) > τ to one);
//! - image border: min(1, d_border / R), d_border the distance to the nearest image side;
//! - mask: min(1, d / R), d the distance to the nearest pixel outside the mask (value < 0.5); 0
//!   outside the mask.
//!
//! Ramp widths R are fractions of the image diagonal, so the same pixel distance gets the same
//! weight in every photo of a size.

use std::path::Path;

use nalgebra::Vector3;

use super::ProjectionParams;
use super::photo::{BilinearTaps, Photo};
use super::visibility::DepthBuffer;
use crate::error::Result;

/// min(1, d / r); 1 when r ≤ 0 (the ramp is off).
#[inline]
pub fn ramp(d: f64, r: f64) -> f64 {
    if r <= 0.0 { 1.0 } else { (d / r).clamp(0.0, 1.0) }
}

/// The angle factor clamp(n̂ · v̂, 0, 1)^exponent (|n̂ · v̂| when `two_sided`). A zero or
/// non-finite normal gives 1 (no orientation known; the depth test still applies).
#[inline]
pub fn angle_weight(normal: [f32; 3], point: [f64; 3], centre: [f64; 3], exponent: f64, two_sided: bool) -> f64 {
    let n = Vector3::new(normal[0] as f64, normal[1] as f64, normal[2] as f64);
    let nn = n.norm();
    if !(nn > 0.0) || !nn.is_finite() {
        return 1.0;
    }
    let v = Vector3::from(centre) - Vector3::from(point);
    let vn = v.norm();
    if !(vn > 0.0) {
        return 0.0;
    }
    let c = n.dot(&v) / (nn * vn);
    let c = if two_sided { c.abs() } else { c };
    if c <= 0.0 { 0.0 } else { c.min(1.0).powf(exponent) }
}

/// The border factor at internal pixel coordinates in a `width` × `height` image.
#[inline]
pub fn border_weight(pixel: [f64; 2], width: u32, height: u32, ramp_px: f64) -> f64 {
    let d = pixel[0].min(width as f64 - pixel[0]).min(pixel[1]).min(height as f64 - pixel[1]);
    ramp(d.max(0.0), ramp_px)
}

/// Depth-edge pixels: covered pixels with a background 4-neighbour or a relative depth jump
/// |Δz| / min(z) > `ratio` to one. Both sides of an internal jump are marked.
pub fn depth_edges(buffer: &DepthBuffer, ratio: f64) -> Vec<bool> {
    let (w, h) = (buffer.width as usize, buffer.height as usize);
    let d = &buffer.depth;
    let mut out = vec![false; w * h];
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            let z = d[i];
            if !z.is_finite() {
                continue;
            }
            let jump = |j: usize| {
                let o = d[j];
                !o.is_finite() || ((z - o).abs() as f64) > ratio * z.min(o) as f64
            };
            out[i] = (col > 0 && jump(i - 1))
                || (col + 1 < w && jump(i + 1))
                || (row > 0 && jump(i - w))
                || (row + 1 < h && jump(i + w));
        }
    }
    out
}

/// Margin in pixels kept around the covered region by [`edge_distance`] (bilinear taps reach
/// one pixel beyond the pixel that holds a sample).
const EDGE_MARGIN: usize = 2;

/// Distance to the nearest depth edge ([`depth_edges`]), computed only over the bounding box of
/// the covered pixels grown by [`EDGE_MARGIN`] (every edge pixel is covered, so the values there
/// equal the whole-image transform's); `f32::INFINITY` outside that box.
pub fn edge_distance(buffer: &DepthBuffer, ratio: f64) -> Vec<f32> {
    let (w, h) = (buffer.width as usize, buffer.height as usize);
    let seeds = depth_edges(buffer, ratio);
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (row, line) in buffer.depth.chunks_exact(w.max(1)).enumerate() {
        if let Some(first) = line.iter().position(|d| d.is_finite()) {
            let last = line.iter().rposition(|d| d.is_finite()).unwrap_or(first);
            c0 = c0.min(first);
            c1 = c1.max(last);
            r0 = r0.min(row);
            r1 = r1.max(row);
        }
    }
    let mut out = vec![f32::INFINITY; w * h];
    if c0 > c1 {
        return out;
    }
    let (c0, r0) = (c0.saturating_sub(EDGE_MARGIN), r0.saturating_sub(EDGE_MARGIN));
    let (c1, r1) = ((c1 + EDGE_MARGIN).min(w - 1), (r1 + EDGE_MARGIN).min(h - 1));
    let (cw, ch) = (c1 - c0 + 1, r1 - r0 + 1);
    let mut crop = Vec::with_capacity(cw * ch);
    for row in r0..=r1 {
        crop.extend_from_slice(&seeds[row * w + c0..=row * w + c1]);
    }
    let d = distance_transform(&crop, cw, ch);
    for (k, row) in (r0..=r1).enumerate() {
        out[row * w + c0..=row * w + c1].copy_from_slice(&d[k * cw..(k + 1) * cw]);
    }
    out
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

/// Distance of each pixel to the nearest pixel outside the mask (< 0.5), 0 outside. Computed
/// over the mask's bounding box grown by one pixel only: that ring is all outside, and any
/// outside pixel beyond it is farther from every inside pixel than its clamp onto the ring, so
/// the result is exact.
pub fn mask_distance(mask: &[f32], w: usize, h: usize) -> Vec<f32> {
    let inside = |v: f32| v >= 0.5;
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (row, line) in mask.chunks_exact(w.max(1)).enumerate() {
        if let Some(first) = line.iter().position(|&v| inside(v)) {
            let last = line.iter().rposition(|&v| inside(v)).unwrap_or(first);
            c0 = c0.min(first);
            c1 = c1.max(last);
            r0 = r0.min(row);
            r1 = r1.max(row);
        }
    }
    let mut out = vec![0.0f32; w * h];
    if c0 > c1 {
        return out;
    }
    let (c0, r0) = (c0.saturating_sub(1), r0.saturating_sub(1));
    let (c1, r1) = ((c1 + 1).min(w - 1), (r1 + 1).min(h - 1));
    let (cw, ch) = (c1 - c0 + 1, r1 - r0 + 1);
    let mut crop = Vec::with_capacity(cw * ch);
    for row in r0..=r1 {
        crop.extend(mask[row * w + c0..=row * w + c1].iter().map(|&v| !inside(v)));
    }
    let d = distance_transform(&crop, cw, ch);
    for (k, row) in (r0..=r1).enumerate() {
        out[row * w + c0..=row * w + c1].copy_from_slice(&d[k * cw..(k + 1) * cw]);
    }
    out
}

/// A photo's per-pixel maps, computed once per photo.
#[derive(Debug, Clone)]
pub struct PhotoMaps {
    pub depth: DepthBuffer,
    /// Distance in pixels to the nearest depth edge (when the factor is on).
    pub edge_distance: Option<Vec<f32>>,
    /// Distance in pixels to the nearest pixel outside the mask (when the photo has a mask and the
    /// factor is on); 0 outside.
    pub mask_distance: Option<Vec<f32>>,
    /// Ramp widths in pixels.
    pub edge_ramp_px: f64,
    pub border_ramp_px: f64,
    pub mask_ramp_px: f64,
}

impl PhotoMaps {
    /// The maps of `photo` over a rendered `depth` buffer.
    pub fn new(photo: &Photo, depth: DepthBuffer, params: &ProjectionParams) -> PhotoMaps {
        let (w, h) = (depth.width as usize, depth.height as usize);
        let diag = ((w * w + h * h) as f64).sqrt();
        let edge_distance = params.use_depth_edges.then(|| edge_distance(&depth, params.depth_edge_ratio));
        let mask_distance = match (&photo.image.mask, params.use_mask) {
            (Some(m), true) => Some(mask_distance(m, w, h)),
            _ => None,
        };
        PhotoMaps {
            depth,
            edge_distance,
            mask_distance,
            edge_ramp_px: params.depth_edge_ramp * diag,
            border_ramp_px: params.border_ramp * diag,
            mask_ramp_px: params.mask_ramp * diag,
        }
    }

    /// The product of the image-space factors (depth edge, border, mask) at `pixel`.
    #[inline]
    pub fn image_weight(&self, pixel: [f64; 2], use_border: bool) -> f64 {
        let (w, h) = (self.depth.width, self.depth.height);
        let mut q = if use_border { border_weight(pixel, w, h, self.border_ramp_px) } else { 1.0 };
        if q == 0.0 {
            return 0.0;
        }
        let taps = BilinearTaps::new(w as usize, h as usize, pixel);
        if let (Some(e), Some(t)) = (&self.edge_distance, &taps) {
            q *= ramp(sample_distance(e, t, pixel, w), self.edge_ramp_px);
        }
        if let Some(m) = &self.mask_distance {
            // Nearest pixel decides inside/outside; the ramp then uses the bilinear distance.
            let col = (pixel[0] as usize).min(w as usize - 1);
            let row = (pixel[1] as usize).min(h as usize - 1);
            let d0 = m[row * w as usize + col];
            if d0 <= 0.0 {
                return 0.0;
            }
            if let Some(t) = &taps {
                q *= ramp(sample_distance(m, t, pixel, w), self.mask_ramp_px);
            }
        }
        q
    }
}

/// Bilinear distance, falling back to the nearest pixel where a tap is infinite (no seed).
#[inline]
fn sample_distance(plane: &[f32], taps: &BilinearTaps, pixel: [f64; 2], width: u32) -> f64 {
    let v = taps.apply(plane);
    if v.is_finite() {
        v as f64
    } else {
        let col = (pixel[0] as usize).min(width as usize - 1);
        let row = (pixel[1] as usize).min(plane.len() / width as usize - 1);
        plane[row * width as usize + col] as f64
    }
}

/// The photo's weight mask as an 8-bit grey image (255 = weight 1), over the pixels the model
/// covers (0 elsewhere). The angle factor per pixel uses a normal from the depth buffer's
/// gradient (so it is |cos| of the rendered surface, not the points' own normals).
pub fn weight_mask_image(photo: &Photo, maps: &PhotoMaps, params: &ProjectionParams) -> image::GrayImage {
    let (w, h) = (maps.depth.width, maps.depth.height);
    let cam = &photo.camera;
    let centre = cam.centre();
    let unproject = |col: u32, row: u32| -> Option<Vector3<f64>> {
        let d = maps.depth.at(col, row);
        d.is_finite().then(|| Vector3::from(cam.unproject([col as f64 + 0.5, row as f64 + 0.5], d as f64)))
    };
    image::GrayImage::from_fn(w, h, |col, row| {
        let d = maps.depth.at(col, row);
        if !d.is_finite() {
            return image::Luma([0]);
        }
        let px = [col as f64 + 0.5, row as f64 + 0.5];
        let mut q = maps.image_weight(px, params.use_border);
        if params.use_angle {
            let p = unproject(col, row);
            let dx = unproject((col + 1).min(w - 1), row).zip(unproject(col.saturating_sub(1), row));
            let dy = unproject(col, (row + 1).min(h - 1)).zip(unproject(col, row.saturating_sub(1)));
            q *= match (p, dx, dy) {
                (Some(p), Some((a, b)), Some((c, e))) => {
                    let n = (a - b).cross(&(c - e));
                    let nf = [n.x as f32, n.y as f32, n.z as f32];
                    angle_weight(nf, [p.x, p.y, p.z], centre, params.angle_exponent, true)
                }
                _ => 0.0,
            };
        }
        if let (true, Some(m)) = (params.use_mask, photo.image.mask.as_ref())
            && !(m[(row * w + col) as usize] >= 0.5)
        {
            q = 0.0;
        }
        image::Luma([(q * 255.0).round().clamp(0.0, 255.0) as u8])
    })
}

/// Writes [`weight_mask_image`] to `path` as PNG, through a temporary file. Errors name the file.
pub fn write_weight_mask(path: &Path, photo: &Photo, maps: &PhotoMaps, params: &ProjectionParams) -> Result<()> {
    crate::io::atomic::save_png_atomic(path, &image::DynamicImage::ImageLuma8(weight_mask_image(photo, maps, params)))
}

#[cfg(test)]
mod tests {

    #[test]
    fn cropped_edge_distance_matches_the_whole_image_near_the_model() {
        let (w, h) = (90u32, 70u32);
        let mut buf = DepthBuffer::new(w, h);
        for row in 10..50u32 {
            for col in 20..75u32 {
                let z = if col < 45 { 2.0 } else { 3.0 + 0.01 * row as f32 };
                buf.depth[(row * w + col) as usize] = z;
            }
        }
        let full = distance_transform(&depth_edges(&buf, 0.02), w as usize, h as usize);
        let crop = edge_distance(&buf, 0.02);
        for row in 0..h as usize {
            for col in 0..w as usize {
                let i = row * w as usize + col;
                if (8..52).contains(&row) && (18..77).contains(&col) {
                    assert_eq!(crop[i].to_bits(), full[i].to_bits(), "({col}, {row})");
                } else {
                    assert!(crop[i].is_infinite());
                }
            }
        }
        assert!(edge_distance(&DepthBuffer::new(4, 3), 0.02).iter().all(|d| d.is_infinite()));
    }
    use super::*;

    #[test]
    fn cropped_mask_distance_equals_the_whole_image_transform() {
        let (w, h) = (40usize, 30usize);
        let mask: Vec<f32> = (0..w * h)
            .map(|i| {
                let (c, r) = ((i % w) as f64, (i / w) as f64);
                if (c - 18.0).hypot(r - 14.0) < 9.0 || (c > 30.0 && r < 6.0) { 1.0 } else { 0.0 }
            })
            .collect();
        let full = distance_transform(&mask.iter().map(|&v| !(v >= 0.5)).collect::<Vec<_>>(), w, h);
        assert_eq!(mask_distance(&mask, w, h), full);
        assert!(mask_distance(&[0.0; 12], 4, 3).iter().all(|&d| d == 0.0));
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
}
