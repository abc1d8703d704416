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
pub use super::distance_map::distance_transform;
use super::distance_map::{DistanceMap, cell_size};
use super::photo::{Photo, mask_keeps};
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
    if c <= 0.0 {
        0.0
    } else if exponent == 1.0 {
        // The default; powf(c, 1) is c, without the call.
        c.min(1.0)
    } else {
        c.min(1.0).powf(exponent)
    }
}

/// The border factor at internal pixel coordinates in a `width` × `height` image.
#[inline]
pub fn border_weight(pixel: [f64; 2], width: u32, height: u32, ramp_px: f64) -> f64 {
    let d = pixel[0].min(width as f64 - pixel[0]).min(pixel[1]).min(height as f64 - pixel[1]);
    ramp(d.max(0.0), ramp_px)
}

/// Depth edges among pixels (x0 + k, row), k < flags.len(): a covered pixel is an edge when it
/// has a background 4-neighbour or a relative depth jump |Δz| / min(z) > `ratio` to one (both
/// sides of an internal jump are edges). One pass over three rows.
fn depth_edge_row(buffer: &DepthBuffer, row: usize, x0: usize, ratio: f64, flags: &mut [bool]) {
    let (w, h) = (buffer.width as usize, buffer.height as usize);
    let d = &buffer.depth;
    let line = &d[row * w..(row + 1) * w];
    let above = (row > 0).then(|| &d[(row - 1) * w..row * w]);
    let below = (row + 1 < h).then(|| &d[(row + 1) * w..(row + 2) * w]);
    let jump = |z: f32, o: f32| !o.is_finite() || ((z - o).abs() as f64) > ratio * z.min(o) as f64;
    for (k, f) in flags.iter_mut().enumerate() {
        let col = x0 + k;
        let z = line[col];
        if !z.is_finite() {
            continue;
        }
        *f = (col > 0 && jump(z, line[col - 1]))
            || (col + 1 < w && jump(z, line[col + 1]))
            || above.is_some_and(|a| jump(z, a[col]))
            || below.is_some_and(|b| jump(z, b[col]));
    }
}

/// Depth-edge pixels of the whole image (see [`depth_edge_row`]).
pub fn depth_edges(buffer: &DepthBuffer, ratio: f64) -> Vec<bool> {
    let (w, h) = (buffer.width as usize, buffer.height as usize);
    let mut out = vec![false; w * h];
    for (row, flags) in out.chunks_exact_mut(w.max(1)).enumerate().take(h) {
        depth_edge_row(buffer, row, 0, ratio, flags);
    }
    out
}

/// The bounding box `[x0, y0, x1, y1)` of the pixels where `inside(col, row)` over rows of
/// `width` values, grown by `margin` and clamped to the image; `None` when there is none.
pub(crate) fn bounding_box<T: Copy>(
    values: &[T],
    width: usize,
    margin: usize,
    inside: impl Fn(T) -> bool,
) -> Option<[usize; 4]> {
    let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
    for (row, line) in values.chunks_exact(width.max(1)).enumerate() {
        if let Some(first) = line.iter().position(|&v| inside(v)) {
            let last = line.iter().rposition(|&v| inside(v)).unwrap_or(first);
            c0 = c0.min(first);
            c1 = c1.max(last);
            r0 = r0.min(row);
            r1 = r1.max(row);
        }
    }
    let height = values.len() / width.max(1);
    (c0 <= c1).then(|| {
        [
            c0.saturating_sub(margin),
            r0.saturating_sub(margin),
            (c1 + 1 + margin).min(width),
            (r1 + 1 + margin).min(height),
        ]
    })
}

/// Distance to the nearest depth edge ([`depth_edge_row`]) on cells of `scale` pixels (see
/// [`DistanceMap`]), over the covered pixels' bounding box grown by two cells (bilinear taps
/// reach one cell beyond the one that holds a sample); every edge pixel is covered, so the
/// values there equal the whole image's. `f32::INFINITY` outside that window.
pub fn edge_distance(buffer: &DepthBuffer, ratio: f64, scale: usize) -> DistanceMap {
    let (w, h) = (buffer.width as usize, buffer.height as usize);
    let window = bounding_box(&buffer.depth, w, 2 * scale.max(1), |d: f32| d.is_finite()).unwrap_or([0, 0, 0, 0]);
    DistanceMap::from_seed_rows(w, h, window, scale, f32::INFINITY, |row, x0, flags| {
        depth_edge_row(buffer, row, x0, ratio, flags)
    })
}

/// Distance of each pixel to the nearest pixel outside the 8-bit mask (see [`mask_keeps`]) on
/// cells of `scale` pixels, over the mask's bounding box grown by one cell: that ring is all
/// outside, and any outside pixel beyond it is farther from every inside pixel than its clamp
/// onto the ring, so the values equal the whole image's. 0 outside that window.
pub fn mask_distance(mask: &[u8], w: usize, h: usize, scale: usize) -> DistanceMap {
    let window = bounding_box(mask, w, scale.max(1), mask_keeps).unwrap_or([0, 0, 0, 0]);
    DistanceMap::from_seed_rows(w, h, window, scale, 0.0, |row, x0, flags| {
        for (f, &v) in flags.iter_mut().zip(&mask[row * w + x0..]) {
            *f = !mask_keeps(v);
        }
    })
}

/// Which pixels an 8-bit mask keeps ([`mask_keeps`]), one bit each.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskBits {
    width: usize,
    height: usize,
    bits: Vec<u64>,
}

impl MaskBits {
    pub fn new(mask: &[u8], width: usize, height: usize) -> MaskBits {
        let n = (width * height).min(mask.len());
        let bits = mask[..n]
            .chunks(64)
            .map(|chunk| chunk.iter().enumerate().fold(0u64, |acc, (k, &v)| acc | (u64::from(mask_keeps(v)) << k)))
            .collect();
        MaskBits { width, height, bits }
    }

    /// Whether the pixel that contains internal coordinates `pixel` is kept (the nearest pixel
    /// within the image for coordinates on its outer edge).
    #[inline]
    pub fn inside(&self, pixel: [f64; 2]) -> bool {
        if self.width == 0 || self.height == 0 || !(pixel[0] >= 0.0 && pixel[1] >= 0.0) {
            return false;
        }
        let col = (pixel[0] as usize).min(self.width - 1);
        let row = (pixel[1] as usize).min(self.height - 1);
        let i = row * self.width + col;
        self.bits[i / 64] >> (i % 64) & 1 == 1
    }
}

/// A photo's per-pixel maps, computed once per photo.
#[derive(Debug, Clone)]
pub struct PhotoMaps {
    pub depth: DepthBuffer,
    /// Distance in pixels to the nearest depth edge (when the factor is on and its ramp is
    /// positive).
    pub edge_distance: Option<DistanceMap>,
    /// The pixels the photo's mask keeps (when the photo has a mask and the factor is on).
    pub mask_inside: Option<MaskBits>,
    /// Distance in pixels to the nearest pixel outside the mask (as `mask_inside`, with a
    /// positive ramp); 0 outside.
    pub mask_distance: Option<DistanceMap>,
    /// Ramp widths in pixels.
    pub edge_ramp_px: f64,
    pub border_ramp_px: f64,
    pub mask_ramp_px: f64,
}

impl PhotoMaps {
    /// The maps of `photo` over a rendered `depth` buffer. Distance fields are kept on cells that
    /// follow their ramp's width ([`super::distance_map::cell_size`]).
    pub fn new(photo: &Photo, depth: DepthBuffer, params: &ProjectionParams) -> PhotoMaps {
        let (w, h) = (depth.width as usize, depth.height as usize);
        let diag = ((w * w + h * h) as f64).sqrt();
        let (edge_ramp_px, border_ramp_px, mask_ramp_px) =
            (params.depth_edge_ramp * diag, params.border_ramp * diag, params.mask_ramp * diag);
        let edge_distance = (params.use_depth_edges && edge_ramp_px > 0.0)
            .then(|| edge_distance(&depth, params.depth_edge_ratio, cell_size(edge_ramp_px)));
        let mask = photo.image.mask.as_deref().filter(|_| params.use_mask);
        let mask_inside = mask.map(|m| MaskBits::new(m, w, h));
        let mask_distance =
            mask.filter(|_| mask_ramp_px > 0.0).map(|m| mask_distance(m, w, h, cell_size(mask_ramp_px)));
        PhotoMaps { depth, edge_distance, mask_inside, mask_distance, edge_ramp_px, border_ramp_px, mask_ramp_px }
    }

    /// The product of the image-space factors (depth edge, border, mask) at `pixel`.
    #[inline]
    pub fn image_weight(&self, pixel: [f64; 2], use_border: bool) -> f64 {
        let (w, h) = (self.depth.width, self.depth.height);
        let mut q = if use_border { border_weight(pixel, w, h, self.border_ramp_px) } else { 1.0 };
        if q == 0.0 {
            return 0.0;
        }
        if let Some(m) = &self.mask_inside {
            // Nearest pixel decides inside/outside; the ramp then uses the bilinear distance.
            if !m.inside(pixel) {
                return 0.0;
            }
            if let Some(d) = &self.mask_distance {
                q *= ramp(d.sample(pixel), self.mask_ramp_px);
            }
        }
        if let Some(e) = &self.edge_distance {
            q *= ramp(e.sample(pixel), self.edge_ramp_px);
        }
        q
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
            && !mask_keeps(m[(row * w + col) as usize])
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
    use super::*;

    fn sample_all(map: &DistanceMap, w: usize, h: usize) -> Vec<f32> {
        (0..w * h).map(|i| map.sample([(i % w) as f64 + 0.5, (i / w) as f64 + 0.5]) as f32).collect()
    }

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
        let map = edge_distance(&buf, 0.02, 1);
        assert_eq!((map.x0, map.y0, map.cols, map.rows), (18, 8, 59, 44));
        let crop = sample_all(&map, w as usize, h as usize);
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
        assert!(sample_all(&edge_distance(&DepthBuffer::new(4, 3), 0.02, 1), 4, 3).iter().all(|d| d.is_infinite()));
        // On 3-pixel cells: within the cells' bound of the exact distance over the covered part.
        let coarse = sample_all(&edge_distance(&buf, 0.02, 3), w as usize, h as usize);
        for (i, (&c, &f)) in coarse.iter().zip(&full).enumerate() {
            if buf.depth[i].is_finite() {
                assert!((c - f).abs() <= 3.0, "{i}: {c} vs {f}");
            }
        }
    }

    #[test]
    fn cropped_mask_distance_equals_the_whole_image_transform() {
        let (w, h) = (40usize, 30usize);
        let mask: Vec<u8> = (0..w * h)
            .map(|i| {
                let (c, r) = ((i % w) as f64, (i / w) as f64);
                if (c - 18.0).hypot(r - 14.0) < 9.0 || (c > 30.0 && r < 6.0) { 200 } else { (i % 128) as u8 }
            })
            .collect();
        let full = distance_transform(&mask.iter().map(|&v| v < 128).collect::<Vec<_>>(), w, h);
        assert_eq!(sample_all(&mask_distance(&mask, w, h, 1), w, h), full);
        assert!(sample_all(&mask_distance(&[0; 12], 4, 3, 1), 4, 3).iter().all(|&d| d == 0.0));
        let bits = MaskBits::new(&mask, w, h);
        for (i, &v) in mask.iter().enumerate() {
            assert_eq!(bits.inside([(i % w) as f64 + 0.5, (i / w) as f64 + 0.5]), v >= 128, "{i}");
        }
        assert!(!bits.inside([-0.5, 3.0]) && !bits.inside([f64::NAN, 3.0]));
    }
}
